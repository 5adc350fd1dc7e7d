//! Junctions: texels along the lines where two surfaces meet must not see
//! past them. A closed room stands under a bright sky, so any sky light
//! inside is a leak; the texel-major CPU backend, whose rays start on the
//! texel's own surface, is the reference.

mod common;

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::bake::{Backend, BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;

/// Mean irradiance of the valid texels `ring` texels from the border of
/// each of the room's six walls (not the box), in wall order.
fn ring_means(scene: &Scene, output: &BakeOutput, ring: u32) -> Vec<f32> {
    let receivers = &output.texels.receivers;
    output
        .texels
        .lightmaps
        .iter()
        .enumerate()
        .filter(|(_, l)| !scene.instances[l.instance].node_name.starts_with("box_"))
        .map(|(index, l)| {
            let (mut sum, mut count) = (0.0, 0);
            for (r, kind) in receivers.kinds.iter().enumerate() {
                if let ReceiverKind::Texel { lightmap, x, y } = *kind {
                    let border = x.min(y).min(l.width - 1 - x).min(l.height - 1 - y);
                    if lightmap as usize == index && border == ring && !output.resolved.invalid[r] {
                        sum += output.resolved.irradiance[r].x;
                        count += 1;
                    }
                }
            }
            sum / count.max(1) as f32
        })
        .collect()
}

#[test]
fn default_screen_keeps_sky_light_out_of_the_junctions_of_a_sealed_room() {
    // Under a sky 100 times brighter than anything inside.
    let scene = point_lit_room("junctions_room");
    let settings = BakeSettings {
        directions: 128,
        bounces: Some(1),
        sky: Vec3::splat(100.0),
        bundle_resolution: None,
        layout: fixed_layout(64),
        ..test_settings()
    };
    let bundles = bake_checked(&scene, &settings);
    let reference = bake_checked(&scene, &BakeSettings { backend: Backend::Cpu, directions: 512, ..settings.clone() });
    for ring in [0, 1] {
        let ratios: Vec<f32> = ring_means(&scene, &bundles, ring)
            .iter()
            .zip(ring_means(&scene, &reference, ring))
            .map(|(b, c)| b / c)
            .collect();
        let mean = ratios.iter().sum::<f32>() / ratios.len() as f32;
        println!(
            "ring {ring}: bundles over texel-major per wall {ratios:.3?}, mean {mean:.3} ({}² bundles, ray spacing {:.4} m)",
            bundles.stats.bundles.bundle_resolution, bundles.stats.bundles.ray_spacing
        );
        // A leak would show as light: one wall at a 256² screen reads
        // 1.3-1.7× at its border texels.
        assert!(ratios.iter().all(|r| *r < 1.05), "ring {ring}: {ratios:?}");
        assert!((mean - 1.0).abs() < if ring == 0 { 0.03 } else { 0.02 }, "ring {ring}: mean {mean}");
    }
}

/// Per texel of the room's walls: (ring, irradiance), for the valid texels.
fn wall_texels(scene: &Scene, output: &BakeOutput) -> Vec<(usize, u32, f32)> {
    let receivers = &output.texels.receivers;
    let mut list = Vec::new();
    for (r, kind) in receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap, x, y } = *kind {
            let l = &output.texels.lightmaps[lightmap as usize];
            if scene.instances[l.instance].node_name.starts_with("box_") || output.resolved.invalid[r] {
                continue;
            }
            let ring = x.min(y).min(l.width - 1 - x).min(l.height - 1 - y);
            list.push((r, ring, output.resolved.irradiance[r].x));
        }
    }
    list
}

