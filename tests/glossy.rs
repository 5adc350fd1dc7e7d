//! Glossy interreflection through the transfer atlas, against closed
//! forms by quadrature of the same BRDF (glTF's GGX lobe).

#[macro_use]
mod common;

use std::f32::consts::PI;

use bundlebake::bake::glossy::{ggx_specular, GlossyMode};
use bundlebake::bake::{Backend, BakeOutput, BakeSettings};
use bundlebake::directions::hemisphere_quadrature;
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;

scene_by_backend_matrix!(
    sun_on_a_glossy_floor_reaches_a_receiver_above_it,
    uniform_sky_over_a_glossy_floor_gives_pi_l_rho_hh
);

const HEIGHT: f32 = 0.5;
const FLOOR_HALF: f32 = 10.0;
const ROUGHNESS: f32 = 0.3;
const BASE: f32 = 0.9;

/// ρ_dir(θ): the floor's directional albedo for light from `theta` off the
/// normal, by quadrature over the hemisphere.
fn directional_albedo(theta: f32) -> f32 {
    // The floor's normal is +z in the quadrature's frame.
    let wi = Vec3::new(theta.sin(), 0.0, theta.cos());
    hemisphere_quadrature(600, |wo| ggx_specular(Vec3::splat(BASE), ROUGHNESS * ROUGHNESS, Vec3::Z, wi, wo).x * wo.z)
        as f32
}

/// A 20 m floor of white-ish metal (metallic 1, roughness 0.3, base colour
/// 0.9) and a 5 cm receiver of albedo 0 facing it from `HEIGHT` above.
fn glossy_floor(name: &str) -> Scene {
    let floor = MeshSpec::quad(
        "floor",
        Vec3::new(-FLOOR_HALF, 0.0, FLOOR_HALF),
        Vec3::X * 2.0 * FLOOR_HALF,
        Vec3::Z * -2.0 * FLOOR_HALF,
        MaterialSpec::diffuse(BASE),
    );
    let receiver = MeshSpec::quad(
        "receiver",
        Vec3::new(-0.025, HEIGHT, -0.025),
        Vec3::X * 0.05,
        Vec3::Z * 0.05,
        MaterialSpec::diffuse(0.0),
    );
    let mut scene = Scene::load(&write_gltf(&test_dir(name), "glossy_floor", &[floor, receiver]), 1).unwrap();
    let metal = &mut scene.materials[0];
    metal.metallic_factor = 1.0;
    metal.roughness_factor = ROUGHNESS;
    scene
}

fn floor_settings(backend: Backend) -> BakeSettings {
    BakeSettings { backend, directions: 2048, bundle_resolution: Some(256), layout: fixed_layout(8), ..test_settings() }
}

fn receiver_irradiance(scene: &Scene, output: &BakeOutput) -> f32 {
    mean_texel_irradiance(output, lightmap_of(scene, output, "receiver")).x
}

fn sun_on_a_glossy_floor_reaches_a_receiver_above_it(backend: Backend) {
    let mut scene = glossy_floor(&format!("glossy_sun_{backend:?}"));
    let theta = 45f32.to_radians();
    let lux = 1000.0;
    scene.lights.push(sun(Vec3::new(theta.sin(), -theta.cos(), 0.0), lux));
    let expected = lux * theta.cos() * directional_albedo(theta);
    let output = bake_checked(&scene, &floor_settings(backend));
    let glossy = receiver_irradiance(&scene, &output);
    let off = BakeSettings { glossy: GlossyMode::Off, ..floor_settings(backend) };
    let diffuse_only = receiver_irradiance(&scene, &bake_checked(&scene, &off));
    println!(
        "{backend:?}: receiver {glossy:.2} lx, E⊥·cos θs·ρ_dir = {expected:.2} lx ({:+.2}%); --glossy off {diffuse_only:.3}",
        (glossy / expected - 1.0) * 100.0
    );
    assert!((glossy / expected - 1.0).abs() < 0.02, "{glossy} against {expected}");
    assert!(diffuse_only.abs() < 1e-3 * expected, "a metal floor reflects nothing diffusely: {diffuse_only}");
    if backend == Backend::Vulkan {
        // With 2 × 2 tiles every tile of a direction reads what the last
        // direction wrote, so tiling changes nothing but the ray spacing.
        let tiled = BakeSettings { tiles: Some(2), ..floor_settings(backend) };
        let tiled = receiver_irradiance(&scene, &bake_checked(&scene, &tiled));
        println!("{backend:?}: 2 × 2 tiles {tiled:.2} lx ({:+.2}%)", (tiled / glossy - 1.0) * 100.0);
        assert!((tiled / glossy - 1.0).abs() < 0.01, "tiled {tiled} against {glossy}");
        // The receiver's workgroup has no glossy texel: the direction
        // passes dispatch it with the pipeline built without the transfer,
        // and every texel's light is the same to the bit.
        let unlisted = bake_checked(&scene, &BakeSettings { list_workgroups: false, ..floor_settings(backend) });
        let (listed, all) = (output.stats.bundles.gather_workgroups, unlisted.stats.bundles.gather_workgroups);
        println!(
            "{backend:?}: workgroups run with the transfer {} of {}, unlisted {}",
            listed.transfer, listed.run, all.transfer
        );
        assert_eq!(listed.run, all.run);
        assert!(listed.transfer > 0 && 2 * listed.transfer <= all.transfer, "{listed:?} against {all:?}");
        assert!(output.resolved.irradiance == unlisted.resolved.irradiance, "the lightmaps differ");
    }
}

