//! The bundled Cornell box (a real exported glTF) bakes end to end, and the
//! result shows the facts any correct bake of it must.

mod common;

use std::path::PathBuf;

use bundlebake::bake::texels::{LayoutSettings, ReceiverKind};
use bundlebake::bake::{Backend, BakeOutput, BakeSettings};
use bundlebake::output::{report, write_bake};
use bundlebake::scene::Scene;
use bundlebake::volume::VolumeGrid;
use common::*;
use glam::Vec3;

fn cornell_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell-box/cornellBox-2.80-Eevee-gltf.gltf")
}

#[test]
fn cornell_box_bakes_with_physically_sensible_light() {
    let scene = Scene::load(&cornell_path(), 1).unwrap();
    let mut settings = test_settings();
    settings.directions = 512;
    settings.bounces = Some(1);
    settings.bundle_resolution = Some(384);
    settings.layout = LayoutSettings { texels_per_meter: 8.0, ..LayoutSettings::default() };
    settings.volume = Some(VolumeGrid::from_node(&scene, "IrradianceVolume", None, Some([4, 3, 4])).unwrap());
    let output = bake_checked(&scene, &settings);
    let report = report(&scene, &output);
    let out = test_dir("cornell_out");
    write_bake(&out, &report, &output, &[]).unwrap();
    for file in report.lightmaps.iter().map(|l| l.file.as_str()).chain(["bake.json", "volume.exr", "volume.json"]) {
        assert!(out.join(file).is_file(), "{file} not written");
    }

    // The IrradianceVolume empty has unit scale: the volume spans the
    // scene's bounds, centred on the node (0, 1.5, 0).
    let volume = output.volume.as_ref().unwrap();
    assert_eq!(volume.grid.min, [-2.0, 0.0, -2.0]);
    assert_eq!(volume.grid.max, [2.0, 3.0, 2.0]);
    assert!(volume.coefficients.iter().flatten().all(|c| c.is_finite()));
    // A probe near the red wall (x = −2) facing it gets more red than
    // green light, and the other way round near the green wall (x = +2).
    let near_red = volume.irradiance(Vec3::new(-1.5, 1.5, 0.0), Vec3::NEG_X);
    let near_green = volume.irradiance(Vec3::new(1.5, 1.5, 0.0), Vec3::X);
    println!("volume: facing the red wall {near_red}, facing the green wall {near_green}");
    assert!(near_red.x > near_red.y && near_green.y > near_green.x);
    // Light comes from the ceiling lamp: facing up beats facing down.
    let centre = Vec3::new(0.0, 1.0, 0.5);
    assert!(volume.irradiance(centre, Vec3::Y).length() > volume.irradiance(centre, Vec3::NEG_Y).length());

    let names: Vec<&str> = report.lightmaps.iter().map(|l| l.node.as_str()).collect();
    assert_eq!(names, ["bloc.000", "suzanne.000", "cornellBox.000", "BJS-3D-logo_red01.000"]);
    for (record, image) in report.lightmaps.iter().zip(&output.lightmaps) {
        assert!(
            image.iter().all(|v| v.is_finite() && v.min_element() >= 0.0),
            "{}: NaN or negative texels",
            record.node
        );
        println!(
            "{}: {}x{}, coverage {:.4}, invalid {}",
            record.node, record.width, record.height, record.coverage, record.invalid_texels
        );
    }
    let room = &report.lightmaps[2];
    assert!(room.coverage > 0.95, "room coverage {}", room.coverage);

    // Suzanne is a closed surface seen from outside: rays from her texels
    // meet the back of a face in 0.04% of their directions on the
    // texel-major backend. A bundle ray that starts on a texel's tangent
    // plane under the next facets of her concave and saddle-shaped parts
    // and leaves them through their backs must not count as one.
    let suzanne = lightmap_of(&scene, &output, "suzanne.000");
    let fractions: Vec<f32> = receivers_of(&output, suzanne).map(|r| output.resolved.back_face_fraction[r]).collect();
    let back_faces = fractions.iter().sum::<f32>() / fractions.len() as f32;
    println!("suzanne: back faces in {:.3}% of her texels' directions", 100.0 * back_faces);
    assert!(back_faces < 0.015, "suzanne's texels meet back faces in {back_faces} of their directions");

    // Texels of the room with their world position and normal.
    let room_index = lightmap_of(&scene, &output, "cornellBox.000");
    let receivers = &output.texels.receivers;
    let texels: Vec<(Vec3, Vec3, Vec3)> = receivers_of(&output, room_index)
        .map(|r| {
            let s = &receivers.samples[r * 4];
            (
                Vec3::from_slice(&s.position[..3]),
                Vec3::from_slice(&s.geometric_normal[..3]),
                output.resolved.irradiance[r],
            )
        })
        .collect();
    let mean_where = |keep: &dyn Fn(Vec3, Vec3) -> bool| {
        let picked: Vec<Vec3> = texels.iter().filter(|(p, n, _)| keep(*p, *n)).map(|t| t.2).collect();
        assert!(!picked.is_empty());
        picked.iter().copied().sum::<Vec3>() / picked.len() as f32
    };
    // The red wall is at x = −2, the green one at x = +2, the floor at y = 0.
    let floor_by_red = mean_where(&|p, n| n.y > 0.9 && p.x < -1.6 && p.z.abs() < 1.0);
    let floor_by_green = mean_where(&|p, n| n.y > 0.9 && p.x > 1.6 && p.z.abs() < 1.0);
    let red_tint = floor_by_red.x / floor_by_red.y;
    let green_tint = floor_by_green.x / floor_by_green.y;
    println!(
        "floor by red wall {floor_by_red} (R/G {red_tint:.3}), by green wall {floor_by_green} (R/G {green_tint:.3})"
    );
    // The floor itself is grey, so any tint is the walls' reflected light.
    assert!(red_tint > 1.0, "the red wall should tint the floor beside it red");
    assert!(green_tint < 1.0, "the green wall should tint the floor beside it green");

    // The ceiling (y = 3, facing down) around the lamp at its centre.
    let ceiling_near = mean_where(&|p, n| n.y < -0.9 && p.y > 2.9 && p.x.abs().max(p.z.abs()) < 0.6);
    let ceiling_far = mean_where(&|p, n| n.y < -0.9 && p.y > 2.9 && p.x.abs().max(p.z.abs()) > 1.4);
    println!("ceiling near the lamp {ceiling_near}, far from it {ceiling_far}");
    assert!(ceiling_near.length() > 1.5 * ceiling_far.length());
}

