//! The bundled Cornell box (a real exported glTF) bakes end to end, and the
//! result shows the facts any correct bake of it must.

mod common;

use std::path::PathBuf;

use bundlebake::bake::texels::{LayoutSettings, ReceiverKind};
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

    // Texels of the room with their world position and normal.
    let room_index = 2u32;
    let receivers = &output.texels.receivers;
    let texels: Vec<(Vec3, Vec3, Vec3)> = receivers
        .kinds
        .iter()
        .enumerate()
        .filter(|(r, k)| {
            matches!(k, ReceiverKind::Texel { lightmap, .. } if *lightmap == room_index) && !output.resolved.invalid[*r]
        })
        .map(|(r, _)| {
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
