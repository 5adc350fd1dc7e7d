//! The fragment pool: overflow is recovered exactly, pools beyond one
//! binding's range work, density tiling removes leaks, and budgets are
//! enforced before any GPU work.

mod common;

use bundlebake::bake::texel_gather::GatherWorkgroups;
use bundlebake::bake::{bake, BakeSettings};
use bundlebake::gpu::DeviceSelection;
use bundlebake::scene::Scene;
use bundlebake::BakeError;
use common::*;
use glam::Vec3;

fn stacked_layers(dir: &std::path::Path) -> Scene {
    let layers: Vec<MeshSpec> = (0..24)
        .map(|i| {
            MeshSpec::quad(
                &format!("layer{i}"),
                Vec3::new(-1.0, i as f32 * 0.08, 1.0),
                Vec3::X * 2.0,
                Vec3::Z * -2.0,
                MaterialSpec::diffuse(0.5),
            )
            .two_sided_material()
        })
        .collect();
    Scene::load(&write_gltf(dir, "layers", &layers), 1).unwrap()
}

trait TwoSided {
    fn two_sided_material(self) -> Self;
}

impl TwoSided for MeshSpec {
    fn two_sided_material(mut self) -> Self {
        self.material = self.material.two_sided();
        self
    }
}

fn max_relative_difference(a: &bundlebake::bake::BakeOutput, b: &bundlebake::bake::BakeOutput) -> f32 {
    let mut worst = 0f32;
    for (a, b) in a.lightmaps.iter().flatten().zip(b.lightmaps.iter().flatten()) {
        let scale = a.max_element().max(1e-6);
        worst = worst.max((*a - *b).abs().max_element() / scale);
    }
    worst
}

#[test]
fn tiny_pool_with_retries_or_predicted_tiles_matches_a_pool_beyond_one_binding() {
    let scene = stacked_layers(&test_dir("tiny_pool"));
    let mut settings = test_settings();
    settings.directions = 32;
    settings.bounces = Some(1);
    settings.bundle_resolution = Some(384);
    settings.sky = Vec3::new(1.0, 0.8, 0.6);
    settings.layout.fixed_resolution = Some(8);

    settings.fragment_pool_mib = 256;
    let big = bake_checked(&scene, &settings);
    settings.fragment_pool_mib = 1;
    settings.predict_fragments = false;
    let tiny = bake_checked(&scene, &settings);
    settings.predict_fragments = true;
    let predicted = bake_checked(&scene, &settings);

    for (name, bake) in [("256 MiB pool", &big), ("1 MiB, retry only", &tiny), ("1 MiB, predicted", &predicted)] {
        let b = &bake.stats.bundles;
        println!(
            "{name}: {} passes, {} overflowed, {} retried, peak {} fragments/direction, peak pass {:.1}% of pool, prediction {:?}",
            b.bundle_passes,
            b.overflowed_passes,
            b.retried_passes,
            b.peak_fragments_per_direction,
            b.peak_pool_occupancy * 100.0,
            b.prediction
        );
    }
    assert_eq!(big.stats.bundles.overflowed_passes, 0);
    assert!(tiny.stats.bundles.overflowed_passes > 0 && tiny.stats.bundles.retried_passes > 0);
    assert!(
        big.stats.bundles.peak_fragments_per_direction > tiny.stats.bundles.fragment_pool_capacity,
        "the scene must overflow the tiny pool"
    );
    // Tiles rasterize the same rays, up to float rounding at tile edges.
    let (a, b) =
        (big.stats.bundles.peak_fragments_per_direction as f64, tiny.stats.bundles.peak_fragments_per_direction as f64);
    assert!((a - b).abs() / a < 1e-3, "fragments per direction: {a} untiled vs {b} tiled");

    let worst = max_relative_difference(&big, &tiny);
    println!("retry only: max relative difference {worst:e}");
    assert!(worst <= 1e-5, "lightmaps differ by {worst}");
    assert!(big.lightmaps[0].iter().all(|v| v.x > 0.0));

    // Predicted tiling: (almost) no pass wasted, the same light.
    let b = &predicted.stats.bundles;
    let prediction = b.prediction.expect("the prediction is on");
    let wasted = b.overflowed_passes as f64 / b.bundle_passes as f64;
    println!("predicted: {:.2}% of passes wasted", wasted * 100.0);
    assert!(wasted < 0.02, "{} of {} passes overflowed", b.overflowed_passes, b.bundle_passes);
    assert!(prediction.presplit_tiles > 0);
    let ratio = prediction.actual_fragments as f64 / prediction.predicted_fragments;
    assert!((0.8..=1.05).contains(&ratio), "actual / predicted fragments {ratio}");
    let worst = max_relative_difference(&big, &predicted);
    println!("predicted: max relative difference {worst:e}");
    assert!(worst <= 1e-6, "lightmaps differ by {worst}");
}

