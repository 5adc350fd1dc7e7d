//! Hardware tessellation in the bake: smoothed and displaced surfaces
//! receive, shadow and occlude as the tessellated surface, against closed
//! forms.

mod common;

use std::f32::consts::PI;

use bundlebake::bake::emitters::EmitterSelection;
use bundlebake::bake::texels::{rasterize_texels, ReceiverKind, TexelData, SAMPLES_PER_TEXEL};
use bundlebake::bake::{BakeOutput, BakeSettings};
use bundlebake::scene::tessellation::{Displacement, Tessellation, TessellationMode};
use bundlebake::scene::{Scene, Texture};
use common::*;
use glam::{Vec2, Vec3, Vec4};

/// Every material of `scene` tessellated so.
fn tessellate(
    scene: &mut Scene,
    mode: TessellationMode,
    edge_length: f32,
    max_level: u32,
    displacement: Option<Displacement>,
) {
    for material in &mut scene.materials {
        material.tessellation = Some(Tessellation { mode, edge_length, max_level, displacement: displacement.clone() });
    }
}

/// A unit icosphere of 320 triangles (each icosahedron face cut in 16),
/// vertices on the sphere with exact normals, each triangle its own chart
/// of an 18 × 18 grid of the lightmap.
fn icosphere(dir: &std::path::Path) -> Scene {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let v: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vec3::from_array(*p).normalize())
    .collect();
    let faces = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let n = 4;
    let mut triangles = Vec::new();
    for f in faces {
        let (a, b, c) = (v[f[0]], v[f[1]], v[f[2]]);
        let point =
            |i: usize, j: usize| (a + (b - a) * (i as f32 / n as f32) + (c - a) * (j as f32 / n as f32)).normalize();
        for i in 0..n {
            for j in 0..n - i {
                triangles.push([point(i, j), point(i + 1, j), point(i, j + 1)]);
                if i + j + 1 < n {
                    triangles.push([point(i + 1, j), point(i + 1, j + 1), point(i, j + 1)]);
                }
            }
        }
    }
    assert_eq!(triangles.len(), 320);
    let cell = 1.0 / 18.0;
    let pad = cell * 0.15;
    let mut mesh = MeshSpec {
        name: "sphere".into(),
        positions: Vec::new(),
        normals: Some(Vec::new()),
        lightmap_uv: Some(Vec::new()),
        indices: Vec::new(),
        material: MaterialSpec::diffuse(0.5),
    };
    for (k, tri) in triangles.iter().enumerate() {
        let origin = Vec2::new((k % 18) as f32, (k / 18) as f32) * cell;
        let uv = [origin + Vec2::splat(pad), origin + Vec2::new(cell - pad, pad), origin + Vec2::new(pad, cell - pad)];
        for (p, uv) in tri.iter().zip(uv) {
            mesh.indices.push(mesh.positions.len() as u32);
            mesh.positions.push(p.to_array());
            mesh.normals.as_mut().unwrap().push(p.to_array());
            mesh.lightmap_uv.as_mut().unwrap().push(uv.to_array());
        }
    }
    Scene::load(&write_gltf(dir, "icosphere", &[mesh]), 1).unwrap()
}

/// The worst distance from the unit sphere of any receiver sample.
fn worst_sphere_error(texels: &TexelData) -> f32 {
    texels
        .receivers
        .samples
        .iter()
        .map(|s| (Vec3::from_slice(&s.position[..3]).length() - 1.0).abs())
        .fold(0.0, f32::max)
}

fn sphere_layout(scene: &Scene) -> TexelData {
    rasterize_texels(scene, &fixed_layout(288), &EmitterSelection::default())
}

