//! Analytic scenes on lavapipe: each bake is checked against a closed form.

mod common;

use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;

#[test]
fn open_plane_under_uniform_sky_receives_pi_l() {
    let dir = test_dir("open_plane");
    let path = write_gltf(
        &dir,
        "plane",
        &[MeshSpec::quad(
            "plane",
            Vec3::new(-1.0, 0.0, 1.0),
            Vec3::X * 2.0,
            Vec3::Z * -2.0,
            MaterialSpec::diffuse(0.5),
        )],
    );
    let scene = Scene::load(&path, 1).unwrap();
    let mut settings = test_settings();
    settings.sky = Vec3::new(1.0, 0.5, 2.0);
    let output = bake_checked(&scene, &settings);
    let mean = mean_texel_irradiance(&output, 0);
    let expected = settings.sky * std::f32::consts::PI;
    let error = ((mean - expected) / expected).abs().max_element();
    println!("open plane: mean E {mean}, expected {expected}, relative error {error:.5}");
    assert!(error < 0.01, "mean E {mean} vs π·L = {expected}");
}

fn furnace(name: &str, bounces: u32) -> (f32, f32) {
    let (le, rho) = (0.5f32, 0.5f32);
    let dir = test_dir(name);
    let path = write_gltf(
        &dir,
        "furnace",
        &closed_box("", Vec3::splat(-1.0), Vec3::new(1.0, 1.5, 2.0), MaterialSpec::emitter(rho, le)),
    );
    let scene = Scene::load(&path, 1).unwrap();
    let mut settings = test_settings();
    settings.bounces = bounces;
    settings.sky = Vec3::ZERO;
    let output = bake_checked(&scene, &settings);
    let mut worst = 0f32;
    let mut mean = 0f32;
    for l in 0..output.texels.lightmaps.len() as u32 {
        let e = mean_texel_irradiance(&output, l);
        mean += e.x / output.texels.lightmaps.len() as f32;
        let expected = if bounces == 0 {
            std::f32::consts::PI * le
        } else {
            std::f32::consts::PI * le * (1.0 - rho.powi(bounces as i32 + 1)) / (1.0 - rho)
        };
        worst = worst.max(((e - Vec3::splat(expected)) / expected).abs().max_element());
    }
    (mean, worst)
}

#[test]
fn closed_furnace_without_bounces_receives_pi_le() {
    let (mean, worst) = furnace("furnace_direct", 0);
    println!("furnace, 0 bounces: mean E {mean}, worst wall error {worst:.5}");
    assert!(worst < 0.01);
}

#[test]
fn closed_furnace_converges_to_pi_le_over_one_minus_rho() {
    let bounces = 6;
    let (mean, worst) = furnace("furnace_bounces", bounces);
    let converged = std::f32::consts::PI * 0.5 / (1.0 - 0.5);
    let error = (mean - converged).abs() / converged;
    println!("furnace, {bounces} bounces: mean E {mean}, converged {converged}, error {error:.5}, worst wall vs truncated series {worst:.5}");
    assert!(error < 0.02);
    assert!(worst < 0.02);
}

/// View factor from a differential area to a parallel rectangle a × b at
/// height h with one corner straight above it.
fn corner_view_factor(a: f32, b: f32, h: f32) -> f32 {
    let (x, y) = (a / h, b / h);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / std::f32::consts::TAU
}

/// View factor from a point at (px, pz) on the floor to the square
/// [-s, s]² at height h, by splitting the square at the point.
fn square_view_factor(px: f32, pz: f32, s: f32, h: f32) -> f32 {
    [(s - px, s - pz), (s + px, s - pz), (s - px, s + pz), (s + px, s + pz)]
        .iter()
        .map(|&(a, b)| corner_view_factor(a, b, h))
        .sum()
}

#[test]
fn patch_under_parallel_square_occluder_matches_view_factor() {
    let (half, height, sky) = (1.0f32, 1.0f32, 1.0f32);
    let dir = test_dir("occluder");
    let path = write_gltf(
        &dir,
        "occluder",
        &[
            MeshSpec::quad(
                "patch",
                Vec3::new(-0.1, 0.0, 0.1),
                Vec3::X * 0.2,
                Vec3::Z * -0.2,
                MaterialSpec::diffuse(0.0),
            ),
            MeshSpec::quad(
                "occluder",
                Vec3::new(-half, height, -half),
                Vec3::X * 2.0 * half,
                Vec3::Z * 2.0 * half,
                MaterialSpec::diffuse(0.0),
            )
            .without_lightmap(),
        ],
    );
    let scene = Scene::load(&path, 1).unwrap();
    let mut settings = test_settings();
    settings.directions = 1024;
    settings.sky = Vec3::splat(sky);
    let output = bake_checked(&scene, &settings);
    let receivers = &output.texels.receivers;
    let (mut baked, mut analytic, mut n) = (0f32, 0f32, 0);
    for (r, kind) in receivers.kinds.iter().enumerate() {
        if !matches!(kind, bundlebake::texels::ReceiverKind::Texel { .. }) {
            continue;
        }
        let samples = &receivers.samples[r * 4..r * 4 + 4];
        let f: f32 =
            samples.iter().map(|s| square_view_factor(s.position[0], s.position[2], half, height)).sum::<f32>() / 4.0;
        analytic += std::f32::consts::PI * sky * (1.0 - f);
        baked += output.resolved.irradiance[r].x;
        n += 1;
    }
    let (baked, analytic) = (baked / n as f32, analytic / n as f32);
    let error = (baked - analytic).abs() / analytic;
    println!("occluded patch: baked E {baked}, analytic π·L·(1−F) {analytic}, relative error {error:.5}");
    assert!(error < 0.01);
}