/// What the device that ran `output`'s bake offers.
fn device_of(output: &bundlebake::bake::BakeOutput) -> bundlebake::gpu::device::DeviceInfo {
    let instance = bundlebake::gpu::Instance::new(false).unwrap();
    bundlebake::gpu::device::enumerate(&instance)
        .unwrap()
        .into_iter()
        .find(|info| info.name == output.stats.device)
        .expect("the bake's device is listed")
}

/// Reserving nodes one atomic per subgroup changes only which pool slots
/// fragments take: the same fragments, the same overflows in a pool too
/// small (where a subgroup's run straddles the pool's end), the same
/// lightmaps to the bit.
#[test]
fn one_atomic_per_subgroup_appends_what_one_per_fragment_does() {
    let scene = stacked_layers(&test_dir("subgroup_append"));
    let mut settings = test_settings();
    settings.directions = 16;
    settings.bounces = Some(1);
    settings.bundle_resolution = Some(256);
    settings.sky = Vec3::new(1.0, 0.8, 0.6);
    settings.layout.fixed_resolution = Some(8);
    settings.fragment_pool_mib = 1;
    settings.predict_fragments = false;

    settings.subgroup_append = true;
    let per_subgroup = bake_checked(&scene, &settings);
    settings.subgroup_append = false;
    let per_fragment = bake_checked(&scene, &settings);

    let device_can = device_of(&per_subgroup).fragment_subgroup_ballot;
    use bundlebake::bake::stats::FragmentAppend;
    let expected = if device_can { FragmentAppend::PerSubgroup } else { FragmentAppend::PerFragment };
    assert_eq!(per_subgroup.stats.bundles.fragment_append, Some(expected));
    assert_eq!(per_fragment.stats.bundles.fragment_append, Some(FragmentAppend::PerFragment));

    let (a, b) = (&per_subgroup.stats.bundles, &per_fragment.stats.bundles);
    println!(
        "{:?}: {} passes, {} overflowed, peak {} fragments; per fragment: {} passes, {} overflowed, peak {}",
        a.fragment_append,
        a.bundle_passes,
        a.overflowed_passes,
        a.peak_fragments_per_direction,
        b.bundle_passes,
        b.overflowed_passes,
        b.peak_fragments_per_direction
    );
    assert!(b.overflowed_passes > 0, "the pool must be small enough to overflow");
    assert_eq!(
        (a.bundle_passes, a.overflowed_passes, a.retried_passes),
        (b.bundle_passes, b.overflowed_passes, b.retried_passes)
    );
    assert_eq!(a.peak_fragments_per_direction, b.peak_fragments_per_direction);
    assert_eq!(a.mean_fragments_per_direction, b.mean_fragments_per_direction);
    let worst = max_relative_difference(&per_subgroup, &per_fragment);
    assert_eq!(worst, 0.0, "lightmaps differ by {worst}");
}

/// Settings for `point_lit_room` through a 1 MiB pool, which one of its
/// direction passes overflows, with no prediction to split ahead.
fn tiny_pool_room_settings(directions: u32, bounces: u32) -> BakeSettings {
    let mut settings = test_settings();
    settings.directions = directions;
    settings.bundle_resolution = Some(384);
    settings.bounces = Some(bounces);
    settings.layout.fixed_resolution = Some(8);
    settings.fragment_pool_mib = 1;
    settings.predict_fragments = false;
    settings
}

