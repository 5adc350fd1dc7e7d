//! Split bakes: regions among proxies reach the furnace's closed form and
//! match the whole bake, a budget too small for the scene bakes through
//! automatic regions, and partial re-bakes over a frozen previous bake
//! match full re-bakes of the changed scene.

mod common;

use std::sync::Arc;

use bundlebake::bake::regions::{FrozenCache, LightmapRole, RegionSpec};
use bundlebake::bake::{bake_split, memory_plan, plan_regions, BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;
use serde_json::json;

/// The inward faces of the box [lo, hi], each cut into `n` × `n` tiles
/// (one node and lightmap each).
fn tiled_room(prefix: &str, lo: Vec3, hi: Vec3, n: u32, material: MaterialSpec) -> Vec<MeshSpec> {
    let mut tiles = Vec::new();
    for wall in closed_box(prefix, lo, hi, material) {
        let p: Vec<Vec3> = wall.positions.iter().map(|&p| Vec3::from(p)).collect();
        let (u, v) = ((p[1] - p[0]) / n as f32, (p[3] - p[0]) / n as f32);
        for j in 0..n {
            for i in 0..n {
                let corner = p[0] + u * i as f32 + v * j as f32;
                tiles.push(MeshSpec::quad(&format!("{}_{i}{j}", wall.name), corner, u, v, material));
            }
        }
    }
    tiles
}

/// A 4 × 2.5 × 4 m room of 2 × 2 tiles per face, albedo 0.6, lit by a
/// point light under the ceiling, with an optional box standing at `box_at`.
fn lit_room(name: &str, box_at: Option<Vec3>) -> Scene {
    let dir = test_dir(name);
    let mut meshes =
        tiled_room("", Vec3::new(-2.0, 0.0, -2.0), Vec3::new(2.0, 2.5, 2.0), 2, MaterialSpec::diffuse(0.6));
    if let Some(at) = box_at {
        let half = Vec3::new(0.3, 0.0, 0.3);
        meshes.extend(solid_box("box_", at - half, at + half + Vec3::Y * 0.6, MaterialSpec::diffuse(0.6)));
    }
    let light = LightSpec {
        light: json!({"type": "point", "intensity": 60.0}),
        translation: Vec3::new(0.7, 2.3, -0.4),
        rotation: glam::Quat::IDENTITY,
    };
    Scene::load(&write_gltf_with_lights(&dir, "room", &meshes, &[light]), 1).unwrap()
}

fn split_settings() -> BakeSettings {
    BakeSettings {
        directions: 512,
        bounces: None,
        bundle_resolution: Some(192),
        layout: fixed_layout(16),
        // Region bakes leave every bounce to the bundles (a region's cache
        // is partly frozen): the whole bakes they are held to do too.
        bounce_light_samples: 0,
        ..test_settings()
    }
}

/// Bakes `scene` as the regions `plan_regions` makes of it (`count` of
/// them), each with its own settings.
fn bake_regions(scene: &Scene, settings: &BakeSettings, count: usize) -> Vec<BakeOutput> {
    let plan = plan_regions(scene, settings, Some(count)).unwrap();
    assert_eq!(plan.regions.len(), count);
    plan.regions.iter().enumerate().map(|(k, region)| bake_checked(scene, &region.settings(settings, k))).collect()
}

/// Every baked lightmap of `outputs`: (node name, output, lightmap index).
fn baked(scene: &Scene, outputs: &[BakeOutput]) -> Vec<(String, usize, u32)> {
    let mut list = Vec::new();
    for (o, output) in outputs.iter().enumerate() {
        for (l, lightmap) in output.texels.lightmaps.iter().enumerate() {
            if lightmap.role == LightmapRole::Baked {
                list.push((scene.instances[lightmap.instance].node_name.clone(), o, l as u32));
            }
        }
    }
    list.sort();
    list
}

/// Irradiance of the valid texels of lightmap `l` whose sample lies within
/// `distance` of a point `near` accepts.
fn texels_where(output: &BakeOutput, l: u32, near: &dyn Fn(Vec3) -> bool) -> Vec<Vec3> {
    let receivers = &output.texels.receivers;
    (0..receivers.len())
        .filter(|&r| {
            matches!(receivers.kinds[r], bundlebake::bake::texels::ReceiverKind::Texel { lightmap, .. } if lightmap == l)
                && !output.resolved.invalid[r]
                && near(Vec3::from_slice(&receivers.samples[r * 4].position[..3]))
        })
        .map(|r| output.resolved.irradiance[r])
        .collect()
}

fn mean(values: &[Vec3]) -> Vec3 {
    values.iter().copied().sum::<Vec3>() / values.len().max(1) as f32
}

#[test]
fn furnace_split_into_two_and_eight_regions_reaches_pi_le_over_one_minus_rho() {
    let (le, rho) = (0.5f32, 0.5f32);
    let dir = test_dir("split_furnace");
    let meshes =
        tiled_room("", Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.5, 1.0), 2, MaterialSpec::emitter(rho, le));
    let scene = Scene::load(&write_gltf(&dir, "furnace", &meshes), 1).unwrap();
    let settings = BakeSettings { layout: fixed_layout(8), ..split_settings() };
    let expected = std::f32::consts::PI * le / (1.0 - rho);
    // Per count: the worst lightmap mean, the 99th percentile texel and the
    // worst texel, as relative errors. One region is the whole bake, whose
    // few texels at the room's corners read up to 4% high (the junctions
    // of issue 12): a split must not add to them.
    let mut whole_worst = 0.0;
    for count in [1, 2, 8] {
        let outputs = bake_regions(&scene, &settings, count);
        let lightmaps = baked(&scene, &outputs);
        assert_eq!(lightmaps.len(), 24, "every tile is baked by exactly one region");
        let names: std::collections::HashSet<&String> = lightmaps.iter().map(|l| &l.0).collect();
        assert_eq!(names.len(), 24);
        let error = |e: Vec3| ((e - Vec3::splat(expected)) / expected).abs().max_element();
        let (mut worst_mean, mut errors) = (0f32, Vec::new());
        for (_, o, l) in &lightmaps {
            let e = texels_where(&outputs[*o], *l, &|_| true);
            worst_mean = worst_mean.max(error(mean(&e)));
            errors.extend(e.into_iter().map(error));
        }
        errors.sort_by(f32::total_cmp);
        let (p99, worst) = (errors[errors.len() * 99 / 100], errors[errors.len() - 1]);
        println!(
            "{count} region(s): worst lightmap mean {:.3}%, 99% of texels within {:.3}%, worst texel {:.3}% off π·Le/(1−ρ)",
            worst_mean * 100.0,
            p99 * 100.0,
            worst * 100.0
        );
        assert!(worst_mean < 0.01 && p99 < 0.01, "{count} regions: mean {worst_mean}, p99 {p99}");
        if count == 1 {
            whole_worst = worst;
        }
        assert!(worst <= whole_worst + 0.002, "{count} regions: worst texel {worst} against {whole_worst} unsplit");
    }
}