#[test]
fn sphere_receivers_lie_on_the_tessellated_surface() {
    let dir = test_dir("tessellated_sphere_layout");
    let base = icosphere(&dir);
    let error = |mode| {
        let mut scene = base.clone();
        tessellate(&mut scene, mode, 0.03, 16, None);
        worst_sphere_error(&sphere_layout(&scene))
    };
    let untessellated = worst_sphere_error(&sphere_layout(&base));
    let flat = error(TessellationMode::Flat);
    let phong = error(TessellationMode::Phong { alpha: 0.75 });
    let pn = error(TessellationMode::Pn);
    eprintln!("worst distance from the unit sphere: base {untessellated:.2e}, flat {flat:.2e}, phong {phong:.2e}, pn {pn:.2e}");
    assert_eq!(flat, untessellated, "flat without displacement is the base mesh");
    assert!(flat > 1e-2 && flat < 4e-2, "flat {flat}");
    assert!(phong < 1e-2 && phong < flat / 2.0, "phong {phong}");
    assert!(pn < 1e-3, "pn {pn}");
}

#[test]
fn pn_sphere_under_uniform_sky_receives_pi_l_everywhere() {
    let dir = test_dir("tessellated_sphere_sky");
    let mut scene = icosphere(&dir);
    tessellate(&mut scene, TessellationMode::Pn, 0.03, 16, None);
    // Inside, a receiver that only a crack between patches (whose shared
    // edges differ in length from patch to patch, so in level) could light.
    let inner = Scene::load(
        &write_gltf(
            &dir,
            "inner",
            &[MeshSpec::quad(
                "inner",
                Vec3::new(-0.3, -0.2, -0.3),
                Vec3::Z * 0.6,
                Vec3::X * 0.6,
                MaterialSpec::diffuse(0.5),
            )],
        ),
        1,
    )
    .unwrap();
    let mut inner_instance = inner.instances[0].clone();
    inner_instance.triangle_materials.iter_mut().for_each(|m| *m = scene.materials.len() as u32);
    scene.materials.push(inner.materials[0].clone());
    scene.instances.push(inner_instance);
    for material in &mut scene.materials {
        material.double_sided = true;
    }
    let settings = BakeSettings { sky: Vec3::ONE, layout: fixed_layout(288), ..test_settings() };
    let output = bake_checked(&scene, &settings);
    let report = output.stats.tessellation.as_ref().expect("a tessellation report");
    assert_eq!(report.triangles, 320);
    assert!(report.max_level >= 9.0, "levels {report:?}");
    let sphere = lightmap_of(&scene, &output, "sphere");
    let mut worst = 0.0f32;
    let mut inside = 0.0f32;
    for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
        let &ReceiverKind::Texel { lightmap, .. } = kind else {
            panic!("every receiver is a texel");
        };
        assert!(!output.resolved.invalid[r], "receiver {r} invalid");
        if lightmap == sphere {
            worst = worst.max((output.resolved.irradiance[r].x / PI - 1.0).abs());
        } else {
            inside = inside.max(output.resolved.irradiance[r].x);
        }
    }
    eprintln!("pn sphere under L = 1: worst |E/π − 1| = {worst:.2e}; inside, E at most {inside:.2e}");
    assert!(worst < 0.005, "worst relative error {worst}");
    // One ray through a crack would add about 2π·L/N.
    let one_ray = 2.0 * PI / settings.directions as f32;
    assert!(inside < 0.1 * one_ray, "sky leaks through a crack: E = {inside} inside");
    let difference = report.device_difference.expect("the device check ran");
    assert!(difference < 1e-6, "device and host tessellate {difference} m apart");
}

/// The memory plan's bytes in `category`.
fn plan_bytes(output: &BakeOutput, category: &str) -> u64 {
    output.stats.memory.entries.iter().filter(|e| e.category == category).map(|e| e.bytes).sum()
}

#[test]
fn tessellation_keeps_the_base_meshes_geometry_bytes() {
    let dir = test_dir("tessellated_sphere_memory");
    let base = icosphere(&dir);
    let mut pn = base.clone();
    tessellate(&mut pn, TessellationMode::Pn, 0.01, 64, None);
    let settings = BakeSettings { directions: 8, layout: fixed_layout(288), ..test_settings() };
    let (plain, tessellated) = (bake_checked(&base, &settings), bake_checked(&pn, &settings));
    assert_eq!(plan_bytes(&plain, "geometry"), plan_bytes(&tessellated, "geometry"));
    assert!(plan_bytes(&plain, "geometry") > 0);
    let report = tessellated.stats.tessellation.as_ref().unwrap();
    assert!(report.generated_triangles > 100 * 320, "{report:?}");
}