/// Reading the pool's nodes as texels (`glsl/lists.glsl`) changes only how
/// the gathers load them: the same lightmaps and probes to the bit as by
/// device address, through a pool small enough to overflow, with a point
/// light's face passes and an irradiance volume.
#[test]
fn nodes_read_as_texels_gather_what_nodes_read_by_address_do() {
    let scene = point_lit_room("node_texels");
    let mut settings = tiny_pool_room_settings(16, 1);
    settings.volume = Some(
        bundlebake::volume::VolumeGrid::new(
            Vec3::new(-1.0, 0.2, -1.5),
            Vec3::new(1.0, 2.0, 1.5),
            None,
            Some([2, 2, 2]),
        )
        .unwrap(),
    );

    settings.node_texels = true;
    let texels = bake_checked(&scene, &settings);
    settings.node_texels = false;
    let address = bake_checked(&scene, &settings);

    use bundlebake::bake::stats::FragmentReads;
    let expected = if device_of(&texels).uint3_texel_buffers { FragmentReads::Texels } else { FragmentReads::Address };
    assert_eq!(texels.stats.bundles.fragment_reads, Some(expected));
    assert_eq!(address.stats.bundles.fragment_reads, Some(FragmentReads::Address));
    let b = &address.stats.bundles;
    println!(
        "{} passes, {} overflowed, peak {} fragments, {} tiles",
        b.bundle_passes, b.overflowed_passes, b.peak_fragments_per_direction, b.tiles_per_direction
    );
    assert!(address.stats.bundles.overflowed_passes > 0, "the pool must be small enough to overflow");
    assert_eq!(texels.stats.bundles.overflowed_passes, address.stats.bundles.overflowed_passes);
    let worst = max_relative_difference(&texels, &address);
    assert_eq!(worst, 0.0, "lightmaps differ by {worst}");
    let (a, b) = (texels.volume.expect("volume"), address.volume.expect("volume"));
    for p in [Vec3::new(-0.5, 0.5, -1.0), Vec3::new(0.5, 1.5, 1.0)] {
        for n in [Vec3::X, Vec3::NEG_Y, Vec3::Z] {
            assert_eq!(a.irradiance(p, n), b.irradiance(p, n), "probes differ at {p} facing {n}");
        }
    }
}

/// Light passes keep one occluder depth per pixel in the list heads and
/// append nothing to the pool (`glsl/bundle_fragment.glsl`): through a pool
/// too small for one direction pass of the room, a point light's faces and
/// a sun's bundles each run once, untiled (the overflows and retries are
/// the direction pass's alone, as in the room without lights), and light
/// the room as through a pool that holds every fragment, to the bit.
#[test]
fn light_passes_need_no_pool() {
    let scene = point_lit_room("light_passes_pool");
    let mut settings = tiny_pool_room_settings(1, 0);
    let unlit = bake_checked(&Scene { lights: Vec::new(), ..scene.clone() }, &settings);
    settings.suns = vec![sun(Vec3::new(0.3, -1.0, 0.2), 3.0)];
    let tiny = bake_checked(&scene, &settings);
    settings.fragment_pool_mib = 64;
    let roomy = bake_checked(&scene, &settings);
    let (b, d) = (&tiny.stats.bundles, &unlit.stats.bundles);
    println!(
        "{} passes ({} of light), {} overflowed, {} retried, peak {} fragments; unlit: {} passes, {} overflowed",
        b.bundle_passes,
        b.light_passes,
        b.overflowed_passes,
        b.retried_passes,
        b.peak_fragments_per_direction,
        d.bundle_passes,
        d.overflowed_passes
    );
    assert!(b.light_passes > 0 && d.light_passes == 0);
    assert!(d.overflowed_passes > 0, "the pool must be too small for a direction pass");
    assert_eq!((b.overflowed_passes, b.retried_passes), (d.overflowed_passes, d.retried_passes));
    assert_eq!(b.bundle_passes, d.bundle_passes + u64::from(b.light_passes));
    assert_eq!(roomy.stats.bundles.bundle_passes, 1 + u64::from(b.light_passes));
    let worst = max_relative_difference(&tiny, &roomy);
    assert_eq!(worst, 0.0, "lightmaps differ by {worst}");
}

/// A closed room with walls 1 cm thick standing on open ground under a
/// uniform sky: inside, the physics says darkness.
fn thin_walled_room(dir: &std::path::Path) -> Scene {
    let t = 0.01;
    let mut meshes = vec![MeshSpec::quad(
        "ground",
        Vec3::new(-10.0, 0.0, 10.0),
        Vec3::X * 20.0,
        Vec3::Z * -20.0,
        MaterialSpec::diffuse(0.0),
    )
    .without_lightmap()];
    for m in closed_box("inner_", Vec3::new(-1.0, t, -1.0), Vec3::new(1.0, 2.0, 1.0), MaterialSpec::diffuse(0.0)) {
        meshes.push(if m.name == "inner_floor" { m } else { m.without_lightmap() });
    }
    for m in solid_box(
        "outer_",
        Vec3::new(-1.0 - t, 0.0, -1.0 - t),
        Vec3::new(1.0 + t, 2.0 + t, 1.0 + t),
        MaterialSpec::diffuse(0.0),
    ) {
        meshes.push(if m.name == "outer_ceiling" { m } else { m.without_lightmap() });
    }
    Scene::load(&write_gltf(dir, "room", &meshes), 1).unwrap()
}