#[test]
fn two_regions_of_a_closed_room_match_the_whole_bake() {
    let scene = lit_room("split_room", None);
    let settings = split_settings();
    let whole = bake_checked(&scene, &settings);
    let other_seed = bake_checked(&scene, &BakeSettings { seed: 2, ..settings.clone() });
    let outputs = bake_regions(&scene, &settings, 2);
    let lightmaps = baked(&scene, &outputs);
    assert_eq!(lightmaps.len(), 24);

    // The two regions' boxes: a texel of one region near the other's box
    // lies along the border.
    let plan = plan_regions(&scene, &settings, Some(2)).unwrap();
    let region_of = |instance: usize| plan.regions.iter().position(|r| r.instances.contains(&instance)).unwrap();
    let texel = 4.0 / 16.0;
    let (mut worst_mean, mut worst_border) = (0f32, 0f32);
    for (name, o, l) in &lightmaps {
        let output = &outputs[*o];
        let instance = output.texels.lightmaps[*l as usize].instance;
        let w = lightmap_of(&scene, &whole, name);
        let (split_mean, whole_mean) = (mean_texel_irradiance(output, *l), mean_texel_irradiance(&whole, w));
        let noise = (whole_mean - mean_texel_irradiance(&other_seed, w)).abs().max_element();
        let difference = (split_mean - whole_mean).abs().max_element();
        worst_mean = worst_mean.max(difference / whole_mean.max_element());
        assert!(
            difference <= 3.0 * noise + 0.005 * whole_mean.max_element(),
            "{name}: split {split_mean} vs whole {whole_mean} (seed difference {noise})"
        );
        let other = &plan.regions[1 - region_of(instance)];
        let (lo, hi) = (Vec3::from(other.min), Vec3::from(other.max));
        let near = |p: Vec3| (p.clamp(lo, hi) - p).length() < 1.5 * texel;
        let (split_border, whole_border) = (texels_where(output, *l, &near), texels_where(&whole, w, &near));
        if split_border.is_empty() {
            continue;
        }
        let (a, b) = (mean(&split_border), mean(&whole_border));
        let off = ((a - b) / b).abs().max_element();
        worst_border = worst_border.max(off);
        assert!(off < 0.02, "{name}: border texels split {a} vs whole {b}");
    }
    println!(
        "two regions: worst lightmap mean {:.2}%, worst border mean {:.2}%",
        worst_mean * 100.0,
        worst_border * 100.0
    );
}