/// The valid texels of lightmap `lightmap`, as receiver indices.
fn receivers_of(output: &BakeOutput, lightmap: u32) -> impl Iterator<Item = usize> + '_ {
    output.texels.receivers.kinds.iter().enumerate().filter_map(move |(r, kind)| {
        matches!(kind, ReceiverKind::Texel { lightmap: l, .. } if *l == lightmap && !output.resolved.invalid[r])
            .then_some(r)
    })
}

/// Mean irradiance ratio of `bundles` over `reference` in lightmap
/// `lightmap` by distance to its charts' borders: ring 0, the texels with
/// a 4-neighbour outside their chart; ring 1, those with one two texels
/// away; then the rest.
fn ring_ratios(bundles: &BakeOutput, reference: &BakeOutput, lightmap: u32) -> [f32; 3] {
    let mut valid = std::collections::HashMap::new();
    for (r, kind) in bundles.texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap: l, x, y } = *kind {
            if l == lightmap && !bundles.resolved.invalid[r] && !reference.resolved.invalid[r] {
                valid.insert((i64::from(x), i64::from(y)), r);
            }
        }
    }
    let ring_of = |&(x, y): &(i64, i64)| {
        (1..=2)
            .find(|&d| [(d, 0), (-d, 0), (0, d), (0, -d)].iter().any(|(dx, dy)| !valid.contains_key(&(x + dx, y + dy))))
            .map_or(2, |d| d as usize - 1)
    };
    let (mut b, mut c) = ([0.0f64; 3], [0.0f64; 3]);
    for (texel, &r) in &valid {
        let ring = ring_of(texel);
        b[ring] += f64::from(bundles.resolved.irradiance[r].length());
        c[ring] += f64::from(reference.resolved.irradiance[r].length());
    }
    [0, 1, 2].map(|k| (b[k] / c[k]) as f32)
}

#[test]
fn the_lamps_direct_light_does_not_darken_the_creases() {
    // The lamp's light comes through its emitter samples' cube faces. A
    // face's shadow test starts where its pixel's ray crosses the
    // sample's tangent plane; at a crease the nearest such crossing can
    // lie past the other wall, which then shadows it. Measured on the
    // room's lightmap, bundles over texel-major: border ring 0.908, second
    // 0.985 with the nearest crossing; 0.998 and 0.991 since the faces
    // take the nearest on the sample's side of the surface that limits its
    // clearance (TexelSample.edge). Suzanne, a smooth mesh whose chart
    // borders are no creases, reads 0.975 and 0.954 (0.965, 0.951 before).
    let scene = Scene::load(&cornell_path(), 1).unwrap();
    let settings = BakeSettings {
        directions: 16,
        bounces: Some(0),
        bundle_resolution: None,
        layout: LayoutSettings::default(),
        ..test_settings()
    };
    let bundles = bake_checked(&scene, &settings);
    let reference = bake_checked(&scene, &BakeSettings { backend: Backend::Cpu, ..settings.clone() });
    let room = lightmap_of(&scene, &bundles, "cornellBox.000");
    let ratios = ring_ratios(&bundles, &reference, room);
    println!(
        "the room's direct light, bundles over texel-major: border ring {:.4}, second {:.4}, inside {:.4}",
        ratios[0], ratios[1], ratios[2]
    );
    for (ring, ratio) in ratios.iter().enumerate() {
        assert!((ratio - 1.0).abs() < 0.015, "ring {ring}: {ratio}");
    }
    // Suzanne, a low-poly smooth mesh: where a face's pixel crosses her
    // tangent plane past the edge of her facet, the next facets rise over
    // it and shadowed her own sample, unless the test starts above their
    // rise (src/bake/facet_concavity.rs). Her mean, bundles over
    // texel-major: here 0.9906 with no lift and 0.9966 with it; at seeds
    // 1 to 4 of the default bake's settings, 0.9926–0.9947 and
    // 0.9967–0.9982.
    let suzanne = lightmap_of(&scene, &bundles, "suzanne.000");
    let sum = |output: &BakeOutput| -> f64 {
        receivers_of(&bundles, suzanne)
            .filter(|&r| !reference.resolved.invalid[r])
            .map(|r| f64::from(output.resolved.irradiance[r].length()))
            .sum()
    };
    let suzanne_ratio = sum(&bundles) / sum(&reference);
    println!("Suzanne's direct light, bundles over texel-major: {suzanne_ratio:.4}");
    assert!((suzanne_ratio - 1.0).abs() < 0.005, "Suzanne: {suzanne_ratio}");
}