#[test]
fn neither_coarse_nor_tiled_bundles_leak_through_a_thin_wall() {
    let scene = thin_walled_room(&test_dir("thin_wall"));
    let mut settings = test_settings();
    settings.directions = 64;
    settings.bundle_resolution = Some(128);
    settings.sky = Vec3::ONE;
    settings.layout.fixed_resolution = Some(16);

    let coarse = bake_checked(&scene, &settings);
    settings.rays_per_texel = Some(4.0);
    let fine = bake_checked(&scene, &settings);
    let inside = |o: &bundlebake::bake::BakeOutput| mean_texel_irradiance(o, lightmap_of(&scene, o, "inner_floor")).x;
    let roof = |o: &bundlebake::bake::BakeOutput| mean_texel_irradiance(o, lightmap_of(&scene, o, "outer_ceiling")).x;
    let pi = std::f32::consts::PI;
    println!(
        "coarse: ray spacing {:.3} m, dark floor {:.4}, roof {:.4}; tiled {}x: spacing {:.4} m, dark floor {:.5}, roof {:.4}",
        coarse.stats.bundles.ray_spacing,
        inside(&coarse),
        roof(&coarse),
        fine.stats.bundles.tiles_per_direction,
        fine.stats.bundles.ray_spacing,
        inside(&fine),
        roof(&fine)
    );
    assert!(coarse.stats.bundles.ray_spacing > 0.1 && fine.stats.bundles.ray_spacing < 0.125 / 4.0 + 1e-4);
    // Rays 23 times the wall's thickness apart once leaked more than 1% of
    // the sky's E through it; the edge clearance of each texel sample
    // (src/bake/edge_clearance.rs) now keeps their origins inside.
    assert!(inside(&coarse) < 5e-3 * pi, "the coarse bundle leaks through a 1 cm wall: {}", inside(&coarse));
    // 0.2% of the open sky's E: the rest of the leak is rays that pass the
    // wall's corners, whose count depends on how each direction's turned
    // grid falls on them.
    assert!(inside(&fine) < 2e-3 * pi, "the tiled bundle still leaks: {}", inside(&fine));
    assert!((roof(&fine) - pi).abs() < 0.01 * pi, "the roof sees the open sky: E = π·L");
}

#[test]
fn auto_resolution_puts_two_rays_across_the_typical_texel_and_names_the_outlier() {
    let dir = test_dir("auto_resolution");
    let floor =
        MeshSpec::quad("floor", Vec3::new(-2.0, 0.0, 2.0), Vec3::X * 4.0, Vec3::Z * -4.0, MaterialSpec::diffuse(0.5));
    let prop =
        MeshSpec::quad("prop", Vec3::new(0.0, 0.5, 0.05), Vec3::X * 0.1, Vec3::Z * -0.1, MaterialSpec::diffuse(0.5));
    let scene = Scene::load(&write_gltf(&dir, "auto", &[floor, prop]), 1).unwrap();
    let mut settings = test_settings();
    settings.directions = 8;
    settings.sky = Vec3::ONE;
    settings.bundle_resolution = None;
    // The floor: 32 texels per metre (0.031 m); the prop: the minimum 16
    // texels on 0.1 m (0.006 m), 1.5% of the texels.
    settings.layout = bundlebake::bake::texels::LayoutSettings { texels_per_meter: 32.0, ..Default::default() };
    let auto = bake_checked(&scene, &settings);
    let stats = &auto.stats.bundles;
    println!(
        "auto: {}² × {} tile(s), ray spacing {:.4} m, typical texel {:.4} m, warnings {:?}",
        stats.bundle_resolution, stats.tiles_per_direction, stats.ray_spacing, stats.typical_texel, auto.stats.warnings
    );
    assert!(stats.bundle_resolution_auto);
    assert!((stats.typical_texel - 4.0 / 128.0).abs() < 1e-4, "the floor's texels are the typical ones");
    assert!(stats.ray_spacing <= 0.5 * stats.typical_texel && stats.ray_spacing > 0.45 * stats.typical_texel);
    assert_eq!(auto.stats.warnings.len(), 1);
    assert!(auto.stats.warnings[0].starts_with("prop:"), "{}", auto.stats.warnings[0]);

    settings.bundle_resolution = Some(100);
    let forced = bake_checked(&scene, &settings);
    assert_eq!((forced.stats.bundles.bundle_resolution, forced.stats.bundles.bundle_resolution_auto), (100, false));
    assert!(forced.stats.warnings.is_empty());
}