#[test]
fn rays_far_from_the_region_are_coarser_and_the_region_reads_the_same() {
    let scene = lit_room("split_far_rays", None);
    let settings = split_settings();
    let plan = plan_regions(&scene, &settings, Some(8)).unwrap();
    let region = plan.regions[0].settings(&settings, 0);
    let coarse = bake_checked(&scene, &region);
    let fine = bake_checked(&scene, &BakeSettings { coarse_far_rays: false, ..region.clone() });
    let other_seed = bake_checked(&scene, &BakeSettings { coarse_far_rays: false, seed: 2, ..region.clone() });

    let far = coarse.stats.bundles.far_rays.expect("a split bake traces the far rays coarser");
    assert!(fine.stats.bundles.far_rays.is_none());
    assert_eq!(far.fine_virtual_resolution, 192);
    assert_eq!(far.coarse_virtual_resolution, 64, "192 x 1/4, at least 64");
    let fragments = |o: &BakeOutput| o.stats.bundles.mean_fragments_per_direction;
    let saved = fragments(&fine) / fragments(&coarse);
    println!(
        "one of 8 regions: its window covers {:.1}% of the screen; {:.0} fragments per direction against {:.0} at one spacing ({saved:.2}x fewer)",
        100.0 * far.mean_fine_window_fraction,
        fragments(&coarse),
        fragments(&fine)
    );
    assert!(far.mean_fine_window_fraction < 0.5, "window {}", far.mean_fine_window_fraction);
    assert!(saved > 1.5, "only {saved}x fewer fragments");

    // The region's lightmaps see the scene through the same rays.
    let mut worst = 0f32;
    for (name, o, l) in baked(&scene, std::slice::from_ref(&coarse)) {
        assert_eq!(o, 0);
        let l_fine = lightmap_of(&scene, &fine, &name);
        let (a, b) = (mean_texel_irradiance(&coarse, l), mean_texel_irradiance(&fine, l_fine));
        let noise = (b - mean_texel_irradiance(&other_seed, l_fine)).abs().max_element();
        worst = worst.max(((a - b) / b).abs().max_element());
        assert!(
            (a - b).abs().max_element() <= 3.0 * noise + 0.005 * b.max_element(),
            "{name}: coarse far rays {a} vs one spacing {b} (seed difference {noise})"
        );
    }
    println!("region lightmaps: worst mean difference {:.2}%", 100.0 * worst);
}

#[test]
fn a_scene_three_times_the_budget_bakes_through_automatic_regions() {
    // The furnace: its closed form checks every region's light, noise-free.
    let (le, rho) = (0.5f32, 0.5f32);
    let dir = test_dir("split_budget");
    let meshes =
        tiled_room("", Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.5, 1.0), 2, MaterialSpec::emitter(rho, le));
    let scene = Scene::load(&write_gltf(&dir, "furnace", &meshes), 1).unwrap();
    let mut settings =
        BakeSettings { directions: 128, fragment_pool_mib: 1, layout: fixed_layout(48), ..split_settings() };
    let whole = memory_plan(&scene, &settings).unwrap().device_local_bytes;
    let budget = whole / (3 << 20);
    settings.vram_budget_mib = Some(budget);
    assert!(whole >= 3 * (budget << 20));

    let outputs = bake_split(&scene, &settings, &mut |_| {}).unwrap();
    let largest = outputs.iter().map(|o| o.stats.memory.device_local_bytes).max().unwrap_or(0);
    println!(
        "whole scene {:.1} MiB, budget {budget} MiB: {} regions, the largest {:.2} MiB",
        whole as f64 / (1 << 20) as f64,
        outputs.len(),
        largest as f64 / (1 << 20) as f64
    );
    assert!(outputs.len() >= 3, "{} regions", outputs.len());
    for output in &outputs {
        assert_eq!(output.stats.validation_messages, 0);
        let plan = &output.stats.memory;
        assert!(plan.device_local_bytes <= budget << 20, "a region plans {} bytes", plan.device_local_bytes);
        assert!(plan.entries.iter().all(|e| e.bytes <= budget << 20));
    }
    let lightmaps = baked(&scene, &outputs);
    assert_eq!(lightmaps.len(), 24, "every tile is baked once");
    assert_eq!(lightmaps.iter().map(|l| &l.0).collect::<std::collections::HashSet<_>>().len(), 24);
    let expected = std::f32::consts::PI * le / (1.0 - rho);
    for (name, o, l) in &lightmaps {
        let e = mean_texel_irradiance(&outputs[*o], *l);
        assert!(((e - Vec3::splat(expected)) / expected).abs().max_element() < 0.01, "{name}: {e} against {expected}");
    }
}

