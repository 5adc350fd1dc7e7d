//! Alpha-tested (`MASK`) materials: a leaf's shadow has its texture's
//! holes, on both backends, and the leaf's own lightmap has no receiver in
//! them.

#[macro_use]
mod common;

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::bake::Backend;
use bundlebake::scene::Scene;
use common::*;
use glam::{Vec2, Vec3};
use serde_json::json;

scene_by_backend_matrix!(an_alpha_tested_leaf_casts_its_texture_mask_as_shadow);

/// The leaf's alpha mask, row 0 at v = 0: `#` opaque, `.` a hole. No
/// symmetry, so a flipped or transposed lookup fails.
const MASK: [&str; 8] =
    ["##..#..#", "#...###.", ".##.#...", "..#..##.", "###.#..#", "#.....##", ".####..#", "##.#.#.."];
const CUTOFF: f32 = 0.5;
const LEAF_HEIGHT: f32 = 0.5;
const FLOOR_TEXELS: u32 = 128;

fn mask_alpha(x: i32, y: i32) -> f32 {
    let row = MASK[y.rem_euclid(8) as usize].as_bytes();
    if row[x.rem_euclid(8) as usize] == b'#' {
        1.0
    } else {
        0.0
    }
}

/// The mask as a runtime samples it: bilinear, texel centres at
/// (i + 0.5) / 8, repeat wrapping.
fn leaf_alpha(uv: Vec2) -> f32 {
    let p = uv * 8.0 - Vec2::splat(0.5);
    let (x, y) = (p.x.floor() as i32, p.y.floor() as i32);
    let (fx, fy) = (p.x - p.x.floor(), p.y - p.y.floor());
    let top = mask_alpha(x, y) * (1.0 - fx) + mask_alpha(x + 1, y) * fx;
    let bottom = mask_alpha(x, y + 1) * (1.0 - fx) + mask_alpha(x + 1, y + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// The leaf spans x in [−0.5, 0.5], z in [−0.5, 0.5] at `LEAF_HEIGHT`; its
/// UV (0, 0) is at (−0.5, 0.5), u along +x, v along −z.
fn leaf_uv(p: Vec3) -> Option<Vec2> {
    let uv = Vec2::new(p.x + 0.5, 0.5 - p.z);
    (uv.cmpge(Vec2::ZERO).all() && uv.cmple(Vec2::ONE).all()).then_some(uv)
}

/// Whether the floor point `p` sees the sun that travels along `sun`.
fn expected_lit(p: Vec3, sun: Vec3) -> bool {
    let q = p - sun * (LEAF_HEIGHT / -sun.y);
    leaf_uv(q).is_none_or(|uv| leaf_alpha(uv) < CUTOFF)
}

/// A 2 m floor of albedo 0 and above it a two-sided 1 m leaf of albedo 0
/// whose base colour texture is `MASK`, alpha-tested at `CUTOFF`.
fn leaf_scene(name: &str) -> Scene {
    let dir = test_dir(name);
    let floor =
        MeshSpec::quad("floor", Vec3::new(-1.0, 0.0, 1.0), Vec3::X * 2.0, Vec3::Z * -2.0, MaterialSpec::diffuse(0.0));
    let leaf = MeshSpec::quad(
        "leaf",
        Vec3::new(-0.5, LEAF_HEIGHT, 0.5),
        Vec3::X,
        Vec3::Z * -1.0,
        MaterialSpec::diffuse(0.0).two_sided(),
    );
    let path = write_gltf(&dir, "leaf", &[floor, leaf]);
    let mut image = image::RgbaImage::new(8, 8);
    for (x, y, texel) in image.enumerate_pixels_mut() {
        *texel = image::Rgba([0, 0, 0, (mask_alpha(x as i32, y as i32) * 255.0) as u8]);
    }
    image.save(dir.join("mask.png")).unwrap();
    let mut document: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    document["images"] = json!([{"uri": "mask.png"}]);
    document["textures"] = json!([{"source": 0}]);
    let leaf_material = &mut document["materials"][1];
    leaf_material["alphaMode"] = json!("MASK");
    leaf_material["alphaCutoff"] = json!(CUTOFF);
    leaf_material["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    std::fs::write(&path, serde_json::to_string_pretty(&document).unwrap()).unwrap();
    Scene::load(&path, 1).unwrap()
}

fn an_alpha_tested_leaf_casts_its_texture_mask_as_shadow(backend: Backend) {
    let mut scene = leaf_scene(&format!("cut_out_leaf_{backend:?}"));
    assert_eq!(scene.materials[1].alpha_cutoff, Some(CUTOFF), "alphaMode MASK is read");
    assert_eq!(scene.materials[0].alpha_cutoff, None);
    let sun_direction = Vec3::new(0.25, -1.0, 0.15).normalize();
    let lux = 1000.0;
    scene.lights.push(sun(sun_direction, lux));
    let mut settings = test_settings();
    settings.backend = backend;
    settings.layout = fixed_layout(FLOOR_TEXELS);
    settings.bundle_resolution = Some(512);
    let output = bake_checked(&scene, &settings);

    let floor = lightmap_of(&scene, &output, "floor");
    let leaf = lightmap_of(&scene, &output, "leaf");
    let lit_irradiance = lux * -sun_direction.y;
    let spacing = 2.0 / FLOOR_TEXELS as f32;
    let receivers = &output.texels.receivers;
    let (mut checked, mut lit_under_leaf, mut shadowed, mut wrong) = (0, 0, 0, Vec::new());
    let mut leaf_texels = 0;
    for (r, kind) in receivers.kinds.iter().enumerate() {
        let ReceiverKind::Texel { lightmap, x, y } = *kind else {
            continue;
        };
        let samples = &receivers.samples[r * 4..r * 4 + 4];
        if lightmap == leaf {
            leaf_texels += 1;
            for sample in samples {
                let uv = leaf_uv(Vec3::from_slice(&sample.position[..3])).expect("on the leaf");
                assert!(leaf_alpha(uv) > CUTOFF - 0.05, "leaf texel ({x}, {y}) has a sample in a hole at {uv}");
            }
            continue;
        }
        assert_eq!(lightmap, floor);
        let centre = samples.iter().map(|s| Vec3::from_slice(&s.position[..3])).sum::<Vec3>() / 4.0;
        let lit = expected_lit(centre, sun_direction);
        // Texels within one texel of the shadow's edge are not judged.
        let neighbours = (-1..=1).flat_map(|i| (-1..=1).map(move |j| Vec3::new(i as f32, 0.0, j as f32) * spacing));
        if neighbours.into_iter().any(|offset| expected_lit(centre + offset, sun_direction) != lit) {
            continue;
        }
        checked += 1;
        let e = output.resolved.irradiance[r].x;
        if lit && leaf_uv(centre - sun_direction * (LEAF_HEIGHT / -sun_direction.y)).is_some() {
            lit_under_leaf += 1;
        }
        if !lit {
            shadowed += 1;
        }
        if (e > 0.5 * lit_irradiance) != lit {
            wrong.push((x, y, e, lit));
        }
    }
    println!(
        "{backend:?}: {checked} floor texels checked, {lit_under_leaf} lit through holes, {shadowed} shadowed, {} wrong; {leaf_texels} leaf texels",
        wrong.len()
    );
    assert!(
        wrong.is_empty(),
        "{} floor texels disagree with the mask, e.g. {:?}",
        wrong.len(),
        &wrong[..wrong.len().min(8)]
    );
    // The shadow has both holes and leaf in it: a leaf baked opaque (or not
    // at all) fails one of these.
    assert!(lit_under_leaf > 500 && shadowed > 500, "{lit_under_leaf} lit through holes, {shadowed} shadowed");
    let opaque_share = MASK.iter().map(|row| row.bytes().filter(|&b| b == b'#').count()).sum::<usize>() as f32 / 64.0;
    let leaf_share = leaf_texels as f32 / (FLOOR_TEXELS * FLOOR_TEXELS) as f32;
    assert!(
        (leaf_share - opaque_share).abs() < 0.1,
        "the leaf keeps {leaf_share:.2} of its texels, its mask is {opaque_share:.2} opaque"
    );
}