#[test]
fn impossible_budget_fails_before_any_gpu_work() {
    let scene = stacked_layers(&test_dir("budget"));
    let mut settings = test_settings();
    settings.vram_budget_mib = Some(8);
    // A device that does not exist: reaching device creation would fail
    // differently, so the budget error proves it came first.
    settings.device = DeviceSelection::Name("no such device".into());
    match bake(&scene, &settings, &mut |_| {}) {
        Err(BakeError::InvalidSetting { setting, problem }) => {
            assert_eq!(setting, "--vram-budget-mib");
            assert!(problem.contains("lower --fragment-pool-mib to at most"), "{problem}");
        }
        Err(other) => panic!("expected the budget error, got {other}"),
        Ok(_) => panic!("the bake should not start"),
    }
}

#[test]
fn tile_passes_gather_the_listed_workgroups_to_the_same_light() {
    // A 3 × 3 tiled bake dispatches, per tile pass, only the workgroups
    // whose receivers may lie in the tile; it traces the very rays of the
    // untiled bake at the same spacing, so every receiver's light is the
    // same to the bit: directions, the sun's tile passes, and the point
    // light's faces (which run the workgroups that reach into the face
    // and, projected from the light, near the tile) alike.
    let mut scene = point_lit_room("listed_workgroups");
    scene.lights.push(sun(Vec3::new(0.3, -1.0, 0.2), 5.0));
    let settings = BakeSettings {
        directions: 32,
        bounces: Some(1),
        sky: Vec3::splat(0.5),
        bundle_resolution: Some(96),
        tiles: Some(3),
        layout: fixed_layout(32),
        // The lit surfaces sampled as lights are the brightest texels of
        // the last cache: where a tile edge's float rounding moves a texel
        // across the threshold, the samples differ, and so does the light
        // beside them by more than rounding.
        bounce_light_samples: 0,
        ..test_settings()
    };
    let listed = bake_checked(&scene, &settings);
    let all = bake_checked(&scene, &BakeSettings { list_workgroups: false, ..settings.clone() });
    assert_eq!(listed.stats.bundles.tiles_per_direction, 9);
    let GatherWorkgroups { run, of, .. } = listed.stats.bundles.gather_workgroups;
    println!("listed tile passes ran {run} of {of} gather workgroups");
    assert!(run < of / 2, "{run} of {of}");
    assert_eq!(all.stats.bundles.gather_workgroups.run, all.stats.bundles.gather_workgroups.of);
    let differing = (0..all.resolved.irradiance.len())
        .filter(|&r| all.resolved.irradiance[r] != listed.resolved.irradiance[r])
        .count();
    assert_eq!(differing, 0, "{differing} of {} receivers differ", all.resolved.irradiance.len());
    // Tiles trace the rays of the untiled screen at the same spacing, up
    // to float rounding at tile edges.
    let untiled = bake_checked(&scene, &BakeSettings { bundle_resolution: Some(288), tiles: None, ..settings });
    assert_eq!(listed.stats.bundles.ray_spacing, untiled.stats.bundles.ray_spacing);
    // Untiled, only the point light's faces are listed: each runs the
    // workgroups that reach into it, not all six every workgroup.
    let GatherWorkgroups { run, of, .. } = untiled.stats.bundles.gather_workgroups;
    println!("untiled passes ran {run} of {of} gather workgroups");
    assert!(run < of, "{run} of {of}");
    let near = |a: Vec3, b: Vec3| (a - b).length() <= 0.02 * b.length() + 1e-3;
    let far = (0..all.resolved.irradiance.len())
        .filter(|&r| !near(listed.resolved.irradiance[r], untiled.resolved.irradiance[r]))
        .count();
    assert_eq!(far, 0, "receivers beyond 2% of the untiled bake's");
}
