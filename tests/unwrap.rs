//! Generated lightmap UVs (`--generate-uvs`): charts that never overlap,
//! texels for every triangle, and padding that leaks nothing.

mod common;

use std::path::PathBuf;

use bundlebake::bake::texels::{LayoutSettings, ReceiverKind};
use bundlebake::bake::{Backend, BakeSettings};
use bundlebake::scene::unwrap::{chart_overlap, UnwrapSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;

fn unwrap_settings(texels_per_meter: f32) -> UnwrapSettings {
    UnwrapSettings {
        texels_per_meter,
        max_resolution: 1024,
        fixed_resolution: None,
        buried_scale: 1.0,
        buried_split_levels: 0,
    }
}

#[test]
fn cornell_logo_charts_never_overlap_and_every_triangle_gets_texels() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell-box/cornellBox-2.80-Eevee-gltf.gltf");
    let mut scene = Scene::load(&path, 1).unwrap();
    let without: Vec<String> =
        scene.instances.iter().filter(|i| i.lightmap_uv.is_none()).map(|i| i.node_name.clone()).collect();
    assert_eq!(without.len(), 8, "the lamp and seven logo parts lack TEXCOORD_1");
    let cache = test_dir("unwrap_cache");
    let generated = scene.generate_lightmap_uvs(&unwrap_settings(32.0), Some(&cache), None).unwrap();
    assert_eq!(generated.len(), 8);
    assert!(generated.iter().all(|g| !g.cached));
    assert!(generated.iter().all(|g| g.overlapping_points == 0 && g.flat_triangles == 0), "as reported");
    for instance in scene.instances.iter().filter(|i| without.contains(&i.node_name)) {
        let (overlapping, flat) = chart_overlap(instance);
        println!(
            "{}: {:?} texels, {overlapping} overlapping points, {flat} flat triangles",
            instance.node_name, instance.lightmap_size
        );
        assert_eq!(overlapping, 0, "{}: charts overlap", instance.node_name);
        assert_eq!(flat, 0, "{}: a triangle without UV area", instance.node_name);
        let uv = instance.lightmap_uv.as_ref().unwrap();
        assert!(uv.iter().all(|u| (0.0..=1.0).contains(&u.x) && (0.0..=1.0).contains(&u.y)));
    }

    // Every triangle of them gets at least one receiver sample.
    let settings = BakeSettings { layout: LayoutSettings::default(), ..test_settings() };
    let texels = bundlebake::bake::texels::layout_receivers(&scene, &settings, &Default::default()).unwrap();
    for lightmap in &texels.lightmaps {
        let instance = &scene.instances[lightmap.instance];
        if !without.contains(&instance.node_name) {
            continue;
        }
        let samples: Vec<Vec3> = texels
            .receivers
            .kinds
            .iter()
            .enumerate()
            .filter(|(_, k)| matches!(k, ReceiverKind::Texel { lightmap: l, .. } if texels.lightmaps[*l as usize].instance == lightmap.instance))
            .flat_map(|(r, _)| texels.receivers.samples[r * 4..r * 4 + 4].iter().map(|s| Vec3::from_slice(&s.position[..3])))
            .collect();
        let bare = instance
            .triangles
            .iter()
            .filter(|t| {
                let p = t.map(|i| instance.positions[i as usize]);
                let n = (p[1] - p[0]).cross(p[2] - p[0]);
                // Degenerate triangles have nothing to light.
                n.length() > 1e-10
                    && !samples.iter().any(|&s| {
                        let inside = (0..3).all(|k| (p[(k + 1) % 3] - p[k]).cross(s - p[k]).dot(n) >= -1e-7);
                        inside && (s - p[0]).dot(n.normalize()).abs() < 1e-4
                    })
            })
            .count();
        println!("{}: {bare} of {} triangles without a sample", instance.node_name, instance.triangles.len());
        assert_eq!(bare, 0, "{}: triangles without texels", instance.node_name);
    }

    // A second run reads every unwrap from the cache.
    let mut again = Scene::load(&path, 1).unwrap();
    let cached = again.generate_lightmap_uvs(&unwrap_settings(32.0), Some(&cache), None).unwrap();
    assert!(cached.iter().all(|g| g.cached));
    for (a, b) in again.instances.iter().zip(&scene.instances) {
        assert_eq!(a.lightmap_uv, b.lightmap_uv);
    }
}