/// A full bake of `scene`, written to `dir` and read back as a frozen cache.
fn frozen_bake(scene: &Scene, settings: &BakeSettings, dir: &std::path::Path) -> (BakeOutput, Arc<FrozenCache>) {
    let output = bake_checked(scene, settings);
    bundlebake::output::write_bake(dir, &bundlebake::output::report(scene, &output), &output, &[]).unwrap();
    (output, Arc::new(FrozenCache::load(scene, dir).unwrap()))
}

#[test]
fn only_on_an_unchanged_scene_matches_the_full_bake() {
    let scene = lit_room("split_unchanged", None);
    let settings = split_settings();
    let dir = test_dir("split_unchanged_previous");
    let (full, frozen) = frozen_bake(&scene, &settings, &dir);
    let other_seed = bake_checked(&scene, &BakeSettings { seed: 2, ..settings.clone() });
    let nodes = ["floor_00", "wall_x1_10"];
    let partial = bake_checked(
        &scene,
        &BakeSettings {
            region: Some(RegionSpec::Nodes(nodes.iter().map(|n| n.to_string()).collect())),
            frozen: Some(frozen),
            ..settings.clone()
        },
    );
    let record = partial.stats.region.as_ref().unwrap();
    assert_eq!(record.baked, nodes);
    assert_eq!(record.frozen.len() + record.neighbours.len(), 22);
    assert!(!record.frozen.is_empty() && !record.neighbours.is_empty());
    assert!(record.proxies.is_empty());
    assert!(
        partial.stats.warnings.iter().any(|w| w.starts_with("partial re-bake: 22 node(s)")),
        "{:?}",
        partial.stats.warnings
    );
    for name in nodes {
        let (l, f) = (lightmap_of(&scene, &partial, name), lightmap_of(&scene, &full, name));
        let (a, b) = (mean_texel_irradiance(&partial, l), mean_texel_irradiance(&full, f));
        let noise = (b - mean_texel_irradiance(&other_seed, f)).abs().max_element();
        println!("{name}: partial {a} vs full {b} (seed difference {noise})");
        assert!((a - b).abs().max_element() <= 3.0 * noise + 0.005 * b.max_element(), "{name}: {a} vs {b}");
    }
}