fn uniform_sky_over_a_glossy_floor_gives_pi_l_rho_hh(backend: Backend) {
    let scene = glossy_floor(&format!("glossy_sky_{backend:?}"));
    // ρ_hh = (1/π) ∫ ρ_dir(θ) cos θ dω = 2 ∫ ρ_dir(θ) cos θ sin θ dθ.
    let steps = 90;
    let rho_hh: f32 = (0..steps)
        .map(|i| {
            let theta = (i as f32 + 0.5) / steps as f32 * PI / 2.0;
            2.0 * directional_albedo(theta) * theta.cos() * theta.sin() * (PI / 2.0 / steps as f32)
        })
        .sum();
    // The sky reaches the receiver only through the atlas's history of
    // random incident directions: more directions than the sun needs
    // (seeds 1–5 at 8192 land within −0.2% … +1.2%; at 2048 within ±4%).
    let settings = BakeSettings { sky: Vec3::ONE, directions: 8192, ..floor_settings(backend) };
    let e = receiver_irradiance(&scene, &bake_checked(&scene, &settings));
    let expected = PI * rho_hh;
    println!(
        "{backend:?}: receiver {e:.4}, π·L·ρ_hh = {expected:.4} ({:+.2}%), ρ_hh = {rho_hh:.4}",
        (e / expected - 1.0) * 100.0
    );
    assert!((e / expected - 1.0).abs() < 0.02, "{e} against {expected}");
}

/// A 4 m floor and above it a 1 m panel facing down, both of albedo 0.5,
/// under a uniform sky: the panel's light is the floor's reflection.
fn panel_over_floor(name: &str) -> Scene {
    let floor =
        MeshSpec::quad("floor", Vec3::new(-2.0, 0.0, 2.0), Vec3::X * 4.0, Vec3::Z * -4.0, MaterialSpec::diffuse(0.5));
    let panel = MeshSpec::quad("panel", Vec3::new(-0.5, 0.5, -0.5), Vec3::X, Vec3::Z, MaterialSpec::diffuse(0.5));
    Scene::load(&write_gltf(&test_dir(name), "panel", &[floor, panel]), 1).unwrap()
}

#[test]
fn lambert_through_the_atlas_matches_the_diffuse_path() {
    let scene = panel_over_floor("glossy_lambert_atlas");
    for backend in [Backend::Vulkan, Backend::Cpu] {
        let base = BakeSettings { backend, sky: Vec3::ONE, directions: 2048, bounces: None, ..floor_settings(backend) };
        let diffuse = bake_checked(&scene, &BakeSettings { glossy: GlossyMode::Off, ..base.clone() });
        let atlas = bake_checked(&scene, &BakeSettings { glossy: GlossyMode::LambertThroughAtlas, ..base.clone() });
        let seed_pair = bake_checked(&scene, &BakeSettings { glossy: GlossyMode::Off, seed: 2, ..base });
        for name in ["panel", "floor"] {
            let mean = |o: &BakeOutput| mean_texel_irradiance(o, lightmap_of(&scene, o, name)).x;
            let (d, a, s) = (mean(&diffuse), mean(&atlas), mean(&seed_pair));
            println!(
                "{backend:?} {name}: diffuse path {d:.4}, through the atlas {a:.4} ({:+.2}%), seed pair {:+.2}%",
                (a / d - 1.0) * 100.0,
                (s / d - 1.0) * 100.0
            );
            assert!((a / d - 1.0).abs() < 0.015 + 3.0 * (s / d - 1.0).abs(), "{backend:?} {name}: {a} against {d}");
        }
    }
}

#[test]
fn a_closed_room_of_glossy_white_metal_never_gains_energy() {
    let dir = test_dir("glossy_energy");
    let meshes = closed_box("", Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0), MaterialSpec::emitter(0.9, 1.0));
    let lambert = Scene::load(&write_gltf(&dir, "room", &meshes), 1).unwrap();
    let mut metal = lambert.clone();
    for material in &mut metal.materials {
        material.metallic_factor = 1.0;
        material.roughness_factor = ROUGHNESS;
    }
    for backend in [Backend::Vulkan, Backend::Cpu] {
        let settings = BakeSettings { backend, directions: 1024, bounces: None, ..floor_settings(backend) };
        let white = bake_checked(&lambert, &settings);
        let glossy = bake_checked(&metal, &settings);
        let furnace = PI / (1.0 - 0.9);
        for l in 0..white.texels.lightmaps.len() as u32 {
            let (w, g) = (mean_texel_irradiance(&white, l).x, mean_texel_irradiance(&glossy, l).x);
            println!(
                "{backend:?} wall {l}: Lambert white {w:.3} (π·Le/(1−ρ) = {furnace:.3}), glossy white metal {g:.3}"
            );
            assert!(g <= w * 1.01, "{backend:?} wall {l}: the metal room gained energy: {g} > {w}");
            // An independent random walk of the same BRDF (400 K paths)
            // puts the floor's centre at about 23; one bounce alone gives
            // π·(1 + 0.85). Both backends fall short of the first (the
            // atlas's history lags each link of a long chain; the CPU's
            // uniform samples of a peaked lobe are heavy-tailed), never of
            // the second.
            assert!(g > PI * 1.85, "{backend:?} wall {l}: the metal room lost its reflection: {g}");
        }
    }
}