/// At one and at four bundle rays per texel, the room's border and second
/// ring match the texel-major baker in the mean within 2%, are no noisier
/// than its interior, and hold no more texels brighter than it by more
/// than 4σ than the interior does. σ is a texel's noise from a second seed
/// of each backend (a seed pair's difference has twice the variance of
/// one estimate), relative to its irradiance and pooled over its ring:
/// relative, since a texel's noise grows with its light. Rings 0, 1, 2
/// and 4 are printed. The bakes sample the lit surfaces as lights, as
/// bakes do by default: the ceiling the light lights 30 cm below it
/// reflects 37% of the room's light from 2.5% of its area, and sampled
/// (tests/lit_surfaces.rs) it halves the room's noise, so that the
/// junctions are held to a σ of about 0.018 at one ray per texel.
fn junctions_at(rays_per_texel: f32) {
    let scene = point_lit_room(&format!("junctions_{rays_per_texel}"));
    let texel = 1.0 / 16.0;
    let settings = BakeSettings {
        directions: 256,
        bounces: Some(1),
        sky: Vec3::splat(100.0),
        bundle_resolution: None,
        ray_spacing: Some(texel / rays_per_texel),
        layout: bundlebake::bake::texels::LayoutSettings { texels_per_meter: 16.0, ..Default::default() },
        ..test_settings()
    };
    let cpu = BakeSettings { backend: Backend::Cpu, directions: 1024, ..settings.clone() };
    let bake =
        |s: &BakeSettings, seed: u64| wall_texels(&scene, &bake_checked(&scene, &BakeSettings { seed, ..s.clone() }));
    let (b, b2, c, c2) = (bake(&settings, 1), bake(&settings, 2), bake(&cpu, 1), bake(&cpu, 2));
    let at = |list: &[(usize, u32, f32)], r: usize| list.iter().find(|t| t.0 == r).map(|t| t.2);
    let mut rings = Vec::new();
    for ring in [0, 1, 2, 4] {
        // (bundles, its second seed, texel-major, its second seed) per texel.
        let quads: Vec<[f32; 4]> = b
            .iter()
            .filter(|t| t.1 == ring)
            .filter_map(|&(r, _, e)| Some([e, at(&b2, r)?, at(&c, r)?, at(&c2, r)?]))
            .collect();
        let n = quads.len() as f32;
        let ratio = quads.iter().map(|q| q[0]).sum::<f32>() / quads.iter().map(|q| q[2]).sum::<f32>();
        let relative = |a: usize, b: usize| {
            (quads.iter().map(|q| ((q[a] - q[b]) / (q[2] + q[3])).powi(2) * 2.0).sum::<f32>() / n).sqrt()
        };
        let (noise, cpu_noise) = (relative(0, 1), relative(2, 3));
        let sigma = (noise * noise + cpu_noise * cpu_noise).sqrt();
        let z: Vec<f32> = quads.iter().map(|q| (q[0] - q[2]) / (0.5 * (q[2] + q[3]) * sigma)).collect();
        let beyond = z.iter().filter(|&&z| z > 4.0).count() as f32 / n;
        let worst = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        println!(
            "{rays_per_texel} ray(s)/texel, ring {ring}: bundles/texel-major {ratio:.4} over {n} texels, relative noise \
             {noise:.3} (texel-major {cpu_noise:.3}), {:.2}% beyond 4σ, brightest {worst:.1}σ",
            beyond * 100.0
        );
        rings.push(Ring { ring, ratio, beyond, texels: n, noise });
    }
    let interior = rings[3];
    for r in &rings[..2] {
        let ring = r.ring;
        assert!((r.ratio - 1.0).abs() < 0.02, "{rays_per_texel} rays/texel, ring {ring}: {r:?}");
        assert!(
            r.noise < 1.25 * interior.noise,
            "{rays_per_texel} rays/texel, ring {ring} noisier than the interior: {r:?}"
        );
        // Texels beyond 4σ are a handful per ring: a ring may hold no more
        // of them than the interior's rate predicts, within three Poisson
        // standard deviations (and one texel).
        let expected = interior.beyond.max(0.002) * r.texels;
        assert!(
            r.beyond * r.texels <= expected + 3.0 * expected.sqrt() + 1.0,
            "{rays_per_texel} rays/texel, ring {ring}: {rings:?}"
        );
    }
}

/// One ring of texels in `junctions_at`.
#[derive(Debug, Clone, Copy)]
struct Ring {
    ring: u32,
    ratio: f32,
    beyond: f32,
    texels: f32,
    noise: f32,
}

#[test]
fn junctions_at_one_ray_per_texel() {
    // Measured: border texels 1.0046× the texel-major baker, their relative
    // noise 0.038 against the interior's 0.036; before the rays chose
    // their crossing by the clearance in each direction (a disc of 3/4 of
    // the nearest surface's distance, the directions outside it skipped
    // and the kept ones weighted), 1.004× but 0.16 noise: a crease sample
    // kept a tenth of its directions.
    junctions_at(1.0);
}

#[test]
fn junctions_at_four_rays_per_texel() {
    junctions_at(4.0);
}

/// The summed irradiance of the valid texels of lightmap `name` whose first
/// footprint sample lies where `selected` says.
fn texels_light(scene: &Scene, output: &BakeOutput, name: &str, selected: impl Fn([f32; 4]) -> bool) -> f32 {
    let map = lightmap_of(scene, output, name);
    let receivers = &output.texels.receivers;
    (0..receivers.kinds.len())
        .filter(|&r| matches!(receivers.kinds[r], ReceiverKind::Texel { lightmap, .. } if lightmap == map))
        .filter(|&r| !output.resolved.invalid[r] && selected(receivers.samples[r * 4].position))
        .map(|r| output.resolved.irradiance[r].x)
        .sum()
}