/// The closed furnace (Le = ρ = 0.5) built as one mesh without lightmap
/// UVs: its six walls are charts of one generated lightmap, two texels of
/// padding apart, and the converged bake still gives π·Le/(1−ρ): neither
/// the padding nor dilation lets a chart read its neighbour.
fn generated_furnace(backend: Backend) {
    let dir = test_dir(&format!("generated_furnace_{backend:?}"));
    let walls = closed_box("", Vec3::splat(-1.0), Vec3::new(1.0, 1.5, 2.0), MaterialSpec::emitter(0.5, 0.5));
    let mut merged = walls[0].clone().without_lightmap();
    merged.name = "furnace".into();
    merged.positions.clear();
    merged.normals = Some(Vec::new());
    merged.indices.clear();
    for wall in &walls {
        let base = merged.positions.len() as u32;
        merged.positions.extend(&wall.positions);
        merged.normals.as_mut().unwrap().extend(wall.normals.as_ref().unwrap());
        merged.indices.extend(wall.indices.iter().map(|i| base + i));
    }
    let mut scene = Scene::load(&write_gltf(&dir, "furnace", &[merged]), 1).unwrap();
    scene.generate_lightmap_uvs(&unwrap_settings(8.0), None, None).unwrap();
    let settings = BakeSettings {
        backend,
        bounces: None,
        layout: LayoutSettings { texels_per_meter: 8.0, ..LayoutSettings::default() },
        ..test_settings()
    };
    let output = bake_checked(&scene, &settings);
    assert_eq!(output.texels.lightmaps.len(), 1);
    let mean = mean_texel_irradiance(&output, 0).x;
    let expected = std::f32::consts::PI * 0.5 / (1.0 - 0.5);
    let error = (mean - expected).abs() / expected;
    // The dilated image too: every texel a runtime may filter.
    let image = &output.lightmaps[0];
    let lowest = image.iter().map(|e| e.x).fold(f32::MAX, f32::min);
    println!(
        "{backend:?} generated-UV furnace: mean E {mean} against {expected} (error {error:.5}), lowest texel {lowest}"
    );
    assert!(error < 0.01);
    assert!(lowest > 0.9 * expected, "a texel reads black or a neighbour's light: {lowest}");
}

#[test]
fn furnace_with_generated_uvs_gives_pi_le_over_one_minus_rho_on_vulkan() {
    generated_furnace(Backend::Vulkan);
}

#[test]
fn furnace_with_generated_uvs_gives_pi_le_over_one_minus_rho_on_cpu() {
    generated_furnace(Backend::Cpu);
}

/// A floor of `cells` × `cells` cells (two triangles each), 4 m wide,
/// without lightmap UVs, running on under a solid box from `low` to
/// `high` (y from −0.05 to 1).
fn floor_under_a_box(name: &str, cells: u32, low: [f32; 2], high: [f32; 2]) -> Scene {
    let side = 4.0 / cells as f32;
    let mut floor = MeshSpec {
        name: "floor".into(),
        positions: Vec::new(),
        normals: None,
        lightmap_uv: None,
        indices: Vec::new(),
        material: MaterialSpec::diffuse(0.5),
    };
    for j in 0..=cells {
        for i in 0..=cells {
            floor.positions.push([-2.0 + i as f32 * side, 0.0, -2.0 + j as f32 * side]);
        }
    }
    for j in 0..cells {
        for i in 0..cells {
            let k = j * (cells + 1) + i;
            floor.indices.extend([k, k + cells + 1, k + cells + 2, k, k + cells + 2, k + 1]);
        }
    }
    let mut meshes = vec![floor];
    meshes.extend(solid_box(
        "box_",
        Vec3::new(low[0], -0.05, low[1]),
        Vec3::new(high[0], 1.0, high[1]),
        MaterialSpec::diffuse(0.5),
    ));
    Scene::load(&write_gltf(&test_dir(name), "floor", &meshes), 1).unwrap()
}

/// The floor of 8 × 8 cells under a box that covers its middle 4 × 4 cells
/// and a little more: those 32 triangles are never seen.
fn floor_cells_under_a_box() -> Scene {
    floor_under_a_box("buried_cells", 8, [-1.1, -1.1], [1.1, 1.1])
}

