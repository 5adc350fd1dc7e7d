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
        &[MeshSpec::quad("plane", Vec3::new(-1.0, 0.0, 1.0), Vec3::X * 2.0, Vec3::Z * -2.0, MaterialSpec::diffuse(0.5))],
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
    let path = write_gltf(&dir, "furnace", &closed_box("", Vec3::splat(-1.0), Vec3::new(1.0, 1.5, 2.0), MaterialSpec::emitter(rho, le)));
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