/// A light behind a surface that stands on the texel's own: the point
/// light of [`point_lit_room`] hangs 10 cm inside the plane of the box's
/// +x wall, 2.2 m up, so the box's top edge casts its shadow 5.7 cm out
/// on the floor at the wall's foot. At one ray per texel the floor
/// texels there, whose nearest rays cross the floor past the foot, took
/// the neighbour's crossing further out, whose line to the light passed
/// over the box's top edge: their direct light read 2.33× the
/// texel-major baker's. The light passes now ask first whether the
/// light lies behind the surface that limits the sample's clearance,
/// across it where it is known to stand (edge_clearance's
/// LimitingSurface): 1.10×. Known to stand more nearly as high and as far
/// as it does (its probes refined), 0.97×: every texel that read bright
/// read as the texel-major baker's, and three read 12–13% dark, by the
/// rounding of the light's pixel grid. With the light's bundles at three
/// times the directions' rays (`light_resolution_scale`), 1.000×.
#[test]
fn the_floor_at_a_box_s_foot_keeps_the_shadow_of_a_light_behind_it() {
    let scene = point_lit_room("junctions_box_foot");
    let texel = 1.0 / 16.0;
    let settings = BakeSettings {
        directions: 16,
        bounces: Some(0),
        sky: Vec3::ZERO,
        bundle_resolution: None,
        ray_spacing: Some(texel),
        layout: bundlebake::bake::texels::LayoutSettings { texels_per_meter: 16.0, ..Default::default() },
        ..test_settings()
    };
    let foot = |output: &BakeOutput| {
        texels_light(&scene, output, "floor", |p| p[0] > 0.5 && p[0] < 0.5 + texel && p[2].abs() < 0.45)
    };
    let bundles = foot(&bake_checked(&scene, &settings));
    let texel_major = foot(&bake_checked(&scene, &BakeSettings { backend: Backend::Cpu, ..settings.clone() }));
    let ratio = bundles / texel_major;
    println!("the floor along the box's +x foot: bundles {bundles:.2}, texel-major {texel_major:.2}, ratio {ratio:.3}");
    assert!(texel_major > 0.0 && (ratio - 1.0).abs() < 0.2, "ratio {ratio}");
}

/// What a wall's lowest texels see of the floor at its foot: a 6 cm
/// emissive strip along a box's +x foot on a black floor, seen by the
/// direction bundles alone (not sampled as a light), the rays 1/32 m
/// apart. The box's charts get 32 texels per metre, so its lowest texels'
/// samples lie 0.8 and 2.3 cm up the wall, where for a quarter of their
/// (cosine-weighted) directions the nearest ray crosses the wall's plane
/// past the floor, and for most of those a neighbour's crossing stands in.
/// Taken by its distance along the wall, it lay further up the wall than
/// the sample, and its ray met the floor further out by the cotangent,
/// past the strip: 0.846 of the texel-major baker. Taken by how far its
/// ray meets the floor from where the sample's own would
/// (nearest_crossing_pixel), 0.884. With the floor's light read from the
/// line that meets it nearest where the sample's own ray would
/// (limiting_surface_hit in glsl/gather.comp), 0.946.
#[test]
fn a_wall_s_lowest_texels_see_the_floor_at_its_foot() {
    let mut meshes = vec![MeshSpec::quad(
        "floor",
        Vec3::new(-2.0, 0.0, 2.0),
        Vec3::X * 4.0,
        Vec3::Z * -4.0,
        MaterialSpec::diffuse(0.0),
    )];
    meshes.extend(solid_box(
        "box_",
        Vec3::new(-0.25, 0.0, -0.25),
        Vec3::new(0.25, 0.5, 0.25),
        MaterialSpec::diffuse(0.5),
    ));
    meshes.push(MeshSpec::quad(
        "strip",
        Vec3::new(0.25, 0.001, 0.25),
        Vec3::X * 0.06,
        Vec3::Z * -0.5,
        MaterialSpec::emitter(0.0, 10.0),
    ));
    let scene = Scene::load(&write_gltf(&test_dir("junctions_strip"), "strip", &meshes), 1).unwrap();
    let texel = 1.0 / 16.0;
    let settings = BakeSettings {
        directions: 512,
        bounces: Some(0),
        sky: Vec3::ZERO,
        emitter_samples: 0,
        bundle_resolution: None,
        ray_spacing: Some(texel / 2.0),
        layout: bundlebake::bake::texels::LayoutSettings { texels_per_meter: 16.0, ..Default::default() },
        ..test_settings()
    };
    let lowest =
        |output: &BakeOutput| texels_light(&scene, output, "box_wall_x1", |p| p[1] < texel / 4.0 && p[2].abs() < 0.2);
    let cpu = BakeSettings { backend: Backend::Cpu, directions: 2048, ..settings.clone() };
    let total = |s: &BakeSettings| -> f32 {
        [1, 2].into_iter().map(|seed| lowest(&bake_checked(&scene, &BakeSettings { seed, ..s.clone() }))).sum()
    };
    let (bundles, texel_major) = (total(&settings), total(&cpu));
    let ratio = bundles / texel_major;
    println!("the box wall's lowest texels: bundles {bundles:.3}, texel-major {texel_major:.3}, ratio {ratio:.3}");
    assert!(texel_major > 0.0 && (ratio - 1.0).abs() < 0.08, "ratio {ratio}");
}