/// The texels an instance's generated charts cover: their UV area times
/// the lightmap's size.
fn chart_texels(instance: &bundlebake::scene::MeshInstance) -> f32 {
    let uv = instance.lightmap_uv.as_ref().unwrap();
    let [w, h] = instance.lightmap_size.unwrap();
    let area: f32 = instance
        .triangles
        .iter()
        .map(|t| {
            let q = t.map(|i| uv[i as usize]);
            0.5 * (q[1] - q[0]).perp_dot(q[2] - q[0]).abs()
        })
        .sum();
    area * (w * h) as f32
}

/// UV area per world area over the floor's triangles inside (true) or
/// outside the box's footprint [-1, 1]².
fn density_squared(instance: &bundlebake::scene::MeshInstance, inside: bool) -> f32 {
    let uv = instance.lightmap_uv.as_ref().unwrap();
    let (mut uv_area, mut world_area) = (0.0, 0.0);
    for t in &instance.triangles {
        let p = t.map(|i| instance.positions[i as usize]);
        let under = p.iter().all(|p| p.x.abs() <= 1.0 + 1e-4 && p.z.abs() <= 1.0 + 1e-4);
        if under != inside {
            continue;
        }
        let q = t.map(|i| uv[i as usize]);
        uv_area += 0.5 * (q[1] - q[0]).perp_dot(q[2] - q[0]).abs();
        world_area += 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
    }
    uv_area / world_area
}

#[test]
fn triangles_buried_in_other_geometry_get_a_sixteenth_of_the_texels() {
    let settings = UnwrapSettings { buried_scale: 0.25, ..unwrap_settings(16.0) };
    let mut scene = floor_cells_under_a_box();
    let generated = bundlebake::bake::generate_lightmap_uvs(&mut scene, &settings, None).unwrap();
    let floor = generated.iter().find(|g| g.node == "floor").expect("the floor is unwrapped");
    println!("{floor:?}");
    assert_eq!(floor.buried_triangles, 32, "the middle 4 × 4 cells");
    let instance = scene.instances.iter().find(|i| i.node_name == "floor").unwrap();
    assert_eq!(chart_overlap(instance), (0, 0), "no overlap, every triangle with UV area");
    let [width, height] = instance.lightmap_size.unwrap();
    let texel_density = |inside| (density_squared(instance, inside) * (width * height) as f32).sqrt();
    let (seen, buried) = (texel_density(false), texel_density(true));
    println!("texels per metre: {seen:.2} seen, {buried:.2} buried");
    assert!((seen / 16.0 - 1.0).abs() < 0.05, "the seen floor at the density: {seen}");
    assert!((buried / seen / 0.25 - 1.0).abs() < 0.05, "buried at a quarter of it: {buried} vs {seen}");

    // At scale 1 the same unwrap as before: one density for all.
    let mut unscaled = floor_cells_under_a_box();
    let generated = bundlebake::bake::generate_lightmap_uvs(&mut unscaled, &unwrap_settings(16.0), None).unwrap();
    assert!(generated.iter().all(|g| g.buried_triangles == 0));
    let instance = unscaled.instances.iter().find(|i| i.node_name == "floor").unwrap();
    let ratio = density_squared(instance, true) / density_squared(instance, false);
    assert!((ratio - 1.0).abs() < 0.05, "{ratio}");
    // Chart texels: 16 m² of floor at 16² texels per m², against 12 m²
    // seen and 4 m² buried at 4² per m².
    let scaled = chart_texels(scene.instances.iter().find(|i| i.node_name == "floor").unwrap());
    let full = chart_texels(instance);
    println!("chart texels: {full:.0} at one density, {scaled:.0} with buried triangles at 1/4");
    assert!((full / 4096.0 - 1.0).abs() < 0.02, "{full}");
    assert!((scaled / (12.0 * 256.0 + 4.0 * 16.0) - 1.0).abs() < 0.02, "{scaled}");
}

