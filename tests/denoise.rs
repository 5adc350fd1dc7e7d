//! `--denoise`: the edge-stopping à-trous filter lowers the error against
//! a bake of eight times the directions, keeps closed forms, and never
//! carries light across a crease.

mod common;

use std::path::PathBuf;

use bundlebake::bake::texels::{LayoutSettings, ReceiverKind};
use bundlebake::bake::{BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;

/// Relative RMSE of `output` against `reference` over the texels valid in
/// both, per lightmap, with the lightmap's texel count, and over all of
/// them last.
fn relative_rmse(output: &BakeOutput, reference: &BakeOutput) -> Vec<(f64, usize)> {
    let mut per_map = vec![Vec::new(); output.texels.lightmaps.len() + 1];
    for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap, .. } = *kind {
            if !output.resolved.invalid[r] && !reference.resolved.invalid[r] {
                let (a, b) = (output.resolved.irradiance[r], reference.resolved.irradiance[r]);
                let pair = (f64::from(a.element_sum() / 3.0), f64::from(b.element_sum() / 3.0));
                per_map[lightmap as usize].push(pair);
                per_map.last_mut().expect("the pooled entry").push(pair);
            }
        }
    }
    per_map
        .iter()
        .map(|pairs| {
            let n = pairs.len().max(1) as f64;
            let mean = pairs.iter().map(|p| p.1).sum::<f64>() / n;
            let mse = pairs.iter().map(|p| (p.0 - p.1).powi(2)).sum::<f64>() / n;
            (mse.sqrt() / mean, pairs.len())
        })
        .collect()
}

/// Bakes `scene` with and without the filter and against 8× the
/// directions (another seed), and checks that the filter lowers the
/// scene's error (all lightmap texels pooled).
fn lowers_the_error(name: &str, scene: &Scene, settings: &BakeSettings) {
    let plain = bake_checked(scene, settings);
    let denoised = bake_checked(scene, &BakeSettings { denoise: true, ..settings.clone() });
    let reference =
        bake_checked(scene, &BakeSettings { directions: 8 * settings.directions, seed: 7, ..settings.clone() });
    let report = denoised.stats.denoise.expect("the stage ran");
    println!(
        "{name}: denoised {} texels in {:.3} s ({:.2}% of the bake)",
        report.texels,
        report.seconds,
        100.0 * report.seconds / denoised.stats.timings.total
    );
    let (before, after) = (relative_rmse(&plain, &reference), relative_rmse(&denoised, &reference));
    for (l, ((before, n), (after, _))) in before.iter().zip(&after).enumerate() {
        let node = plain.texels.lightmaps.get(l).map_or("all", |m| &scene.instances[m.instance].node_name);
        println!("{name} {node} ({n} texels): relative RMSE {before:.4} -> {after:.4}");
    }
    let (before, after) = (before.last().expect("pooled").0, after.last().expect("pooled").0);
    assert!(after < before, "{name}: {before} -> {after}");
}

#[test]
fn the_filter_lowers_the_error_on_the_cornell_box_and_a_room() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell-box/cornellBox-2.80-Eevee-gltf.gltf");
    let cornell = Scene::load(&path, 1).unwrap();
    let cornell_settings = BakeSettings {
        directions: 256,
        bounces: Some(1),
        glossy: bundlebake::bake::glossy::GlossyMode::Off,
        bundle_resolution: None,
        layout: LayoutSettings { texels_per_meter: 16.0, ..LayoutSettings::default() },
        ..test_settings()
    };
    lowers_the_error("Cornell box", &cornell, &cornell_settings);

    let room = point_lit_room("denoise_room");
    let room_settings = BakeSettings { directions: 128, bounces: Some(2), layout: fixed_layout(32), ..test_settings() };
    lowers_the_error("room", &room, &room_settings);
}

