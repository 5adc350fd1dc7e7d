//! Buried samples: a floor that runs on under a box (as Sponza's floors
//! run under its columns) must read right up to the box, not dark along
//! it, and only the floor the box truly hides may be invalid.

mod common;

use bundlebake::bake::texels::{ReceiverKind, SAMPLES_PER_TEXEL};
use bundlebake::bake::{BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::{Vec2, Vec3};

/// The box's footprint on the floor and its height above it.
const BOX_LO: Vec2 = Vec2::new(-0.63, -0.61);
const BOX_HI: Vec2 = Vec2::new(0.57, 0.59);
const BOX_HEIGHT: f32 = 1.0;
/// 4 m of floor at 80 texels a side: 5 cm texels.
const TEXEL: f32 = 0.05;

fn floor_under_a_box() -> Scene {
    let dir = test_dir("buried_floor");
    let mut meshes = vec![MeshSpec::quad(
        "floor",
        Vec3::new(-2.0, 0.0, -2.0),
        Vec3::Z * 4.0,
        Vec3::X * 4.0,
        MaterialSpec::diffuse(0.5),
    )];
    // Black, sunk 5 cm into the floor.
    meshes.extend(solid_box(
        "box_",
        Vec3::new(BOX_LO.x, -0.05, BOX_LO.y),
        Vec3::new(BOX_HI.x, BOX_HEIGHT, BOX_HI.y),
        MaterialSpec::diffuse(0.0),
    ));
    Scene::load(&write_gltf(&dir, "floor_box", &meshes), 1).unwrap()
}

/// Per floor texel: (its centre's distance outside the box's footprint,
/// negative inside, in texels; how far along the nearest side from that
/// side's middle, as a fraction of its half-length; irradiance; valid).
fn floor_texels(scene: &Scene, output: &BakeOutput, centres: &[Vec2]) -> Vec<(f32, f32, f32, bool)> {
    let floor = lightmap_of(scene, output, "floor");
    let receivers = &output.texels.receivers;
    let (centre, half) = ((BOX_LO + BOX_HI) * 0.5, (BOX_HI - BOX_LO) * 0.5);
    receivers
        .kinds
        .iter()
        .enumerate()
        .filter(|(_, k)| matches!(k, ReceiverKind::Texel { lightmap, .. } if *lightmap == floor))
        .map(|(r, _)| {
            let q = (centres[r] - centre).abs() - half;
            let outside = if q.max_element() > 0.0 { q.max(Vec2::ZERO).length() } else { q.max_element() };
            let along = if q.x > q.y {
                (centres[r].y - centre.y).abs() / half.y
            } else {
                (centres[r].x - centre.x).abs() / half.x
            };
            (outside / TEXEL, along, output.resolved.irradiance[r].x, !output.resolved.invalid[r])
        })
        .collect()
}

#[test]
fn a_floor_running_under_a_box_reads_right_up_to_it() {
    let scene = floor_under_a_box();
    let settings = BakeSettings {
        directions: 1024,
        bounces: Some(0),
        sky: Vec3::ONE,
        bundle_resolution: Some(512),
        layout: fixed_layout(80),
        ..test_settings()
    };
    let lifted = bake_checked(&scene, &settings);
    let unlifted = bake_checked(&scene, &BakeSettings { lift_buried_samples: false, ..settings.clone() });
    let counts = lifted.stats.buried_samples.expect("the stage ran");
    println!("{counts:?}");
    assert!(unlifted.stats.buried_samples.is_none());

    // Texel centres, from the samples where they were laid out.
    let receivers = &unlifted.texels.receivers;
    let centres: Vec<Vec2> = (0..receivers.len())
        .map(|r| {
            let samples = &receivers.samples[r * SAMPLES_PER_TEXEL..(r + 1) * SAMPLES_PER_TEXEL];
            samples.iter().map(|s| Vec2::new(s.position[0], s.position[2])).sum::<Vec2>() / SAMPLES_PER_TEXEL as f32
        })
        .collect();
    let e_base = std::f32::consts::PI / 2.0;
    for (name, output) in [("lifted", &lifted), ("unlifted", &unlifted)] {
        let texels = floor_texels(&scene, output, &centres);
        let ring = |lo: f32, hi: f32| {
            let picked: Vec<_> = texels.iter().filter(|t| t.0 >= lo && t.0 < hi && t.1 < 0.6).collect();
            let valid: Vec<f32> = picked.iter().filter(|t| t.3).map(|t| t.2).collect();
            (valid.iter().sum::<f32>() / valid.len().max(1) as f32, valid.len(), picked.len())
        };
        for (lo, hi) in [(-1.5, -0.5), (-0.5, 0.0), (0.0, 0.5), (0.5, 1.5)] {
            let (mean, valid, all) = ring(lo, hi);
            println!(
                "{name}: centres {lo} to {hi} texels outside the box: {valid}/{all} valid, mean E {:.3} π/2",
                mean / e_base
            );
        }
    }
    let texels = floor_texels(&scene, &lifted, &centres);
    // Every texel the box does not cover is valid, and those it hides by
    // more than the lift are not.
    let outside_invalid = texels.iter().filter(|t| t.0 > 0.0 && !t.3).count();
    assert_eq!(outside_invalid, 0, "texels outside the box flagged invalid");
    assert!(texels.iter().filter(|t| t.0 < -1.5).all(|t| !t.3), "a texel deep under the box baked as valid");
    // Along the middle of each side, the texels whose footprint the box's
    // wall cuts read what the floor at the wall's foot receives: half the
    // sky (πL/2, the wall cutting the hemisphere in two; black, it
    // reflects nothing), plus the sliver of sky past a 1 m wall within
    // half a texel of it.
    let straddling_all = texels.iter().filter(|t| t.0.abs() < 0.5 && t.1 < 0.6).count();
    let straddling: Vec<f32> = texels.iter().filter(|t| t.0.abs() < 0.5 && t.1 < 0.6 && t.3).map(|t| t.2).collect();
    assert_eq!(straddling.len(), straddling_all, "straddling texels flagged invalid");
    let mean = straddling.iter().sum::<f32>() / straddling.len() as f32;
    let expected_hi = e_base * (1.0 + 0.5 * TEXEL / (0.25 * TEXEL * TEXEL + BOX_HEIGHT * BOX_HEIGHT).sqrt());
    println!(
        "straddling texels: {} valid, mean E {:.4} (π/2 = {e_base:.4}, at half a texel {expected_hi:.4})",
        straddling.len(),
        mean
    );
    assert!(mean > 0.97 * e_base && mean < 1.02 * expected_hi, "straddling texels read {mean}");
    // Left buried, the same texels read dark where they are valid at all.
    let unlifted_texels = floor_texels(&scene, &unlifted, &centres);
    let dark: Vec<f32> = unlifted_texels.iter().filter(|t| t.0.abs() < 0.5 && t.1 < 0.6 && t.3).map(|t| t.2).collect();
    let dark_mean = dark.iter().sum::<f32>() / dark.len() as f32;
    assert!(dark_mean < 0.8 * e_base, "unlifted straddling texels read {dark_mean}");
}
