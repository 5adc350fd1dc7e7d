//! Irradiance volumes against closed forms.

mod common;

use bundlebake::scene::Scene;
use bundlebake::volume::VolumeGrid;
use common::*;
use glam::Vec3;
use rand::{Rng, SeedableRng};

fn random_normals(count: usize) -> Vec<Vec3> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    (0..count)
        .map(|_| loop {
            let v = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            if v.length() > 0.1 && v.length() <= 1.0 {
                break v.normalize();
            }
        })
        .collect()
}

#[test]
fn uniform_sky_in_an_empty_scene_gives_pi_l_for_every_normal() {
    let scene = Scene {
        path: "empty".into(),
        instances: vec![],
        materials: vec![],
        lights: vec![],
        cameras: vec![],
        nodes: vec![],
        warnings: vec![],
    };
    let mut settings = test_settings();
    settings.sky = Vec3::new(0.5, 1.0, 2.0);
    settings.volume = Some(VolumeGrid::new(Vec3::splat(-1.0), Vec3::ONE, None, Some([3, 3, 3])).unwrap());
    let output = bake_checked(&scene, &settings);
    let volume = output.volume.expect("volume");
    let expected = settings.sky * std::f32::consts::PI;
    let mut worst = 0f32;
    for n in random_normals(200) {
        for p in [Vec3::ZERO, Vec3::new(0.7, -0.3, 0.2)] {
            let e = volume.irradiance(p, n);
            worst = worst.max(((e - expected) / expected).abs().max_element());
        }
    }
    println!("uniform sky: worst relative error over 200 normals {worst:.5}");
    assert!(worst < 0.01);
    assert_eq!(volume.invalid.iter().filter(|&&i| i).count(), 0);
}

/// View factor from a differential area to a parallel rectangle a × b at
/// distance h with one corner straight in front of it.
fn corner_view_factor(a: f32, b: f32, h: f32) -> f32 {
    let (x, y) = (a / h, b / h);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / std::f32::consts::TAU
}

#[test]
fn probe_beside_a_red_wall_sees_red_from_that_side_only() {
    let (half, distance, le) = (1.0f32, 1.0f32, 2.0f32);
    let dir = test_dir("volume_wall");
    let wall = MeshSpec::quad(
        "wall",
        Vec3::new(-half, -half, 0.0),
        Vec3::X * 2.0 * half,
        Vec3::Y * 2.0 * half,
        MaterialSpec { base_color: [0.0; 3], emissive: [le, 0.0, 0.0], double_sided: false },
    )
    .without_lightmap();
    let scene = Scene::load(&write_gltf(&dir, "wall", &[wall]), 1).unwrap();
    let mut settings = test_settings();
    settings.directions = 1024;
    let probe = Vec3::new(0.0, 0.0, distance);
    settings.volume = Some(VolumeGrid::new(probe - 0.01, probe + 0.01, None, Some([1, 1, 1])).unwrap());
    let output = bake_checked(&scene, &settings);
    let volume = output.volume.expect("volume");
    let toward = volume.irradiance(probe, Vec3::NEG_Z);
    let away = volume.irradiance(probe, Vec3::Z);
    let analytic = std::f32::consts::PI * le * 4.0 * corner_view_factor(half, half, distance);
    let error = (toward.x - analytic).abs() / analytic;
    println!("facing the wall {toward} (analytic {analytic}, error {error:.4}); facing away {away}");
    assert!(error < 0.03);
    assert!(away.x.abs() < 0.1 * toward.x, "SH L2 ringing should stay small behind the probe");
    assert!(toward.y.abs() < 1e-3 && toward.z.abs() < 1e-3, "only red light here");
}

#[test]
fn probe_inside_a_closed_box_is_flagged_and_repaired() {
    let dir = test_dir("volume_box");
    let meshes: Vec<MeshSpec> = solid_box("box_", Vec3::splat(-0.2), Vec3::splat(0.2), MaterialSpec::diffuse(0.5))
        .into_iter()
        .map(MeshSpec::without_lightmap)
        .collect();
    let scene = Scene::load(&write_gltf(&dir, "box", &meshes), 1).unwrap();
    let mut settings = test_settings();
    settings.sky = Vec3::ONE;
    settings.volume =
        Some(VolumeGrid::new(Vec3::new(-1.5, -0.5, -0.5), Vec3::new(1.5, 0.5, 0.5), None, Some([3, 1, 1])).unwrap());
    let output = bake_checked(&scene, &settings);
    let volume = output.volume.expect("volume");
    println!("back-face fractions {:?}, repaired {}", volume.back_face_fraction, volume.repaired);
    assert_eq!(volume.invalid, vec![false, true, false]);
    assert_eq!(volume.repaired, 1);
    let n = Vec3::Y;
    let mean_of_neighbours = (volume.probe_irradiance(0, n) + volume.probe_irradiance(2, n)) * 0.5;
    assert!((volume.probe_irradiance(1, n) - mean_of_neighbours).length() < 1e-5);
    assert!(volume.probe_irradiance(0, n).x > 2.0, "outside probes see the sky");
}
