//! The default bounce scheme against closed forms and against many Jacobi
//! passes, on both backends: how close it gets, for how many directions,
//! and at what noise.

#[macro_use]
mod common;

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::bake::{Backend, BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;

scene_by_backend_matrix!(
    furnace_of_albedo_half_converges_within_half_a_percent_for_two_and_a_half_passes,
    furnace_of_albedo_nine_tenths_converges_within_one_percent_for_four_passes,
    closed_room_matches_sixty_four_jacobi_bounces_within_noise,
    converged_noise_is_within_a_fifth_of_one_pass,
    a_bright_first_bounce_leaves_the_second_its_directions,
    exact_bounces_without_emission_or_sky_skip_the_pass_that_would_gather_nothing,
    a_metal_box_s_reflection_of_the_point_light_bounces_in_the_converged_cache,
);

/// Converged bounces (no `--bounces`) on the test settings.
fn converged(backend: Backend, directions: u32) -> BakeSettings {
    BakeSettings { backend, directions, bounces: None, ..test_settings() }
}

/// The closed furnace with walls of emission `le` and albedo `rho`: the
/// mean E over the walls, its error against π·Le/(1−ρ), and the directions
/// traced over those of one pass.
fn furnace(backend: Backend, rho: f32) -> (f32, f32, f64) {
    let le = 0.5f32;
    let dir = test_dir(&format!("bounces_furnace_{rho}_{backend:?}"));
    let path = write_gltf(
        &dir,
        "furnace",
        &closed_box("", Vec3::splat(-1.0), Vec3::new(1.0, 1.5, 2.0), MaterialSpec::emitter(rho, le)),
    );
    let scene = Scene::load(&path, 1).unwrap();
    let settings = converged(backend, 256);
    let output = bake_checked(&scene, &settings);
    let walls = output.texels.lightmaps.len() as u32;
    let mean = (0..walls).map(|l| mean_texel_irradiance(&output, l).x).sum::<f32>() / walls as f32;
    let expected = std::f32::consts::PI * le / (1.0 - rho);
    let cost = output.stats.bounce.directions_traced as f64 / f64::from(settings.directions);
    println!(
        "{backend:?} furnace ρ = {rho}: mean E {mean} vs {expected} ({:.3}%), {} bounces, {cost:.2} passes, estimated truncation {:.3}%",
        100.0 * (mean - expected).abs() / expected,
        output.stats.bounce.bounces,
        100.0 * output.stats.bounce.estimated_truncation
    );
    (mean, (mean - expected).abs() / expected, cost)
}

fn furnace_of_albedo_half_converges_within_half_a_percent_for_two_and_a_half_passes(backend: Backend) {
    let (_, error, cost) = furnace(backend, 0.5);
    assert!(error < 0.005, "error {error}");
    assert!(cost <= 2.5, "{cost} passes");
}

fn furnace_of_albedo_nine_tenths_converges_within_one_percent_for_four_passes(backend: Backend) {
    let (_, error, cost) = furnace(backend, 0.9);
    assert!(error < 0.01, "error {error}");
    assert!(cost <= 4.0, "{cost} passes");
}

/// The point-lit room: the direct light is exact, the rest is bounces.
/// Each test writes its own copy (`test` names it), as tests run at once.
fn room(backend: Backend, test: &str) -> Scene {
    point_lit_room(&format!("bounces_room_{test}_{backend:?}"))
}

/// Every valid texel's irradiance (mean of R, G, B), in receiver order.
fn texel_values(output: &BakeOutput) -> Vec<Option<f32>> {
    let receivers = &output.texels.receivers;
    (0..receivers.len())
        .map(|r| {
            (matches!(receivers.kinds[r], ReceiverKind::Texel { .. }) && !output.resolved.invalid[r])
                .then(|| output.resolved.irradiance[r].dot(Vec3::splat(1.0 / 3.0)))
        })
        .collect()
}

/// RMS difference of two bakes' texels over the mean, and the mean.
fn relative_rms(a: &[Option<f32>], b: &[Option<f32>]) -> (f32, f32) {
    let pairs: Vec<(f32, f32)> = a.iter().zip(b).filter_map(|(x, y)| Some(((*x)?, (*y)?))).collect();
    let mean = pairs.iter().map(|p| p.1).sum::<f32>() / pairs.len() as f32;
    let mse = pairs.iter().map(|(x, y)| (x - y).powi(2)).sum::<f32>() / pairs.len() as f32;
    (mse.sqrt() / mean, mean)
}

fn closed_room_matches_sixty_four_jacobi_bounces_within_noise(backend: Backend) {
    let scene = room(backend, "jacobi");
    let base = BakeSettings { bundle_resolution: Some(128), layout: fixed_layout(8), ..converged(backend, 128) };
    let converged_bake = bake_checked(&scene, &base);
    let other_seed = bake_checked(&scene, &BakeSettings { seed: 2, ..base.clone() });
    let jacobi = bake_checked(&scene, &BakeSettings { bounces: Some(64), seed: 3, ..base.clone() });
    let (noise, _) = relative_rms(&texel_values(&converged_bake), &texel_values(&other_seed));
    let (per_texel, jacobi_mean) = relative_rms(&texel_values(&converged_bake), &texel_values(&jacobi));
    let (_, converged_mean) = relative_rms(&texel_values(&jacobi), &texel_values(&converged_bake));
    let (_, other_mean) = relative_rms(&texel_values(&jacobi), &texel_values(&other_seed));
    let mean_error = (converged_mean - jacobi_mean).abs() / jacobi_mean;
    // The mean over all texels is noisy too, since every texel of a pass
    // shares its directions (or, on the CPU, the cheap bounces' rays): the
    // seed pair says how much.
    let mean_noise = (converged_mean - other_mean).abs() / jacobi_mean;
    println!(
        "{backend:?} room: {} bounces in {:.2} passes; mean E {converged_mean} against {jacobi_mean} for 64 Jacobi \
         bounces ({:.3}%; seed pair {:.3}%), per-texel RMS {:.3}% against seed-pair noise {:.3}%",
        converged_bake.stats.bounce.bounces,
        converged_bake.stats.bounce.directions_traced as f64 / 128.0,
        100.0 * mean_error,
        100.0 * mean_noise,
        100.0 * per_texel,
        100.0 * noise
    );
    // Both bakes are noisy, the Jacobi one about as much as one member of
    // the seed pair: their difference stays within the pair's noise.
    assert!(per_texel < 1.3 * noise, "per-texel RMS {per_texel} against seed-pair noise {noise}");
    assert!(mean_error < 0.01f32.max(3.0 * mean_noise), "mean E differs by {mean_error} (seed pair: {mean_noise})");
}

fn converged_noise_is_within_a_fifth_of_one_pass(backend: Backend) {
    let scene = room(backend, "noise");
    let base = BakeSettings { bundle_resolution: Some(128), layout: fixed_layout(8), ..converged(backend, 128) };
    let pair = |settings: &BakeSettings| {
        let a = bake_checked(&scene, settings);
        let b = bake_checked(&scene, &BakeSettings { seed: 2, ..settings.clone() });
        (relative_rms(&texel_values(&a), &texel_values(&b)).0, a.stats.bounce.bounces)
    };
    let (converged_noise, bounces) = pair(&base);
    // One pass of the same directions over a converged cache: the last of
    // as many Jacobi passes as the converged bake had bounces.
    let (one_pass_noise, _) = pair(&BakeSettings { bounces: Some(bounces), ..base.clone() });
    println!(
        "{backend:?} room: seed-pair noise {:.3}% converged ({bounces} bounces) against {:.3}% for one pass",
        100.0 * converged_noise,
        100.0 * one_pass_noise
    );
    assert!(converged_noise <= 1.2 * one_pass_noise, "{converged_noise} against {one_pass_noise}");
}

/// A point light just under the ceiling lights a few texels brightly: the
/// first bounce's mean over the receivers exceeds the direct light's. The
/// second bounce, which carries most of the rest, must still get its share
/// of directions (no fewer than any fainter bounce after it), and the
/// progress the bake reports must expect about the directions it traces.
/// Predicted from the first's share of what lit it, above 1, the series
/// had looked endless: the second bounce got the fewest directions (4 of
/// 128, against 32 for the third) and the progress bar expected 2 240
/// directions of a bake that traced 292.
fn a_bright_first_bounce_leaves_the_second_its_directions(backend: Backend) {
    let scene = hot_spot_room(&format!("bounces_hot_spot_{backend:?}"));
    let settings = BakeSettings {
        bundle_resolution: None,
        bounce_light_samples: 0,
        layout: fixed_layout(16),
        ..converged(backend, 128)
    };
    let mut expected = 0u64;
    let output = bake_checked_with_events(&scene, &settings, &mut |event| {
        if let bundlebake::bake::BakeEvent::Progress(p) = event {
            expected = expected.max(p.directions_total);
        }
    });
    let bounces = &output.stats.bounce.per_bounce;
    let directions: Vec<u32> = bounces.iter().map(|b| b.directions).collect();
    let traced = output.stats.bounce.directions_traced;
    println!(
        "{backend:?}: directions per bounce {directions:?}, means {:?}; progress expected at most {expected} of \
         {traced} traced",
        bounces.iter().map(|b| (b.mean_irradiance * 1e3).round() / 1e3).collect::<Vec<_>>()
    );
    assert!(bounces[1].mean_irradiance > 0.0 && bounces[2].mean_irradiance > 0.5 * bounces[1].mean_irradiance);
    for (k, bounce) in bounces.iter().enumerate().skip(1) {
        for later in &bounces[k + 1..] {
            assert!(
                later.mean_irradiance > bounce.mean_irradiance || later.directions <= bounce.directions,
                "bounce {k} got fewer directions than a fainter later one: {directions:?}"
            );
        }
    }
    assert!(expected <= 2 * traced, "the progress expected {expected} directions of {traced}");
}

/// `--bounces B` in a scene lit by punctual lights alone: pass 0 would
/// rasterize a cache with no emission under a black sky, so the bake runs
/// B passes, not B + 1. A sky too faint to add any light makes the bake
/// trace pass 0 again, and the lightmaps must come out the same.
fn exact_bounces_without_emission_or_sky_skip_the_pass_that_would_gather_nothing(backend: Backend) {
    let scene = room(backend, "skipped_pass");
    let settings = BakeSettings {
        backend,
        directions: 64,
        bounces: Some(2),
        sky: Vec3::ZERO,
        bundle_resolution: Some(128),
        layout: fixed_layout(8),
        ..test_settings()
    };
    let skipped = bake_checked(&scene, &settings);
    let traced = bake_checked(&scene, &BakeSettings { sky: Vec3::splat(1e-30), ..settings.clone() });
    let (passes, all_passes) = (skipped.stats.bounce.passes, traced.stats.bounce.passes);
    let (difference, mean) = relative_rms(&texel_values(&skipped), &texel_values(&traced));
    println!(
        "{backend:?}: {passes} passes ({} directions) against {all_passes} ({}); lightmaps differ by {difference:e} \
         of the mean {mean}",
        skipped.stats.bounce.directions_traced, traced.stats.bounce.directions_traced
    );
    assert_eq!((passes, skipped.stats.bounce.directions_traced), (2, 128));
    assert_eq!((all_passes, traced.stats.bounce.directions_traced), (3, 192));
    assert!(difference < 1e-5, "the skipped pass changed the lightmaps by {difference} of their mean");
}

/// The point-lit room with its box of smooth metal: the box reflects the
/// point light's direct light onto the ceiling, and that light bounces on
/// through the room. The scene has no sky and no emission, so the
/// converged bake has no pass 0; its first bounce must carry the box's
/// reflection of the direct light into the cache, or the cache never holds
/// it nor its bounces (only the final gather sees it once), and the room
/// reads dark against as many Jacobi bounces as matter, whose every pass
/// holds it.
fn a_metal_box_s_reflection_of_the_point_light_bounces_in_the_converged_cache(backend: Backend) {
    let dir = test_dir(&format!("bounces_metal_box_{backend:?}"));
    let meshes = room_meshes(Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 0.8, 0.5), MaterialSpec::diffuse(0.9));
    let light = point_light(100.0, Vec3::new(0.4, 2.2, 0.8));
    let mut scene = Scene::load(&write_gltf_with_lights(&dir, "room", &meshes, &[light]), 1).unwrap();
    assert_eq!(scene.materials.len(), meshes.len());
    for (material, mesh) in scene.materials.iter_mut().zip(&meshes) {
        if mesh.name.starts_with("box_") {
            material.metallic_factor = 1.0;
            material.roughness_factor = 0.3;
        }
    }
    let base = BakeSettings { bundle_resolution: Some(128), layout: fixed_layout(8), ..converged(backend, 256) };
    let room_mean = |output: &BakeOutput| {
        let means: Vec<f32> = ["floor", "ceiling", "wall_x0", "wall_x1", "wall_z0", "wall_z1"]
            .iter()
            .map(|name| mean_texel_irradiance(output, lightmap_of(&scene, output, name)).x)
            .collect();
        means.iter().sum::<f32>() / means.len() as f32
    };
    let converged_bake = bake_checked(&scene, &base);
    let other_seed = bake_checked(&scene, &BakeSettings { seed: 2, ..base.clone() });
    let jacobi = bake_checked(&scene, &BakeSettings { bounces: Some(24), seed: 3, ..base.clone() });
    let (c, c2, j) = (room_mean(&converged_bake), room_mean(&other_seed), room_mean(&jacobi));
    let (error, noise) = ((c - j).abs() / j, (c - c2).abs() / j);
    println!(
        "{backend:?}: room mean E {c} converged ({} bounces), {c2} at another seed, {j} for 24 Jacobi bounces: \
         {:.2}% apart (seed pair {:.2}%)",
        converged_bake.stats.bounce.bounces,
        100.0 * error,
        100.0 * noise
    );
    // Measured: CPU 0.04% apart (1.83% dark before the first bounce took
    // the reflection), Vulkan 1.13% (3.00%): the bundles' short bounce
    // passes start their glossy chains cold (src/bake/glossy.rs), which
    // Jacobi's long passes do not.
    assert!(error < 0.015f32.max(3.0 * noise), "the converged room is {:.2}% off 24 Jacobi bounces", 100.0 * error);
}
