//! Every analytic scene with every backend, as pbrt-v4's integrator tests
//! run every analytic scene with every integrator: each bake is checked
//! against a closed form, on the ray-bundle tracer (Vulkan, lavapipe here)
//! and on the texel-major CPU tracer, through the same driver.

#[macro_use]
mod common;

use bundlebake::bake::lights::triangle_irradiance;
use bundlebake::bake::texels::ReceiverKind;
use bundlebake::bake::{Backend, BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::{Quat, Vec3};
use serde_json::json;

scene_by_backend_matrix!(
    open_plane_under_uniform_sky_receives_pi_l,
    open_plane_under_uniform_sky_with_converged_bounces_receives_pi_l,
    closed_furnace_without_bounces_receives_pi_le,
    closed_furnace_converges_to_pi_le_over_one_minus_rho,
    patch_under_parallel_square_occluder_matches_view_factor,
    point_light_gives_i_cos_over_d_squared,
    small_square_emitter_gives_its_view_factor,
    strip_of_many_emitting_triangles_gives_its_view_factor,
    strip_seen_past_an_edge_gives_the_view_factor_of_its_visible_part,
    ceiling_beside_a_strip_hung_from_it_gives_its_view_factor,
    floor_meeting_a_ramp_sees_the_sky_past_it,
);

fn settings_for(backend: Backend) -> BakeSettings {
    BakeSettings { backend, ..test_settings() }
}

fn open_plane_under_uniform_sky_receives_pi_l(backend: Backend) {
    open_plane(backend, Some(0));
}

/// The plane cannot see itself: every bounce adds nothing, and the sky is
/// counted once however many bounces the converged scheme traces.
fn open_plane_under_uniform_sky_with_converged_bounces_receives_pi_l(backend: Backend) {
    open_plane(backend, None);
}

fn open_plane(backend: Backend, bounces: Option<u32>) {
    let dir = test_dir(&format!("open_plane_{bounces:?}_{backend:?}"));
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
    let mut settings = settings_for(backend);
    settings.sky = Vec3::new(1.0, 0.5, 2.0);
    settings.bounces = bounces;
    let output = bake_checked(&scene, &settings);
    let mean = mean_texel_irradiance(&output, 0);
    let expected = settings.sky * std::f32::consts::PI;
    let error = ((mean - expected) / expected).abs().max_element();
    let traced = output.stats.bounce.bounces;
    println!(
        "{backend:?} open plane, bounces {bounces:?}: mean E {mean}, expected {expected}, relative error {error:.5}, \
         {traced} bounce(s) traced"
    );
    assert!(error < 0.01, "mean E {mean} vs π·L = {expected}");
    if bounces.is_none() {
        // Bounce 1 meets nothing but the sky, which the sky's own pass
        // already gave: it adds nothing, and the scheme stops there.
        assert!(traced <= 2, "{traced} bounces: the sky came back with each");
    }
}

/// The closed furnace (every wall Le = ρ = 0.5) after `bounces` bounces:
/// (mean E over the walls, worst wall's error against the truncated series).
fn furnace(backend: Backend, bounces: u32) -> (f32, f32) {
    let (le, rho) = (0.5f32, 0.5f32);
    let dir = test_dir(&format!("furnace_{bounces}_{backend:?}"));
    let path = write_gltf(
        &dir,
        "furnace",
        &closed_box("", Vec3::splat(-1.0), Vec3::new(1.0, 1.5, 2.0), MaterialSpec::emitter(rho, le)),
    );
    let scene = Scene::load(&path, 1).unwrap();
    let mut settings = settings_for(backend);
    settings.bounces = Some(bounces);
    let output = bake_checked(&scene, &settings);
    let expected = std::f32::consts::PI * le * (1.0 - rho.powi(bounces as i32 + 1)) / (1.0 - rho);
    let walls = output.texels.lightmaps.len() as u32;
    let (mut worst, mut mean) = (0f32, 0f32);
    for l in 0..walls {
        let e = mean_texel_irradiance(&output, l);
        mean += e.x / walls as f32;
        worst = worst.max(((e - Vec3::splat(expected)) / expected).abs().max_element());
    }
    (mean, worst)
}

fn closed_furnace_without_bounces_receives_pi_le(backend: Backend) {
    let (mean, worst) = furnace(backend, 0);
    println!("{backend:?} furnace, 0 bounces: mean E {mean}, worst wall error {worst:.5}");
    assert!(worst < 0.01);
}

fn closed_furnace_converges_to_pi_le_over_one_minus_rho(backend: Backend) {
    let bounces = 6;
    let (mean, worst) = furnace(backend, bounces);
    let converged = std::f32::consts::PI * 0.5 / (1.0 - 0.5);
    let error = (mean - converged).abs() / converged;
    println!(
        "{backend:?} furnace, {bounces} bounces: mean E {mean}, converged {converged}, error {error:.5}, worst wall vs truncated series {worst:.5}"
    );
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

fn patch_under_parallel_square_occluder_matches_view_factor(backend: Backend) {
    let (half, height, sky) = (1.0f32, 1.0f32, 1.0f32);
    let dir = test_dir(&format!("occluder_{backend:?}"));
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
    let mut settings = settings_for(backend);
    settings.directions = 1024;
    settings.sky = Vec3::splat(sky);
    let output = bake_checked(&scene, &settings);
    let receivers = &output.texels.receivers;
    let (mut baked, mut analytic, mut n) = (0f32, 0f32, 0);
    for (r, kind) in receivers.kinds.iter().enumerate() {
        if !matches!(kind, ReceiverKind::Texel { .. }) {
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
    println!("{backend:?} occluded patch: baked E {baked}, analytic π·L·(1−F) {analytic}, relative error {error:.5}");
    assert!(error < 0.01);
}

/// The valid lightmap texels of `output`: each one's irradiance and the
/// points of its four footprint samples, over which a closed form is
/// averaged as the texel averages the light, with their geometric normals.
fn valid_texels(output: &BakeOutput) -> impl Iterator<Item = (Vec3, [Vec3; 4], [Vec3; 4])> + '_ {
    let receivers = &output.texels.receivers;
    receivers.kinds.iter().enumerate().filter_map(move |(r, kind)| {
        if !matches!(kind, ReceiverKind::Texel { .. }) || output.resolved.invalid[r] {
            return None;
        }
        let sample = |k: usize| &receivers.samples[r * 4 + k];
        let points = std::array::from_fn(|k| Vec3::from_slice(&sample(k).position[..3]));
        let normals = std::array::from_fn(|k| Vec3::from_slice(&sample(k).geometric_normal[..3]));
        Some((output.resolved.irradiance[r], points, normals))
    })
}

/// The mean of `f` over a texel's footprint points.
fn footprint_mean(points: &[Vec3; 4], f: impl Fn(Vec3) -> f32) -> f32 {
    points.iter().map(|&p| f(p)).sum::<f32>() / 4.0
}

fn point_light_gives_i_cos_over_d_squared(backend: Backend) {
    let dir = test_dir(&format!("point_{backend:?}"));
    let (intensity, h) = (50.0f32, 1.0f32);
    let light_position = Vec3::new(0.3, h, -0.2);
    let floor =
        MeshSpec::quad("floor", Vec3::new(-2.0, 0.0, 2.0), Vec3::X * 4.0, Vec3::Z * -4.0, MaterialSpec::diffuse(0.5));
    let light = LightSpec {
        light: json!({"type": "point", "intensity": intensity, "color": [1.0, 0.5, 0.25]}),
        translation: light_position,
        rotation: Quat::IDENTITY,
    };
    let scene = Scene::load(&write_gltf_with_lights(&dir, "point", &[floor], &[light]), 1).unwrap();
    assert_eq!(scene.lights.len(), 1);
    let mut settings = settings_for(backend);
    settings.directions = 8;
    let output = bake_checked(&scene, &settings);
    let mut worst = 0f32;
    for (e, points, _) in valid_texels(&output) {
        let analytic = footprint_mean(&points, |p| {
            let to_point = p - light_position;
            intensity * (-to_point.normalize()).dot(Vec3::Y) / to_point.length_squared()
        });
        worst = worst.max((e.x - analytic).abs() / analytic);
        assert!((e.y / e.x - 0.5).abs() < 1e-3, "light colour: {e} vs analytic {analytic}");
    }
    println!("{backend:?} point light: worst texel error {worst:.6}");
    assert!(worst < 0.01);
}

/// Irradiance from the rectangle [x0, x0 + a] × [z0, z0 + b] of radiance
/// `le`, parallel to the floor at height h above the floor point
/// (px, pz): the corner view factor is odd in a and b, so the rectangle
/// anywhere above the point is four of them.
fn rectangle_irradiance(le: f32, (px, pz): (f32, f32), (x0, z0): (f32, f32), (a, b): (f32, f32), h: f32) -> f32 {
    let (x0, z0) = (x0 - px, z0 - pz);
    let (x1, z1) = (x0 + a, z0 + b);
    let f = |a, b| corner_view_factor(a, b, h);
    le * std::f32::consts::PI * (f(x1, z1) - f(x0, z1) - f(x1, z0) + f(x0, z0))
}

/// The radiance, length and width of the strip of [`strip_over_a_floor`].
const STRIP_LE: f32 = 3.0;
const STRIP_LENGTH: f32 = 2.0;
const STRIP_WIDTH: f32 = 0.04;

/// An emitting strip along x (`STRIP_LENGTH` × `STRIP_WIDTH`, radiance
/// `STRIP_LE`, facing down, 400 triangles, no lightmap) at height `h` over
/// the 3 m × 1.5 m floor under it: the strip's corner, the floor, the strip.
fn strip_over_a_floor(h: f32) -> (Vec3, MeshSpec, MeshSpec) {
    let corner = Vec3::new(-0.5 * STRIP_LENGTH, h, -0.5 * STRIP_WIDTH);
    let floor =
        MeshSpec::quad("floor", Vec3::new(-1.5, 0.0, 0.75), Vec3::X * 3.0, Vec3::Z * -1.5, MaterialSpec::diffuse(0.5));
    let emitter = MaterialSpec::emitter(0.0, STRIP_LE);
    let strip = MeshSpec::strip("strip", corner, Vec3::X * STRIP_LENGTH, Vec3::Z * STRIP_WIDTH, 200, emitter)
        .without_lightmap();
    (corner, floor, strip)
}

/// A 2 m × 4 cm emitting strip (Le = 3, facing down) 25 cm above a floor,
/// made of 400 triangles, more than its 48 samples: its triangles are
/// merged into patches that tile it, and the floor receives the strip's
/// view factor at every texel, beside it as under it, where the direction
/// bundles would meet it in at most 5% of their directions (under its
/// middle) and streak. Unmerged, it would stay with the bundles.
fn strip_of_many_emitting_triangles_gives_its_view_factor(backend: Backend) {
    let dir = test_dir(&format!("strip_emitter_{backend:?}"));
    let (le, h, length, width) = (STRIP_LE, 0.25f32, STRIP_LENGTH, STRIP_WIDTH);
    let (corner, floor, strip) = strip_over_a_floor(h);
    let scene = Scene::load(&write_gltf(&dir, "strip_emitter", &[floor, strip]), 1).unwrap();
    let output = bake_checked(&scene, &settings_for(backend));
    let record = &output.stats.emitters[0];
    assert!(record.samples > 0, "the strip is sampled: {record:?}");
    assert!(record.patches <= record.samples as usize && record.elements == 400, "merged: {record:?}");
    let (worst, ratio) = rectangle_errors(&output, le, (corner.x, corner.z), (length, width), h);
    println!(
        "{backend:?} strip emitter, {} samples on {} patches: worst texel error {worst:.6}, mean ratio {ratio:.6}",
        record.samples, record.patches
    );
    assert!(worst < 0.01);
}

/// A 2 m × 4 cm emitting strip (Le = 3, facing down, 400 triangles) 0.5 m
/// above a floor, and halfway up a plate over x > 0 whose edge runs across
/// the strip: a floor point at x sees the strip's part x_s ≤ −x, so the
/// penumbra spans 2 m of floor, where the strip lights the floor past the
/// edge as `vr-gallery`'s strips light the next wall past a cove's.
/// Merged into patches, each sample of a patch carries its share of the
/// patch's light where its one point is visible: with a sample per patch
/// the penumbra is a staircase of the patches' shadow edges (a fan of
/// lines in a corner), with four per patch, four times as fine. Over the
/// penumbra (a tenth to nine tenths of the unshadowed light) of four bakes
/// the RMS relative error against the visible part's view factor: 0.042
/// (Vulkan) and 0.043 (CPU) with one sample per patch (0.023–0.057 per
/// bake), 0.019 and 0.018 with four (0.014–0.023), 0.013 and 0.016 with
/// the four as a lattice over the patch (0.010–0.021).
fn strip_seen_past_an_edge_gives_the_view_factor_of_its_visible_part(backend: Backend) {
    let dir = test_dir(&format!("strip_past_an_edge_{backend:?}"));
    let (le, h, length, width) = (STRIP_LE, 0.5f32, STRIP_LENGTH, STRIP_WIDTH);
    let (corner, floor, strip) = strip_over_a_floor(h);
    let plate = MeshSpec::quad(
        "plate",
        Vec3::new(0.0, 0.5 * h, 1.0),
        Vec3::X * 2.0,
        Vec3::Z * -2.0,
        MaterialSpec::diffuse(0.5).two_sided(),
    )
    .without_lightmap();
    let scene = Scene::load(&write_gltf(&dir, "strip_past_an_edge", &[floor, plate, strip]), 1).unwrap();
    // One bake's samples fall luckily or not along the whole penumbra:
    // the error is pooled over four seeds.
    let (mut squared, mut count) = (0f64, 0usize);
    for seed in 1..=4 {
        let output = bake_checked(&scene, &BakeSettings { layout: fixed_layout(64), seed, ..settings_for(backend) });
        let record = &output.stats.emitters[0];
        assert!(record.patches > 1 && record.elements == 400, "merged: {record:?}");
        let (seed_squared, seed_count) = penumbra_squared_errors(
            &output,
            |x, z, seen| rectangle_irradiance(le, (x, z), (corner.x, corner.z), (seen, width), h),
            |x| (-x - corner.x).clamp(0.0, length),
            length,
        );
        let seed_rms = (seed_squared / seed_count as f64).sqrt();
        println!(
            "{backend:?} strip past an edge, seed {seed}, {} samples on {} patches: RMS error {seed_rms:.4}",
            record.samples, record.patches
        );
        (squared, count) = (squared + seed_squared, count + seed_count);
    }
    let rms = (squared / count as f64).sqrt();
    println!("{backend:?} strip past an edge: RMS error {rms:.4} over {count} penumbra texels of four bakes");
    assert!(count > 800, "the penumbra holds {count} texels");
    assert!(rms < 0.03, "RMS error {rms:.4} in the penumbra");
}

/// Over the valid texels of `output` in the penumbra of the strip of
/// [`strip_seen_past_an_edge_gives_the_view_factor_of_its_visible_part`]
/// (a tenth to nine tenths of its unshadowed light), the sum of the squared
/// relative errors of the red irradiance against `exact(x, z, seen)` at
/// the mean of each texel's footprint samples, `seen(x)` being the length
/// of the strip seen from x (`length` unshadowed), and their number.
fn penumbra_squared_errors(
    output: &BakeOutput,
    exact: impl Fn(f32, f32, f32) -> f32,
    seen: impl Fn(f32) -> f32,
    length: f32,
) -> (f64, usize) {
    let (mut squared, mut count) = (0f64, 0usize);
    for (e, points, _) in valid_texels(output) {
        let analytic = footprint_mean(&points, |p| exact(p.x, p.z, seen(p.x)));
        let unshadowed = footprint_mean(&points, |p| exact(p.x, p.z, length));
        if analytic < 0.1 * unshadowed || analytic > 0.9 * unshadowed {
            continue;
        }
        let error = (e.x - analytic) / analytic;
        squared += f64::from(error * error);
        count += 1;
    }
    (squared, count)
}

/// Over the valid texels of `output`, the worst relative error of the red
/// irradiance against the rectangle's (see [`rectangle_irradiance`]) at the
/// mean of each texel's footprint samples, and the ratio of the means.
fn rectangle_errors(output: &BakeOutput, le: f32, corner: (f32, f32), size: (f32, f32), h: f32) -> (f32, f64) {
    let (mut worst, mut sum, mut analytic_sum) = (0f32, 0f64, 0f64);
    for (e, points, _) in valid_texels(output) {
        let analytic = footprint_mean(&points, |p| rectangle_irradiance(le, (p.x, p.z), corner, size, h));
        let e = e.x;
        worst = worst.max((e - analytic).abs() / analytic);
        (sum, analytic_sum) = (sum + f64::from(e), analytic_sum + f64::from(analytic));
    }
    (worst, sum / analytic_sum)
}

/// A 1 cm emitting strip hung from a ceiling (Le = 2, 1 m long, facing
/// along the ceiling), a wall 1 m beyond it: the ceiling beside the strip
/// receives its view factor. The strip's samples lie a centimetre or less
/// below the ceiling, so their rays reach most of it within a degree of
/// its plane, less than a light bundle's pixel. Of the 3 × 3 pixels, one
/// whose ray met the ceiling a fifth of the way to the point was taken,
/// its crossing clamped to half the point's distance, and the ceiling
/// itself shadowed the point (the Cornell lamp's 1 cm sides shadowed the
/// ceiling beside them so, to 0.39 of its light at 8 texels per metre).
/// Over the texels the strip lights, of three seeds' bakes,
/// the RMS relative error against the view factor: 0.0235 before (Vulkan;
/// 0.016–0.027 by seed), 0.0096 after, as the CPU's (0.007–0.013: the
/// emitter's samples).
fn ceiling_beside_a_strip_hung_from_it_gives_its_view_factor(backend: Backend) {
    let dir = test_dir(&format!("ceiling_beside_a_strip_{backend:?}"));
    let (le, height, drop) = (2.0f32, 2.5f32, 0.01f32);
    let ceiling = MeshSpec::quad(
        "ceiling",
        Vec3::new(-0.25, height, -0.75),
        Vec3::X * 1.25,
        Vec3::Z * 1.5,
        MaterialSpec::diffuse(0.5),
    );
    let strip_corner = Vec3::new(0.0, height - drop, 0.5);
    let (strip_u, strip_v) = (Vec3::NEG_Z, Vec3::Y * drop);
    let strip =
        MeshSpec::quad("strip", strip_corner, strip_u, strip_v, MaterialSpec::emitter(0.0, le)).without_lightmap();
    let wall =
        MeshSpec::quad("wall", Vec3::new(1.0, 0.0, -0.75), Vec3::Z * 1.5, Vec3::Y * height, MaterialSpec::diffuse(0.5))
            .without_lightmap();
    let scene = Scene::load(&write_gltf(&dir, "ceiling_beside_a_strip", &[ceiling, strip, wall]), 1).unwrap();
    let c = [strip_corner, strip_corner + strip_u, strip_corner + strip_u + strip_v, strip_corner + strip_v];
    // The strip lights only what lies in front of it (x > 0).
    let view_factor = |p: Vec3| {
        let e = triangle_irradiance(p, Vec3::NEG_Y, [c[0], c[1], c[2]])
            + triangle_irradiance(p, Vec3::NEG_Y, [c[0], c[2], c[3]]);
        if p.x > 0.0 {
            le * e
        } else {
            0.0
        }
    };
    let (mut squared, mut lit) = (0f64, 0usize);
    for seed in 1..=3 {
        let output = bake_checked(&scene, &BakeSettings { layout: fixed_layout(32), seed, ..settings_for(backend) });
        assert!(output.stats.emitters[0].samples > 0, "the strip is sampled: {:?}", output.stats.emitters[0]);
        let (mut sum, mut analytic_sum) = (0f64, 0f64);
        for (e, points, _) in valid_texels(&output) {
            let analytic = footprint_mean(&points, view_factor);
            if analytic <= 1e-3 {
                continue;
            }
            let e = e.x;
            (sum, analytic_sum) = (sum + f64::from(e), analytic_sum + f64::from(analytic));
            squared += f64::from((e - analytic) / analytic).powi(2);
            lit += 1;
        }
        let ratio = sum / analytic_sum;
        println!("{backend:?} ceiling beside a strip, seed {seed}: mean ratio {ratio:.4}");
        assert!((ratio - 1.0).abs() < 0.01, "seed {seed}: mean ratio {ratio}");
    }
    let rms = (squared / lit as f64).sqrt();
    println!("{backend:?} ceiling beside a strip: {lit} lit texels, RMS relative error {rms:.4}");
    assert!(lit > 500, "{lit} texels lit");
    assert!(rms < 0.015, "RMS relative error {rms}");
}

/// A 0.5 m square emitter (Le = 2, one-sided, facing down) 1 m above a
/// floor, sampled as a light: under it the floor receives the rectangle's
/// view factor, π·Le·F, at every texel, where direction bundles alone
/// would meet it in 1.3% of their directions.
fn small_square_emitter_gives_its_view_factor(backend: Backend) {
    let dir = test_dir(&format!("square_emitter_{backend:?}"));
    let (le, h, side) = (2.0f32, 1.0f32, 0.5f32);
    let corner = Vec3::new(-0.1, h, -0.3);
    let floor =
        MeshSpec::quad("floor", Vec3::new(-2.0, 0.0, 2.0), Vec3::X * 4.0, Vec3::Z * -4.0, MaterialSpec::diffuse(0.5));
    let emitter = MeshSpec::quad("emitter", corner, Vec3::X * side, Vec3::Z * side, MaterialSpec::emitter(0.0, le))
        .without_lightmap();
    let scene = Scene::load(&write_gltf(&dir, "square_emitter", &[floor, emitter]), 1).unwrap();
    let output = bake_checked(&scene, &settings_for(backend));
    let record = &output.stats.emitters[0];
    assert!(record.samples > 0, "the emitter is sampled: {record:?}");
    let (worst, _) = rectangle_errors(&output, le, (corner.x, corner.z), (side, side), h);
    println!("{backend:?} square emitter, {} samples: worst texel error {worst:.6}", record.samples);
    assert!(worst < 0.01);
}

/// A floor meeting a ramp that rises from it at 30°, both one-sided and
/// black, under a uniform sky: each sees the sky everywhere but where the
/// other lies, E = L·(π − ∫ cos θ_e cos θ_r / r² over the other), checked
/// on the two texels either side of the kink. The kink is concave and
/// gentler than a junction (src/bake/edge_clearance.rs lets rays start
/// past facets bending up by less than 45°), so a bundle ray may start
/// under the ramp and leave it through its back, which the gather passes
/// as the texel's own surface (own_surface_back_reach in
/// glsl/projection.glsl): this checks that no light leaks past the kink
/// so. These texels read 0.45% bright on Vulkan (0.21% while such a back
/// face read as a hit, no light).
fn floor_meeting_a_ramp_sees_the_sky_past_it(backend: Backend) {
    let dir = test_dir(&format!("ramp_{backend:?}"));
    let rise = 30f32.to_radians();
    let (floor_corner, floor_u, floor_v) = (Vec3::new(-1.0, 0.0, 1.0), Vec3::X, Vec3::NEG_Z * 2.0);
    let (ramp_corner, ramp_u, ramp_v) =
        (Vec3::new(0.0, 0.0, 1.0), Vec3::new(rise.cos(), rise.sin(), 0.0), Vec3::NEG_Z * 2.0);
    let floor = MeshSpec::quad("floor", floor_corner, floor_u, floor_v, MaterialSpec::diffuse(0.0));
    let ramp = MeshSpec::quad("ramp", ramp_corner, ramp_u, ramp_v, MaterialSpec::diffuse(0.0));
    let scene = Scene::load(&write_gltf(&dir, "ramp", &[floor, ramp]), 1).unwrap();
    let quad_irradiance = |p: Vec3, n: Vec3, (c, u, v): (Vec3, Vec3, Vec3)| {
        triangle_irradiance(p, n, [c, c + u, c + u + v]) + triangle_irradiance(p, n, [c, c + u + v, c + v])
    };
    let mut settings = BakeSettings { layout: fixed_layout(32), ..settings_for(backend) };
    settings.sky = Vec3::ONE;
    let output = bake_checked(&scene, &settings);
    // The two texels either side of the kink, where rays start past it.
    let (mut sum, mut analytic_sum, mut squared, mut texels) = (0f64, 0f64, 0f64, 0usize);
    for (e, points, normals) in valid_texels(&output) {
        let on_floor = normals[0].y > 0.999;
        let kink_distance = if on_floor { -points[0].x } else { points[0].x };
        if kink_distance > 2.0 / 32.0 {
            continue;
        }
        let other = if on_floor { (ramp_corner, ramp_u, ramp_v) } else { (floor_corner, floor_u, floor_v) };
        let analytic =
            (0..4).map(|k| std::f32::consts::PI - quad_irradiance(points[k], normals[k], other)).sum::<f32>() / 4.0;
        (sum, analytic_sum) = (sum + f64::from(e.x), analytic_sum + f64::from(analytic));
        squared += f64::from((e.x - analytic) / analytic).powi(2);
        texels += 1;
    }
    let (ratio, rms) = (sum / analytic_sum, (squared / texels as f64).sqrt());
    println!("{backend:?} floor meeting a ramp: {texels} texels by the kink, mean ratio {ratio:.4}, RMS relative error {rms:.4}");
    assert!(texels >= 150, "{texels} texels");
    assert!((ratio - 1.0).abs() < 0.01, "mean ratio {ratio}");
    assert!(rms < 0.03, "RMS relative error {rms}");
}