#[test]
fn partly_buried_triangles_are_split_and_their_buried_pieces_packed_small() {
    // Two floor triangles, 8 m² each, both running under a box whose
    // 2 × 2 m footprint is off the split grid. Three levels give 0.5 m legs:
    // the 9 cells inside [−1.3, 0.7] × [−0.9, 1.1] (18 pieces, 2.25 m²)
    // are buried whole.
    let (low, high) = ([-1.3, -0.9], [0.7, 1.1]);
    let settings = UnwrapSettings { buried_scale: 0.25, buried_split_levels: 3, ..unwrap_settings(16.0) };
    let mut scene = floor_under_a_box("buried_split", 1, low, high);
    let generated = bundlebake::bake::generate_lightmap_uvs(&mut scene, &settings, None).unwrap();
    let floor_uvs = generated.iter().find(|g| g.node == "floor").expect("the floor is unwrapped");
    println!("{floor_uvs:?}");
    assert_eq!(floor_uvs.split_triangles, 2);
    let floor = scene.instances.iter().find(|i| i.node_name == "floor").unwrap();
    assert_eq!(chart_overlap(floor), (0, 0), "no overlap, every piece with UV area");

    // Watertight: every edge (by position) has two pieces, except on the
    // floor's border, and the pieces cover the floor once.
    let key = |p: Vec3| p.to_array().map(f32::to_bits);
    let mut edges: std::collections::HashMap<([u32; 3], [u32; 3]), u32> = Default::default();
    let mut area = 0.0;
    for t in &floor.triangles {
        let p = t.map(|i| floor.positions[i as usize]);
        area += 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
        for k in 0..3 {
            let (a, b) = (key(p[k]), key(p[(k + 1) % 3]));
            *edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    assert!((area - 16.0).abs() < 1e-3, "area {area}");
    for ((a, b), count) in &edges {
        let (a, b) = (Vec3::from_array(a.map(f32::from_bits)), Vec3::from_array(b.map(f32::from_bits)));
        let border = (a.x.abs() == 2.0 && a.x == b.x) || (a.z.abs() == 2.0 && a.z == b.z);
        assert_eq!(*count, if border { 1 } else { 2 }, "edge {a} – {b}: a T-junction or a hole");
    }

    // Per piece, its density: the buried ones at a quarter, inside the box.
    let uv = floor.lightmap_uv.as_ref().unwrap();
    let [width, height] = floor.lightmap_size.unwrap();
    let (mut buried_area, mut buried_pieces) = (0.0, 0);
    for t in &floor.triangles {
        let p = t.map(|i| floor.positions[i as usize]);
        let q = t.map(|i| uv[i as usize]);
        let world = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
        let texels = 0.5 * (q[1] - q[0]).perp_dot(q[2] - q[0]).abs() * (width * height) as f32;
        let density = (texels / world).sqrt();
        if density < 8.0 {
            assert!((density / 4.0 - 1.0).abs() < 0.05, "a buried piece at {density} texels/m");
            let inside = p.iter().all(|p| {
                (low[0] - 0.1..=high[0] + 0.1).contains(&p.x) && (low[1] - 0.1..=high[1] + 0.1).contains(&p.z)
            });
            assert!(inside, "a piece packed small outside the box: {p:?}");
            buried_area += world;
            buried_pieces += 1;
        } else {
            assert!((density / 16.0 - 1.0).abs() < 0.05, "a seen piece at {density} texels/m");
        }
    }
    let chart_texels = chart_texels(floor);
    println!("{buried_pieces} pieces, {buried_area} m² packed small; {chart_texels:.0} chart texels");
    assert_eq!(buried_pieces, floor_uvs.buried_triangles);
    assert!((2.25 - 1e-3..4.0).contains(&buried_area), "{buried_area} m² of the 4 m² under the box");
    let expected = (16.0 - buried_area) * 256.0 + buried_area * 16.0;
    assert!((chart_texels / expected - 1.0).abs() < 0.02, "{chart_texels} chart texels against {expected}");

    // Unsplit, both triangles keep the full density.
    let mut unsplit = floor_under_a_box("buried_unsplit", 1, low, high);
    let generated = bundlebake::bake::generate_lightmap_uvs(
        &mut unsplit,
        &UnwrapSettings { buried_split_levels: 0, ..settings },
        None,
    )
    .unwrap();
    let floor_uvs = generated.iter().find(|g| g.node == "floor").unwrap();
    assert_eq!((floor_uvs.split_triangles, floor_uvs.buried_triangles), (0, 0));
    assert_eq!(unsplit.instances.iter().find(|i| i.node_name == "floor").unwrap().triangles.len(), 2);
}