#[test]
fn a_moved_object_re_baked_alone_changes_like_a_full_re_bake() {
    let settings = split_settings();
    let before = lit_room("split_moved_before", Some(Vec3::new(-1.2, 0.0, 1.2)));
    let after = lit_room("split_moved_after", Some(Vec3::new(0.6, 0.0, -0.3)));
    let dir = test_dir("split_moved_previous");
    let (old, frozen) = frozen_bake(&before, &settings, &dir);
    let full = bake_checked(&after, &settings);
    let other_seed = bake_checked(&after, &BakeSettings { seed: 2, ..settings.clone() });
    let box_nodes: Vec<String> =
        after.instances.iter().filter(|i| i.node_name.starts_with("box_")).map(|i| i.node_name.clone()).collect();
    let partial = bake_checked(
        &after,
        &BakeSettings { region: Some(RegionSpec::Nodes(box_nodes.clone())), frozen: Some(frozen), ..settings },
    );
    for name in &box_nodes {
        let (p, f, o) =
            (lightmap_of(&after, &partial, name), lightmap_of(&after, &full, name), lightmap_of(&before, &old, name));
        let (a, b, was) =
            (mean_texel_irradiance(&partial, p), mean_texel_irradiance(&full, f), mean_texel_irradiance(&old, o));
        let noise = (b - mean_texel_irradiance(&other_seed, f)).abs().max_element();
        println!("{name}: before {was}, partial re-bake {a}, full re-bake {b} (seed difference {noise})");
        if b.x < 1.0 {
            // The face on the floor: dark in both.
            assert!(a.x < 0.01, "{name}: {a}");
            continue;
        }
        // The frozen walls and ceiling still hold the light the box no
        // longer blocks at its old place (a stale part the re-bake cannot
        // update): 1.2% at most here, where the move changes the faces by
        // −11% to +190%.
        assert!((a - b).abs().max_element() <= 3.0 * noise + 0.02 * b.max_element(), "{name}: partial {a} vs full {b}");
    }
    // The move matters: the top face, now under the light, gets more.
    let top = "box_ceiling";
    let gain = mean_texel_irradiance(&full, lightmap_of(&after, &full, top)).x
        / mean_texel_irradiance(&old, lightmap_of(&before, &old, top)).x;
    assert!(gain > 1.5, "the box's top gained only {gain}");
}

fn bundlebake(args: &[&str]) -> std::process::Output {
    let output =
        std::process::Command::new(env!("CARGO_BIN_EXE_bundlebake")).args(args).output().expect("run bundlebake");
    assert!(output.status.success(), "bundlebake {args:?}: {}", String::from_utf8_lossy(&output.stderr));
    output
}

#[test]
fn plan_two_parallel_jobs_and_merge_give_the_sequential_region_bake() {
    let scene = lit_room("plan_merge", None);
    let dir = test_dir("plan_merge_out");
    let options =
        ["--directions", "64", "--resolution", "48", "--fragment-pool-mib", "1", "--bundle-resolution", "192"];
    let settings = BakeSettings {
        directions: 64,
        fragment_pool_mib: 1,
        bundle_resolution: Some(192),
        layout: fixed_layout(48),
        ..BakeSettings::default()
    };
    // A budget that two regions fit and the whole scene does not.
    let whole = memory_plan(&scene, &settings).unwrap().device_local_bytes;
    let budget = ((whole * 3 / 4) >> 20).to_string();
    let scene_path = scene.path.display().to_string();
    let (sequential, planned, merged) = (dir.join("sequential"), dir.join("plan"), dir.join("merged"));
    let with = |extra: &[&str]| -> Vec<String> {
        [&[scene_path.as_str()][..], &options, &["--vram-budget-mib", &budget, "--quiet"], extra]
            .concat()
            .iter()
            .map(|s| s.to_string())
            .collect()
    };
    let args = |cmd: &str, extra: &[&str]| -> Vec<String> { [vec![cmd.to_string()], with(extra)].concat() };
    let run = |a: Vec<String>| bundlebake(&a.iter().map(String::as_str).collect::<Vec<_>>());
    run(args("bake", &["--out", &sequential.display().to_string()]));
    run(args("plan", &["--out", &planned.display().to_string()]));
    let jobs = std::fs::read_to_string(planned.join("jobs.txt")).unwrap();
    let lines: Vec<&str> = jobs.lines().collect();
    assert_eq!(lines.len(), 2, "{jobs}");
    // Both jobs at once, as a batch runner would start them.
    let children: Vec<std::process::Child> =
        lines.iter().map(|line| std::process::Command::new("sh").arg("-c").arg(line).spawn().unwrap()).collect();
    for mut child in children {
        assert!(child.wait().unwrap().success());
    }
    bundlebake(&["merge", &planned.display().to_string(), "--out", &merged.display().to_string()]);

    let read = |d: &std::path::Path| bundlebake::output::read_lightmaps(&scene, d, "test").unwrap();
    let (a, b) = (read(&sequential), read(&merged));
    assert_eq!(a.len(), 24);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.instance, x.width, x.height), (y.instance, y.width, y.height));
        assert!(x.rgba == y.rgba, "instance {}: the merged lightmap differs", x.instance);
    }
    for d in [&sequential, &merged] {
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("bake.json")).unwrap()).unwrap();
        assert_eq!(report["regions"].as_array().unwrap().len(), 2, "{}: two regions", d.display());
    }
}
