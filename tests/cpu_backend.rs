//! The CPU texel-major baker passes the analytic tests the GPU bake passes,
//! and the two agree on the Cornell box within their noise.

mod common;

use std::path::PathBuf;

use bundlebake::cpu::bake_cpu;
use bundlebake::scene::Scene;
use bundlebake::texels::LayoutSettings;
use common::*;
use glam::Vec3;

#[test]
fn cpu_open_plane_under_uniform_sky_receives_pi_l() {
    let dir = test_dir("cpu_plane");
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
    settings.sky = Vec3::splat(2.0);
    let output = bake_cpu(&scene, &settings, &mut |_| {}).unwrap();
    let mean = mean_texel_irradiance(&output, 0).x;
    let expected = 2.0 * std::f32::consts::PI;
    println!("CPU open plane: mean E {mean} vs {expected}");
    assert!((mean - expected).abs() < 0.01 * expected);
}

#[test]
fn cpu_closed_furnace_converges_to_pi_le_over_one_minus_rho() {
    let dir = test_dir("cpu_furnace");
    let path = write_gltf(
        &dir,
        "furnace",
        &closed_box("", Vec3::splat(-1.0), Vec3::new(1.0, 1.5, 2.0), MaterialSpec::emitter(0.5, 0.5)),
    );
    let scene = Scene::load(&path, 1).unwrap();
    let mut settings = test_settings();
    settings.bounces = 6;
    let output = bake_cpu(&scene, &settings, &mut |_| {}).unwrap();
    let converged = std::f32::consts::PI * 0.5 / 0.5;
    for l in 0..6 {
        let e = mean_texel_irradiance(&output, l).x;
        assert!((e - converged).abs() < 0.02 * converged, "wall {l}: {e} vs {converged}");
    }
    settings.bounces = 0;
    let direct = bake_cpu(&scene, &settings, &mut |_| {}).unwrap();
    let e = mean_texel_irradiance(&direct, 0).x;
    println!("CPU furnace: 0 bounces {e} (π·Le = {})", std::f32::consts::PI * 0.5);
    assert!((e - std::f32::consts::PI * 0.5).abs() < 0.01 * std::f32::consts::PI * 0.5);
}

#[test]
fn cpu_and_gpu_agree_on_the_cornell_box() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell-box/cornellBox-2.80-Eevee-gltf.gltf");
    let scene = Scene::load(&path, 1).unwrap();
    let mut settings = test_settings();
    settings.directions = 512;
    settings.bounces = 1;
    settings.bundle_resolution = 384;
    settings.layout = LayoutSettings { texels_per_meter: 8.0, ..LayoutSettings::default() };
    let gpu = bake_checked(&scene, &settings);
    let cpu = bake_cpu(&scene, &settings, &mut |_| {}).unwrap();
    for l in 0..gpu.texels.lightmaps.len() as u32 {
        let (g, c) = (mean_texel_irradiance(&gpu, l), mean_texel_irradiance(&cpu, l));
        let name = &scene.instances[gpu.texels.lightmaps[l as usize].instance].node_name;
        let difference = (g - c).length() / c.length();
        println!("{name}: GPU {g} CPU {c} relative difference {difference:.4}");
        assert!(difference < 0.05, "{name}: GPU and CPU means differ by {difference}");
    }
}