/// An up-facing plane over [x0, x0 + size] × [z0, z0 + size] at height y,
/// cut into cells × cells quads; UV (x, z) over the plane's [0, 1]².
fn grid_plane(name: &str, x0: f32, z0: f32, y: f32, size: f32, cells: u32, material: MaterialSpec) -> MeshSpec {
    let mut mesh = MeshSpec {
        name: name.into(),
        positions: Vec::new(),
        normals: Some(Vec::new()),
        lightmap_uv: Some(Vec::new()),
        indices: Vec::new(),
        material,
    };
    for j in 0..=cells {
        for i in 0..=cells {
            let (u, v) = (i as f32 / cells as f32, j as f32 / cells as f32);
            mesh.positions.push([x0 + u * size, y, z0 + v * size]);
            mesh.normals.as_mut().unwrap().push([0.0, 1.0, 0.0]);
            mesh.lightmap_uv.as_mut().unwrap().push([u, v]);
        }
    }
    let at = |i: u32, j: u32| j * (cells + 1) + i;
    for j in 0..cells {
        for i in 0..cells {
            // Counter-clockwise seen from +y: (x, z) → (x, z + 1) → (x + 1, z + 1).
            mesh.indices.extend([at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
        }
    }
    mesh
}

/// A displacement texture of one row: `f(u)` at each texel centre.
fn row_texture(width: u32, f: impl Fn(f32) -> f32) -> Texture {
    Texture {
        width,
        height: 1,
        texels: (0..width).map(|i| Vec4::splat(f((i as f32 + 0.5) / width as f32))).collect(),
        tex_coord: 0,
        uv_transform: glam::Affine2::IDENTITY,
    }
}

const WAVE_AMPLITUDE: f32 = 0.02;
const WAVELENGTH: f32 = 0.5;
const PLANE_SIZE: f32 = 2.0;

fn wave_height(x: f32) -> f32 {
    WAVE_AMPLITUDE * (2.0 * PI * x / WAVELENGTH).sin()
}

/// A 2 m plane displaced by A·sin(2πx/λ), A = 2 cm, λ = 0.5 m: steepest
/// slope atan(2πA/λ) = 14.1°.
fn wavy_plane(name: &str) -> Scene {
    let dir = test_dir(name);
    let plane = grid_plane("wave", 0.0, 0.0, 0.0, PLANE_SIZE, 8, MaterialSpec::diffuse(0.5));
    let mut scene = Scene::load(&write_gltf(&dir, "wave", &[plane]), 1).unwrap();
    let periods = PLANE_SIZE / WAVELENGTH;
    let texture = row_texture(1024, |u| 0.5 + 0.5 * (2.0 * PI * periods * u).sin());
    let displacement = Displacement { texture: Some(texture), factor: 2.0 * WAVE_AMPLITUDE, offset: -WAVE_AMPLITUDE };
    tessellate(&mut scene, TessellationMode::Flat, 0.01, 64, Some(displacement));
    scene
}

/// Per texel of the plane: the mean x of its samples, the analytic E of
/// each sample (sun from +x at `elevation`, unshadowed) averaged, and E.
fn wave_texels(output: &BakeOutput, elevation: f32, lux: f32) -> Vec<(f32, f32, f32)> {
    let l = Vec3::new(elevation.cos(), elevation.sin(), 0.0);
    let receivers = &output.texels.receivers;
    (0..receivers.len())
        .filter(|&r| !output.resolved.invalid[r] && receivers.coverage[r] == 1.0)
        .map(|r| {
            let samples = &receivers.samples[r * SAMPLES_PER_TEXEL..(r + 1) * SAMPLES_PER_TEXEL];
            let analytic = samples
                .iter()
                .map(|s| {
                    let x = s.position[0];
                    let slope = WAVE_AMPLITUDE * 2.0 * PI / WAVELENGTH * (2.0 * PI * x / WAVELENGTH).cos();
                    lux * Vec3::new(-slope, 1.0, 0.0).normalize().dot(l).max(0.0)
                })
                .sum::<f32>()
                / SAMPLES_PER_TEXEL as f32;
            let x = samples.iter().map(|s| s.position[0]).sum::<f32>() / SAMPLES_PER_TEXEL as f32;
            (x, analytic, output.resolved.irradiance[r].x)
        })
        .collect()
}

fn wave_settings(elevation: f32, lux: f32) -> BakeSettings {
    BakeSettings {
        directions: 8,
        layout: fixed_layout(128),
        suns: vec![sun(-Vec3::new(elevation.cos(), elevation.sin(), 0.0), lux)],
        ..test_settings()
    }
}

#[test]
fn displaced_plane_under_a_high_sun_receives_e_cos_of_the_analytic_normal() {
    let elevation = 30f32.to_radians();
    let scene = wavy_plane("tessellated_wave_high_sun");
    // Each seed turns and shifts the sun bundles' ray grids anew: rays that
    // start beside a receiver just past an inflection of the wave, where
    // the surface behind it rises over its tangent plane, must not shadow
    // it (the one-sided concavity of src/bake/tessellation.rs).
    for seed in [1, 2, 3] {
        let output = bake_checked(&scene, &BakeSettings { seed, ..wave_settings(elevation, 1000.0) });
        let texels = wave_texels(&output, elevation, 1000.0);
        assert!(texels.len() > 10_000, "{} full texels", texels.len());
        let worst = texels.iter().map(|&(_, analytic, e)| (e / analytic - 1.0).abs()).fold(0.0, f32::max);
        let (lo, hi) = texels.iter().fold((f32::MAX, 0.0f32), |(lo, hi), t| (lo.min(t.2), hi.max(t.2)));
        eprintln!(
            "seed {seed}, sun at 30° over the wave: E from {lo:.0} to {hi:.0} lx, worst error against E⊥(n·l) {worst:.2e}"
        );
        assert!(worst < 0.01, "seed {seed}: worst relative error {worst}");
        // The flat plane would read 500 lx everywhere.
        assert!(lo < 400.0 && hi > 600.0, "the slopes show: {lo}..{hi}");
    }
}

/// Whether the ray from (x, h(x)) toward a sun from +x at `elevation`
/// meets the wave.
fn wave_shadowed(x: f32, elevation: f32) -> bool {
    let h = wave_height(x);
    let rise = elevation.tan();
    let step = WAVELENGTH / 2000.0;
    (1..4000).any(|k| {
        let d = k as f32 * step;
        wave_height(x + d) > h + d * rise
    })
}

#[test]
fn displaced_plane_under_a_low_sun_shadows_itself_where_the_analytic_ray_says() {
    let elevation = 8f32.to_radians();
    let scene = wavy_plane("tessellated_wave_low_sun");
    let output = bake_checked(&scene, &wave_settings(elevation, 1000.0));
    let texel_width = PLANE_SIZE / 128.0;
    let (mut checked, mut wrong, mut shadowed) = (0, 0, 0);
    for (x, analytic, e) in wave_texels(&output, elevation, 1000.0) {
        // Away from the far edge, whose rays leave the plane, and from
        // shadow boundaries by two texels (3 cm, three ray spacings: rays
        // that graze a crest start up to two spacings along their way).
        if x > PLANE_SIZE - WAVELENGTH || analytic < 50.0 {
            continue;
        }
        let near = |d: f32| wave_shadowed(x + d, elevation);
        let expected = near(0.0);
        if [-2.0, -1.0, 1.0, 2.0].iter().any(|&k| near(k * texel_width) != expected) {
            continue;
        }
        checked += 1;
        shadowed += usize::from(expected);
        let baked_shadowed = e < 0.5 * analytic;
        wrong += usize::from(baked_shadowed != expected);
    }
    eprintln!("sun at 8° over the wave: {shadowed} of {checked} texels in self-shadow, {wrong} disagree with the analytic ray");
    assert!(shadowed * 10 > checked, "a self-shadowed band exists: {shadowed} of {checked}");
    assert!(wrong * 100 < checked, "{wrong} of {checked} texels disagree");
}

const BUMP_HEIGHT: f32 = 0.5;
const BUMP_RADIUS: f32 = 0.45;

/// The bump's height at (x, z): H·cos²(πr/2R) inside radius R of the
/// plate's centre (the origin).
fn bump_height(x: f32, z: f32) -> f32 {
    let r = (x * x + z * z).sqrt();
    if r < BUMP_RADIUS {
        BUMP_HEIGHT * (PI * r / (2.0 * BUMP_RADIUS)).cos().powi(2)
    } else {
        0.0
    }
}

/// A 4 m ground and, 2 mm above its middle, a 1 m plate displaced into a
/// bump of height 0.5 m.
fn bump_scene(name: &str, displaced: bool) -> Scene {
    let dir = test_dir(name);
    let ground = grid_plane("ground", -2.0, -2.0, 0.0, 4.0, 1, MaterialSpec::diffuse(0.5));
    let plate = grid_plane("plate", -0.5, -0.5, 0.002, 1.0, 4, MaterialSpec::diffuse(0.5));
    let mut scene = Scene::load(&write_gltf(&dir, "bump", &[ground, plate]), 1).unwrap();
    if displaced {
        let side = 128;
        let texture = Texture {
            width: side,
            height: side,
            texels: (0..side * side)
                .map(|k| {
                    let (u, v) = (((k % side) as f32 + 0.5) / side as f32, ((k / side) as f32 + 0.5) / side as f32);
                    Vec4::splat(bump_height(u - 0.5, v - 0.5) / BUMP_HEIGHT)
                })
                .collect(),
            tex_coord: 0,
            uv_transform: glam::Affine2::IDENTITY,
        };
        let plate = scene.instances.iter().find(|i| i.node_name == "plate").unwrap();
        let material = &mut scene.materials[plate.triangle_materials[0] as usize];
        material.tessellation = Some(Tessellation {
            mode: TessellationMode::Flat,
            edge_length: 0.02,
            max_level: 64,
            displacement: Some(Displacement { texture: Some(texture), factor: BUMP_HEIGHT, offset: 0.0 }),
        });
    }
    scene
}

/// Shadowed area on the ground outside the plate (and 5 cm around it,
/// where the plate's own edge shadows within a ray spacing),
/// each texel counting its shadowed fraction: m².
fn ground_shadow_area(scene: &Scene, output: &BakeOutput, lit: f32) -> f32 {
    let ground = lightmap_of(scene, output, "ground");
    let texel_area = (4.0f32 / 256.0).powi(2);
    let receivers = &output.texels.receivers;
    (0..receivers.len())
        .filter(|&r| matches!(receivers.kinds[r], ReceiverKind::Texel { lightmap, .. } if lightmap == ground))
        .filter(|&r| {
            let p = receivers.samples[r * SAMPLES_PER_TEXEL].position;
            p[0].abs().max(p[2].abs()) > 0.55
        })
        .map(|r| (1.0 - output.resolved.irradiance[r].x / lit).clamp(0.0, 1.0) * texel_area)
        .sum()
}

#[test]
fn displaced_bump_casts_the_shadow_its_height_gives() {
    let elevation = 25f32.to_radians();
    // The sun shines from +x: the shadow falls toward −x.
    let to_sun = Vec3::new(elevation.cos(), elevation.sin(), 0.0);
    let settings =
        BakeSettings { directions: 8, layout: fixed_layout(256), suns: vec![sun(-to_sun, 1000.0)], ..test_settings() };
    let lit = 1000.0 * elevation.sin();
    let flat = bump_scene("tessellated_bump_flat", false);
    let flat_area = ground_shadow_area(&flat, &bake_checked(&flat, &settings), lit);
    let bump = bump_scene("tessellated_bump", true);
    let bump_output = bake_checked(&bump, &settings);
    let area = ground_shadow_area(&bump, &bump_output, lit);
    // The analytic shadow: ground points outside the plate whose ray
    // toward the sun passes under the bump, on a 5 mm grid.
    let step = 0.005;
    let mut expected = 0.0;
    for i in 0..(4.0 / step) as i32 {
        for k in 0..(4.0 / step) as i32 {
            let (x, z) = (-2.0 + (i as f32 + 0.5) * step, -2.0 + (k as f32 + 0.5) * step);
            if x.abs().max(z.abs()) <= 0.55 {
                continue;
            }
            let shadowed = (1..400).any(|s| {
                let p = Vec3::new(x, 0.0, z) + to_sun * (s as f32 * 0.005);
                p.x.abs() <= 0.5 && p.z.abs() <= 0.5 && bump_height(p.x, p.z) > p.y - 0.002
            });
            if shadowed {
                expected += step * step;
            }
        }
    }
    eprintln!(
        "bump shadow on the ground: {area:.4} m² baked, {expected:.4} m² analytic; untessellated {flat_area:.4} m²"
    );
    assert!(expected > 0.1, "the test's shadow is large enough to measure: {expected}");
    assert!((area / expected - 1.0).abs() < 0.1, "baked {area} against {expected}");
    assert!(flat_area < 0.05 * expected, "the untessellated plate casts no shadow there: {flat_area}");
}

#[test]
fn flat_tessellation_at_level_one_is_bit_identical_to_the_base_mesh() {
    // A room with a box, a mesh without lightmap UVs (per-vertex radiance)
    // and sky through an opening, sun and bounces: every path of the raster.
    let dir = test_dir("tessellated_flat_regression");
    let mut meshes = room_meshes(Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 0.8, 0.5), MaterialSpec::diffuse(0.6));
    meshes.retain(|m| m.name != "ceiling");
    meshes.push(
        MeshSpec::quad(
            "panel",
            Vec3::new(-1.0, 1.5, 1.0),
            Vec3::X * 0.8,
            Vec3::Y * 0.6,
            MaterialSpec::diffuse(0.5).two_sided(),
        )
        .without_lightmap(),
    );
    let base = Scene::load(&write_gltf(&dir, "room", &meshes), 1).unwrap();
    let mut level_one = base.clone();
    tessellate(&mut level_one, TessellationMode::Flat, 1e6, 64, None);
    // The buried-sample lift skips tessellated meshes (the host BVH holds
    // their base triangles), so it is off for both: this test compares
    // the raster paths.
    let settings = BakeSettings {
        sky: Vec3::splat(0.8),
        suns: vec![sun(Vec3::new(0.3, -1.0, 0.2), 500.0)],
        bounces: Some(2),
        lift_buried_samples: false,
        ..test_settings()
    };
    let plain = bake_checked(&base, &settings);
    let tessellated = bake_checked(&level_one, &settings);
    let report = tessellated.stats.tessellation.as_ref().expect("tessellated");
    assert_eq!((report.max_level, report.generated_triangles as usize), (1.0, report.triangles));
    assert_eq!(plain.texels.receivers.samples, tessellated.texels.receivers.samples);
    let bits =
        |o: &BakeOutput| o.resolved.irradiance.iter().flat_map(|e| e.to_array().map(f32::to_bits)).collect::<Vec<_>>();
    let differing = bits(&plain).iter().zip(bits(&tessellated)).filter(|(a, b)| *a != b).count();
    assert_eq!(differing, 0, "{differing} irradiance components differ");
}

#[test]
fn gltf_displacement_extension_and_extras_are_read() {
    let dir = test_dir("tessellation_gltf");
    let plane = grid_plane("plane", 0.0, 0.0, 0.0, 1.0, 2, MaterialSpec::diffuse(0.5));
    let path = write_gltf(&dir, "displaced", &[plane]);
    // A 16-bit height ramp: 0 at u = 0 to 1 at u = 1.
    let ramp = image::ImageBuffer::from_fn(64, 2, |x, _| image::Luma([(x * 65535 / 63) as u16]));
    ramp.save(dir.join("height.png")).unwrap();
    let edit = |material: serde_json::Value| {
        let mut document: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        document["materials"][0] = material;
        document["images"] = serde_json::json!([{"uri": "height.png"}]);
        document["textures"] = serde_json::json!([{"source": 0}]);
        document["extensionsUsed"] = serde_json::json!(["KHR_materials_displacement"]);
        std::fs::write(&path, serde_json::to_string(&document).unwrap()).unwrap();
        Scene::load(&path, 1)
    };
    let scene = edit(serde_json::json!({
        "name": "ground",
        "extensions": {"KHR_materials_displacement": {
            "displacementGeometryTexture": {"index": 0, "texCoord": 0},
            "displacementGeometryFactor": 0.1,
            "displacementGeometryOffset": -0.05,
        }},
        "extras": {"bundlebake": {"tessellation": {"mode": "phong", "alpha": 0.5, "edgeLength": 0.05, "maxLevel": 8}}},
    }))
    .unwrap();
    let tessellation = scene.materials[0].tessellation.as_ref().expect("tessellated");
    assert_eq!(tessellation.mode, TessellationMode::Phong { alpha: 0.5 });
    assert_eq!((tessellation.edge_length, tessellation.max_level), (0.05, 8));
    let displacement = tessellation.displacement.as_ref().expect("displaced");
    assert_eq!((displacement.factor, displacement.offset), (0.1, -0.05));
    let texture = displacement.texture.as_ref().expect("a texture");
    assert_eq!((texture.width, texture.height), (64, 2));
    assert!((texture.sample(Vec2::new(63.5 / 64.0, 0.5)).x - 1.0).abs() < 1e-4, "linear, not sRGB");
    assert_eq!(displacement.range(), (-0.05, 0.05));

    // Displacement alone tessellates flat with the defaults.
    let scene = edit(serde_json::json!({
        "name": "ground",
        "extensions": {"KHR_materials_displacement": {"displacementGeometryFactor": 0.02}},
    }))
    .unwrap();
    let tessellation = scene.materials[0].tessellation.as_ref().unwrap();
    assert_eq!(
        (tessellation.mode, tessellation.edge_length, tessellation.max_level),
        (TessellationMode::Flat, 0.1, 16)
    );
    assert_eq!(tessellation.displacement.as_ref().unwrap().range(), (0.02, 0.02));

    // Bad values name the material and the field.
    let error = edit(serde_json::json!({
        "name": "ground",
        "extras": {"bundlebake": {"tessellation": {"mode": "cubic"}}},
    }))
    .unwrap_err()
    .to_string();
    assert!(error.contains("material 'ground'") && error.contains("mode 'cubic'"), "{error}");
    let error = edit(serde_json::json!({
        "name": "ground",
        "extras": {"bundlebake": {"tessellation": {"maxLevel": 65}}},
    }))
    .unwrap_err()
    .to_string();
    assert!(error.contains("maxLevel") && error.contains(&path.display().to_string()), "{error}");
}

#[test]
fn the_cpu_backend_refuses_a_tessellated_scene() {
    let dir = test_dir("tessellation_cpu_backend");
    let mut scene = icosphere(&dir);
    tessellate(&mut scene, TessellationMode::Pn, 0.1, 4, None);
    let settings = BakeSettings { backend: bundlebake::bake::Backend::Cpu, ..test_settings() };
    let error = bundlebake::bake::bake(&scene, &settings, &mut |_| {}).err().expect("refused").to_string();
    assert!(error.contains("--tessellation off"), "{error}");
}

#[test]
fn the_tessellation_bench_keeps_geometry_and_fragments_while_triangles_grow() {
    let scene = Scene::load(
        std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/tessellation/courtyard.gltf")),
        1,
    )
    .unwrap();
    let base = BakeSettings {
        directions: 8,
        layout: bundlebake::bake::texels::LayoutSettings { texels_per_meter: 4.0, ..Default::default() },
        ..test_settings()
    };
    let rows = bundlebake::bench::tessellation(&scene, &base, &[1, 4], &mut |_| {}).unwrap();
    eprintln!("{}", bundlebake::bench::tessellation_table(&rows));
    assert_eq!(rows.iter().map(|r| r.max_level).collect::<Vec<_>>(), [None, Some(1), Some(4)]);
    assert!(rows.iter().all(|r| r.geometry_bytes == rows[0].geometry_bytes), "geometry bytes differ");
    assert_eq!(rows[1].generated_triangles, 152, "level 1: one triangle per tessellated base triangle");
    assert!(rows[2].generated_triangles >= 16 * 152, "level 4: {}", rows[2].generated_triangles);
    let (a, b) = (rows[1].mean_fragments_per_direction, rows[2].mean_fragments_per_direction);
    assert!((b / a - 1.0).abs() < 0.05, "fragments follow area, not level: {a} and {b}");
}