#[test]
fn the_filter_keeps_the_open_plane_closed_form() {
    // Uniform sky L over an open plane: E = πL.
    let dir = test_dir("denoise_plane");
    let plane =
        MeshSpec::quad("plane", Vec3::new(-1.0, 0.0, -1.0), Vec3::Z * 2.0, Vec3::X * 2.0, MaterialSpec::diffuse(0.5));
    let scene = Scene::load(&write_gltf(&dir, "plane", &[plane]), 1).unwrap();
    let settings = BakeSettings { sky: Vec3::ONE, denoise: true, layout: fixed_layout(32), ..test_settings() };
    let output = bake_checked(&scene, &settings);
    let mean = mean_texel_irradiance(&output, 0).x;
    println!("open plane, filtered: mean E {mean:.5} against π");
    assert!((mean / std::f32::consts::PI - 1.0).abs() < 0.005, "{mean}");
}

#[test]
fn the_filter_never_carries_light_across_a_crease() {
    // One mesh, one chart folded over a crease: a 2 × 2 m floor and a flap
    // hanging from its edge x = −1, facing away from it, their UVs meeting
    // along that edge. A 2 × 2 m emitter 1 m above the floor, facing down
    // and left to the bundles, lights the floor; the flap sees nothing.
    let dir = test_dir("denoise_crease");
    let floor_uv = |x: f32, z: f32| [0.5 - 0.25 * (x + 1.0), 0.25 + 0.25 * (z + 1.0)];
    let flap_uv = |y: f32, z: f32| [0.5 - 0.25 * y, 0.25 + 0.25 * (z + 1.0)];
    let fold = MeshSpec {
        name: "fold".into(),
        positions: vec![
            [-1.0, 0.0, -1.0],
            [-1.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 0.0, -1.0],
            [-1.0, 0.0, -1.0],
            [-1.0, -2.0, -1.0],
            [-1.0, -2.0, 1.0],
            [-1.0, 0.0, 1.0],
        ],
        normals: Some([[0.0, 1.0, 0.0]; 4].into_iter().chain([[-1.0, 0.0, 0.0]; 4]).collect()),
        lightmap_uv: Some(vec![
            floor_uv(-1.0, -1.0),
            floor_uv(-1.0, 1.0),
            floor_uv(1.0, 1.0),
            floor_uv(1.0, -1.0),
            flap_uv(0.0, -1.0),
            flap_uv(-2.0, -1.0),
            flap_uv(-2.0, 1.0),
            flap_uv(0.0, 1.0),
        ]),
        indices: vec![0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7],
        material: MaterialSpec::diffuse(0.0),
    };
    let emitter = MeshSpec::quad(
        "emitter",
        Vec3::new(-1.0, 1.0, -1.0),
        Vec3::X * 2.0,
        Vec3::Z * 2.0,
        MaterialSpec::emitter(0.0, 1.0),
    )
    .without_lightmap();
    let scene = Scene::load(&write_gltf(&dir, "fold", &[fold, emitter]), 1).unwrap();
    let settings = BakeSettings { emitter_samples: 0, layout: fixed_layout(64), ..test_settings() };
    let plain = bake_checked(&scene, &settings);
    let filtered = bake_checked(&scene, &BakeSettings { denoise: true, ..settings.clone() });
    let sides = |output: &BakeOutput| {
        let (mut floor, mut flap) = (Vec::new(), Vec::new());
        for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
            if !matches!(kind, ReceiverKind::Texel { .. }) || output.resolved.invalid[r] {
                continue;
            }
            let e = output.resolved.irradiance[r].x;
            let up = output.texels.receivers.samples[r * 4].shading_normal[1] > 0.5;
            if up {
                floor.push(e)
            } else {
                flap.push(e)
            }
        }
        (floor, flap)
    };
    let ((floor, flap), (floor_plain, _)) = (sides(&filtered), sides(&plain));
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    let brightest_flap = flap.iter().copied().fold(0.0, f32::max);
    println!(
        "{} floor texels, mean E {:.4} filtered, {:.4} not; {} flap texels, the brightest {brightest_flap}",
        floor.len(),
        mean(&floor),
        mean(&floor_plain),
        flap.len()
    );
    assert!(floor.len() > 500 && flap.len() > 500);
    assert!(mean(&floor) > 0.5, "the emitter lights the floor: {}", mean(&floor));
    // Where the light falls off toward a chart's border, its last texels
    // have neighbours on one side only, and are drawn toward them.
    assert!((mean(&floor) / mean(&floor_plain) - 1.0).abs() < 0.01);
    assert_eq!(brightest_flap, 0.0, "the filter carried light across the crease");
}
