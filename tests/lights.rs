//! Sun, point and spot lights and sky maps against closed forms.

mod common;

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::bake::{Backend, BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use bundlebake::sky::EnvironmentMap;
use common::*;
use glam::{Quat, Vec3};
use serde_json::json;

fn floor(size: f32) -> MeshSpec {
    MeshSpec::quad(
        "floor",
        Vec3::new(-size / 2.0, 0.0, size / 2.0),
        Vec3::X * size,
        Vec3::Z * -size,
        MaterialSpec::diffuse(0.5),
    )
}

/// Per valid texel of lightmap `l`: (mean of its sample positions, E).
fn texels_of(output: &BakeOutput, l: u32) -> Vec<(usize, Vec3, Vec3)> {
    let receivers = &output.texels.receivers;
    receivers
        .kinds
        .iter()
        .enumerate()
        .filter(|(r, k)| {
            matches!(k, ReceiverKind::Texel { lightmap, .. } if *lightmap == l) && !output.resolved.invalid[*r]
        })
        .map(|(r, _)| {
            let centre =
                receivers.samples[r * 4..r * 4 + 4].iter().map(|s| Vec3::from_slice(&s.position[..3])).sum::<Vec3>()
                    / 4.0;
            (r, centre, output.resolved.irradiance[r])
        })
        .collect()
}

/// The half-side and height of the box in [`floor_with_a_box`].
const HALF: f32 = 0.25;
const HEIGHT: f32 = 0.5;

/// A 4 m floor with a box (without lightmap) standing on its middle, and
/// `lights`.
fn floor_with_a_box_lit(name: &str, lights: &[LightSpec]) -> Scene {
    let mut meshes = vec![floor(4.0)];
    meshes.extend(
        solid_box("box_", Vec3::new(-HALF, 0.0, -HALF), Vec3::new(HALF, HEIGHT, HALF), MaterialSpec::diffuse(0.5))
            .into_iter()
            .map(MeshSpec::without_lightmap),
    );
    Scene::load(&write_gltf_with_lights(&test_dir(name), name, &meshes, lights), 1).unwrap()
}

/// [`floor_with_a_box_lit`] without lights of its own.
fn floor_with_a_box(name: &str) -> Scene {
    floor_with_a_box_lit(name, &[])
}

#[test]
fn sun_at_sixty_degrees_gives_e0_cos_theta_and_a_projected_shadow() {
    let size = 4.0;
    let (half, height) = (HALF, HEIGHT);
    let scene = floor_with_a_box("sun");
    let e0 = 1000.0f32;
    let theta = 60f32.to_radians();
    let travel = Vec3::new(theta.sin(), -theta.cos(), 0.0);
    let mut settings = test_settings();
    settings.directions = 16;
    settings.suns = vec![sun(travel, e0)];
    settings.layout.fixed_resolution = Some(64);
    settings.rays_per_texel = Some(4.0);
    let output = bake_checked(&scene, &settings);
    let texel = size / 64.0;

    let expected = e0 * theta.cos();
    let lit: Vec<f32> = texels_of(&output, 0).iter().filter(|(_, p, _)| p.x < -1.0).map(|t| t.2.x).collect();
    let mean = lit.iter().sum::<f32>() / lit.len() as f32;
    let error = (mean - expected).abs() / expected;
    println!("sun: lit floor E {mean} vs E0·cos60 {expected}, error {error:.5}");
    assert!(error < 0.005);

    // The shadow beside the box: the top face projected along the sun,
    // minus the box's own base, spans h·tan60 × 2·half.
    let in_base = |p: Vec3| p.x.abs() < half && p.z.abs() < half;
    let dark = texels_of(&output, 0).iter().filter(|(_, p, e)| !in_base(*p) && e.x < 0.5 * expected).count();
    let shadow_area = dark as f32 * texel * texel;
    let expected_area = height * theta.tan() * 2.0 * half;
    let band = (2.0 * height * theta.tan() + 2.0 * half) * texel;
    println!("sun: shadow {shadow_area:.4} m² vs {expected_area:.4} m² (band ±{band:.4})");
    assert!((shadow_area - expected_area).abs() <= band);
}

fn point_light_scene(dir: &std::path::Path, light: serde_json::Value, position: Vec3, rotation: Quat) -> Scene {
    let path =
        write_gltf_with_lights(dir, "point", &[floor(4.0)], &[LightSpec { light, translation: position, rotation }]);
    Scene::load(&path, 1).unwrap()
}

#[test]
fn spot_light_is_dark_outside_its_cone_and_falls_off_inside() {
    let dir = test_dir("spot");
    let (intensity, h) = (80.0f32, 1.5f32);
    let (inner, outer) = (0.3f32, 0.6f32);
    // Pointing straight down: the node's −Z turned onto −Y.
    let rotation = Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
    let scene = point_light_scene(
        &dir,
        json!({"type": "spot", "intensity": intensity, "spot": {"innerConeAngle": inner, "outerConeAngle": outer}}),
        Vec3::new(0.0, h, 0.0),
        rotation,
    );
    let light = &scene.lights[0];
    assert!((light.direction - Vec3::NEG_Y).length() < 1e-5);
    let mut settings = test_settings();
    settings.directions = 8;
    settings.layout.fixed_resolution = Some(32);
    let output = bake_checked(&scene, &settings);
    let (mut outside, mut inside, mut worst) = (0, 0, 0f32);
    for (r, _, e) in texels_of(&output, 0) {
        let samples = &output.texels.receivers.samples[r * 4..r * 4 + 4];
        let analytic: f32 = samples
            .iter()
            .map(|s| {
                let to_point = Vec3::from_slice(&s.position[..3]) - light.position;
                let cd = light.direction.dot(to_point.normalize());
                let t = ((cd - outer.cos()) / (inner.cos() - outer.cos())).clamp(0.0, 1.0);
                intensity * t * t * (-to_point.normalize()).dot(Vec3::Y) / to_point.length_squared()
            })
            .sum::<f32>()
            / 4.0;
        if analytic == 0.0 {
            outside += 1;
            assert_eq!(e.x, 0.0, "light outside the outer cone");
        } else {
            inside += 1;
            worst = worst.max((e.x - analytic).abs() / analytic.max(1e-3 * intensity));
        }
    }
    println!("spot: {outside} texels outside the cone (all zero), {inside} inside, worst error {worst:.6}");
    assert!(outside > 100 && inside > 50);
    assert!(worst < 0.01);
}

fn write_env(path: &std::path::Path, width: usize, height: usize, radiance: impl Fn(usize) -> f32 + Sync) {
    exr::prelude::write_rgb_file(path, width, height, |_, y| {
        let l = radiance(y);
        (l, l, l)
    })
    .unwrap();
}

#[test]
fn sky_maps_match_the_uniform_sky_and_light_a_wall_by_the_upper_half() {
    let dir = test_dir("sky_map");
    let wall =
        MeshSpec::quad("wall", Vec3::new(0.0, -1.0, 1.0), Vec3::Y * 2.0, Vec3::Z * -2.0, MaterialSpec::diffuse(0.5));
    let scene = Scene::load(&write_gltf(&dir, "wall", &[wall]), 1).unwrap();
    let l = 1.5f32;
    let mut settings = test_settings();
    settings.sky = Vec3::splat(l);
    let uniform = mean_texel_irradiance(&bake_checked(&scene, &settings), 0).x;

    let constant = dir.join("constant.exr");
    write_env(&constant, 64, 32, |_| l);
    settings.sky = Vec3::ZERO;
    settings.sky_map = Some(EnvironmentMap::load(&constant, 30.0, 1.0).unwrap());
    let mapped = mean_texel_irradiance(&bake_checked(&scene, &settings), 0).x;

    let upper = dir.join("upper.exr");
    write_env(&upper, 64, 32, |y| if y < 16 { l } else { 0.0 });
    settings.sky_map = Some(EnvironmentMap::load(&upper, 0.0, 1.0).unwrap());
    let half_sky = mean_texel_irradiance(&bake_checked(&scene, &settings), 0).x;
    let pi = std::f32::consts::PI;
    println!(
        "vertical wall: uniform sky {uniform}, constant map {mapped}, upper-half map {half_sky} (π·L/2 = {})",
        pi * l / 2.0
    );
    assert!((mapped - uniform).abs() < 1e-4 * uniform);
    assert!((uniform - pi * l).abs() < 0.01 * pi * l);
    assert!((half_sky - pi * l / 2.0).abs() < 0.02 * pi * l / 2.0);
}

/// A sharp sun's bundles each turn and shift their ray grid, so a shadow
/// edge is the average of many grids: the texels it crosses come out
/// nearer the texel-major baker's four shadow rays per texel than the
/// steps one grid prints.
#[test]
fn sixteen_shifted_sun_bundles_antialias_a_shadow_edge() {
    let half = HALF;
    let scene = floor_with_a_box("sun_edge");
    let e0 = 1000.0f32;
    // Not along a grid axis, so that the edges cross the rays obliquely.
    let travel = Vec3::new(0.8, -0.55, 0.35).normalize();
    let mut settings = test_settings();
    settings.directions = 16;
    settings.bounces = Some(0);
    settings.suns = vec![sun(travel, e0)];
    settings.layout.fixed_resolution = Some(64);
    settings.rays_per_texel = Some(2.0);
    let exact = bake_checked(&scene, &BakeSettings { backend: Backend::Cpu, ..settings.clone() });
    let lit = e0 * -travel.y;
    // The texels the shadow's edges cross: partly lit, by the exact bake.
    let edge: Vec<(usize, f32)> = texels_of(&exact, 0)
        .into_iter()
        .filter(|(_, p, e)| e.x > 0.02 * lit && e.x < 0.98 * lit && !(p.x.abs() < half && p.z.abs() < half))
        .map(|(r, _, e)| (r, e.x))
        .collect();
    assert!(edge.len() > 20, "{} edge texels", edge.len());
    // The light the edge texels hold together (the shadow's outline), and
    // their RMS difference, over the lit E.
    let edge_error = |samples: u32| {
        let output = bake_checked(&scene, &BakeSettings { sun_samples: samples, ..settings.clone() });
        let total: f32 = edge.iter().map(|&(r, e)| output.resolved.irradiance[r].x - e).sum();
        let sum: f32 = edge.iter().map(|&(r, e)| (output.resolved.irradiance[r].x - e).powi(2)).sum();
        (total / edge.len() as f32 / lit, (sum / edge.len() as f32).sqrt() / lit)
    };
    let (one, sixteen) = (edge_error(1), edge_error(16));
    println!(
        "{} edge texels, over the lit E: one sun bundle {:+.4} in the mean, {:.4} RMS; sixteen {:+.4}, {:.4}",
        edge.len(),
        one.0,
        one.1,
        sixteen.0,
        sixteen.1
    );
    assert!(sixteen.1 < 0.8 * one.1, "one {one:?}, sixteen {sixteen:?}");
    assert!(sixteen.0.abs() < 0.06, "{sixteen:?}");
}

/// Direct light alone (16 directions, no bounces, no sky) on lightmaps of
/// `resolution`² texels, the screen chosen for `rays_per_texel`.
fn direct_light_settings(resolution: u32, rays_per_texel: f32) -> BakeSettings {
    let mut settings = test_settings();
    settings.directions = 16;
    settings.bounces = Some(0);
    settings.sky = Vec3::ZERO;
    settings.layout.fixed_resolution = Some(resolution);
    settings.bundle_resolution = None;
    settings.rays_per_texel = Some(rays_per_texel);
    settings
}

/// The texels of the shadow edges of `exact`'s lightmap `l`, those with
/// both shadow (under 5% of the most lit) and light among their 3 × 3:
/// each as its receiver, its centre and the most lit E beside it.
fn shadow_edge_texels(exact: &BakeOutput, l: u32) -> Vec<(usize, Vec3, f32)> {
    let texels = texels_of(exact, l);
    let mut grid = std::collections::HashMap::new();
    for (r, kind) in exact.texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap, x, y } = *kind {
            if lightmap == l && !exact.resolved.invalid[r] {
                grid.insert((x as i32, y as i32), exact.resolved.irradiance[r].x);
            }
        }
    }
    let at = |r: usize| match exact.texels.receivers.kinds[r] {
        ReceiverKind::Texel { x, y, .. } => (x as i32, y as i32),
        _ => unreachable!("a lightmap texel"),
    };
    texels
        .into_iter()
        .filter_map(|(r, centre, _)| {
            let (x, y) = at(r);
            let around = (-1..=1).flat_map(|i| (-1..=1).map(move |j| (x + i, y + j)));
            let around: Vec<f32> = around.filter_map(|k| grid.get(&k).copied()).collect();
            let lit = around.iter().copied().fold(0.0, f32::max);
            (lit > 0.0 && around.iter().any(|&a| a < 0.05 * lit)).then_some((r, centre, lit))
        })
        .collect()
}

#[test]
fn turned_point_light_cubes_antialias_its_shadow_edges() {
    // A point light over the box: without turns its cubes' pixel grids
    // lie square to the box's edges, so that every sample of a row of
    // texels along a shadow edge rounds its shadow test alike, and the
    // whole row can read one wrong value. Where a row's samples lie
    // against the edge depends on the light's position: the errors are
    // pooled over seven of them.
    let settings = direct_light_settings(64, 1.0);
    let texel = 4.0 / 64.0;
    let square_settings = BakeSettings { jittered_grids: false, ..settings.clone() };
    // Per bake: the squared texel errors and the squared row-mean errors,
    // each weighted by its texels, over the lit E beside each texel.
    let (mut square, mut turned, mut edges) = ([0.0f32; 2], [0.0f32; 2], 0);
    for k in 0..7 {
        let light = Vec3::new(0.1 + 0.0037 * k as f32, 1.5, 0.2 + 0.0029 * k as f32);
        let scene = floor_with_a_box_lit(&format!("point_edge_{k}"), &[point_light(10.0, light)]);
        let exact = bake_checked(&scene, &BakeSettings { backend: Backend::Cpu, ..settings.clone() });
        let edge = shadow_edge_texels(&exact, 0);
        // The shadow's outline: the box's top seen from the light, on the
        // floor; a row is the edge texels at one distance from one side.
        let scale = light.y / (light.y - HEIGHT);
        let outline = [0, 2].map(|a| [-HALF, HALF].map(|side| light[a] + (side - light[a]) * scale));
        let row_of = |c: Vec3| {
            let sides = [(0, 0), (0, 1), (1, 0), (1, 1)];
            let distance = |(a, s): (usize, usize)| c[[0, 2][a]] - outline[a][s];
            let nearest = sides.into_iter().min_by(|&p, &q| distance(p).abs().total_cmp(&distance(q).abs())).unwrap();
            (nearest, (distance(nearest) / texel).round() as i32)
        };
        let add = |pooled: &mut [f32; 2], output: &BakeOutput| {
            let mut rows = std::collections::HashMap::new();
            for &(r, centre, lit) in &edge {
                let difference = (output.resolved.irradiance[r].x - exact.resolved.irradiance[r].x) / lit;
                pooled[0] += difference * difference;
                let row = rows.entry(row_of(centre)).or_insert((0.0f32, 0));
                (row.0, row.1) = (row.0 + difference, row.1 + 1);
            }
            pooled[1] += rows.values().map(|&(sum, n)| sum * sum / n as f32).sum::<f32>();
        };
        add(&mut square, &bake_checked(&scene, &square_settings));
        add(&mut turned, &bake_checked(&scene, &settings));
        edges += edge.len();
    }
    let rms = |pooled: [f32; 2]| pooled.map(|p| (p / edges as f32).sqrt());
    let (square, turned) = (rms(square), rms(turned));
    println!(
        "{edges} edge texels, over the lit E, RMS by texel and by row mean: one square cube {:.4}, {:.4}; {} turned cubes {:.4}, {:.4}",
        square[0], square[1], settings.point_light_samples, turned[0], turned[1]
    );
    assert!(edges > 300, "{edges} edge texels");
    assert!(turned[1] < 0.65 * square[1], "rows: square {square:?}, turned {turned:?}");
    assert!(turned[0] < 0.75 * square[0], "texels: square {square:?}, turned {turned:?}");
}

/// The box lit by a 10 cd point light 1.5 m over the floor, 5 cm in from
/// the box's +z face, at the default density (128² texels on the floor, 2
/// rays per texel): the scene, the settings of its direct light, the
/// texel-major bake of it and the lit E under the light.
fn box_under_a_point_light(name: &str) -> (Scene, BakeSettings, BakeOutput, f32) {
    let light = Vec3::new(0.1, 1.5, 0.2);
    let scene = floor_with_a_box_lit(name, &[point_light(10.0, light)]);
    let settings = direct_light_settings(128, 2.0);
    let exact = bake_checked(&scene, &BakeSettings { backend: Backend::Cpu, ..settings.clone() });
    (scene, settings, exact, 10.0 / (light.y * light.y))
}

#[test]
fn a_point_light_s_narrow_shadow_at_a_box_s_foot_stays_dark() {
    // The light stands 5 cm in from the box's +z face, so that the box's
    // shadow runs 2.5 cm out from that face: its samples there, within
    // a texel of the face, are lit only through the rounding of the light's
    // pixel grid, or where the box's face is not known to stand as high
    // as their line to the light crosses it (its probes, 12 and 16
    // texels up, met it and missed its top: 2.3 cm out, the line crosses
    // its plane 15 texels up).
    let (scene, settings, exact, lit) = box_under_a_point_light("narrow_shadow");
    let output = bake_checked(&scene, &settings);
    let strip: Vec<(usize, Vec3)> = texels_of(&exact, 0)
        .into_iter()
        .filter(|(_, p, e)| p.z > HALF && p.z < HALF + 0.025 && p.x.abs() < 0.2 && e.x < 0.01 * lit)
        .map(|(r, p, _)| (r, p))
        .collect();
    assert!(strip.len() >= 10, "{} texels in the shadow's strip", strip.len());
    let brightest = strip.iter().map(|&(r, _)| output.resolved.irradiance[r].x).fold(0.0, f32::max);
    println!(
        "{} texels dark in the strip by the texel-major baker: the brightest {:.4} of the lit E",
        strip.len(),
        brightest / lit
    );
    assert!(brightest < 0.02 * lit, "a texel in the strip reads {:.3} of the lit E", brightest / lit);
}

#[test]
fn light_bundles_finer_than_the_directions_sharpen_a_point_light_s_shadow() {
    // The box's shadow under a point light at the default density: one
    // depth per ray of the light's cube faces decides each sample's
    // shadow, so an edge is blurred by about one of those rays (7 mm on
    // the floor at the direction bundles' resolution). Samples within it
    // of an edge read wrong: in the rows along the shadow's far edge,
    // whole runs of texels read a quarter or more of the lit E dark.
    let (scene, settings, exact, lit) = box_under_a_point_light("light_resolution");
    let wrong = |scale: u32| {
        let output = bake_checked(&scene, &BakeSettings { light_resolution_scale: scale, ..settings.clone() });
        texels_of(&exact, 0)
            .iter()
            .filter(|&&(r, _, e)| (output.resolved.irradiance[r].x - e.x).abs() > 0.05 * lit)
            .count()
    };
    let default = settings.light_resolution_scale;
    let (coarse, fine) = (wrong(1), wrong(default));
    println!("floor texels over 5% of the lit E off the texel-major baker: {coarse} at the directions' resolution, {fine} at {default} times it");
    assert!(default >= 2 && coarse >= 10, "scale {default}, {coarse} texels wrong at the directions' resolution");
    assert!(3 * fine <= coarse, "{coarse} texels wrong at the directions' resolution, {fine} at {default} times it");
}

/// A 2 m floor at y = 0 whose lightmap UVs end at `u_end` across, where
/// the floor meets a wall (at x = 1, facing it, without lightmap).
fn floor_chart_ending_at_a_wall(u_end: f32) -> Vec<MeshSpec> {
    let mut floor =
        MeshSpec::quad("floor", Vec3::new(-1.0, 0.0, 1.0), Vec3::X * 2.0, Vec3::Z * -2.0, MaterialSpec::diffuse(0.5));
    floor.lightmap_uv = Some(vec![[0.0, 0.0], [u_end, 0.0], [u_end, 1.0], [0.0, 1.0]]);
    let wall = MeshSpec::quad(
        "wall",
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::Z * -2.0,
        Vec3::Y,
        MaterialSpec::diffuse(0.5).two_sided(),
    )
    .without_lightmap();
    vec![floor, wall]
}

/// A chart that ends at a crease: a floor whose lightmap ends 0.14 of the
/// way across a column of texels, at the foot of a wall facing it, under a
/// sun in front of the wall. The column's samples (its first covered
/// subsamples) lie 1 mm from the wall, nearer than the least clearance a
/// sample gets (`edge_clearance::MIN_CLEARANCE`, 0.2 texels, 1.3 cm). A
/// light pass that took a crossing of its ray grid toward the wall within
/// 3/4 of that floor as clear started its test past the wall's foot,
/// behind the wall, and read the texel shadowed where the texel-major
/// baker's shadow rays see the sun: measured so, the column's texels read
/// down to 0.78 of the texel-major baker's with the sun's bundles at the
/// directions' resolution (28 of 32 more than 5% dark) and down to 0.41 at
/// three times it (all 32), whose crossings lie nearer (Sponza's sunlit
/// chart borders read dark). Now a floored sample trusts no crossing
/// toward the surface that limits it: every texel reads as the
/// texel-major baker's (to 4 digits) at scales 1 to 3.
#[test]
fn a_sun_lights_the_border_texels_of_a_chart_that_ends_at_a_wall() {
    let side = 32;
    let end = 30.14 / 32.0;
    let name = "sun_chart_at_a_wall";
    let scene = Scene::load(&write_gltf(&test_dir(name), name, &floor_chart_ending_at_a_wall(end)), 1).unwrap();
    let travel = Vec3::new(0.6, -1.0, 0.3).normalize();
    let e0 = 1000.0;
    let mut settings = direct_light_settings(side, 2.0);
    settings.suns = vec![sun(travel, e0)];
    let bundles = bake_checked(&scene, &settings);
    let exact = bake_checked(&scene, &BakeSettings { backend: Backend::Cpu, ..settings.clone() });
    let border = (end * side as f32) as u32;
    let column = |output: &BakeOutput| -> Vec<f32> {
        let mut column: Vec<(u32, f32)> = output
            .texels
            .receivers
            .kinds
            .iter()
            .enumerate()
            .filter_map(|(r, k)| match *k {
                ReceiverKind::Texel { x, y, .. } if x == border => Some((y, output.resolved.irradiance[r].x)),
                _ => None,
            })
            .collect();
        column.sort_by_key(|t| t.0);
        column.into_iter().map(|t| t.1).collect()
    };
    let (column, exact_column) = (column(&bundles), column(&exact));
    assert_eq!(column.len(), side as usize);
    let lit = e0 * -travel.y;
    assert!(exact_column.iter().all(|&e| (e - lit).abs() < 0.02 * lit), "texel-major {exact_column:?}");
    let ratios: Vec<f32> = column.iter().zip(&exact_column).map(|(b, e)| b / e).collect();
    let low = ratios.iter().copied().fold(f32::INFINITY, f32::min);
    let high = ratios.iter().copied().fold(0.0, f32::max);
    let dark = ratios.iter().filter(|&&r| r < 0.95).count();
    println!(
        "the chart's border column over the texel-major baker: {low:.4} to {high:.4}, {dark} of {side} under 0.95"
    );
    assert_eq!(dark, 0, "{ratios:?}");
}

/// `scene` under a sun of `e0` lux travelling along `travel`, 16 texels a
/// side at one ray per texel, the sun's bundles at `scale` times the
/// directions' rays: the bundle bake and the texel-major one.
fn sun_bakes(scene: &Scene, travel: Vec3, e0: f32, scale: u32) -> (BakeOutput, BakeOutput) {
    let mut settings = direct_light_settings(16, 1.0);
    settings.suns = vec![sun(travel, e0)];
    settings.light_resolution_scale = scale;
    let bundles = bake_checked(scene, &settings);
    let exact = bake_checked(scene, &BakeSettings { backend: Backend::Cpu, ..settings });
    (bundles, exact)
}

/// [`sun_bakes`] for `scene`'s own lights: the bundle bake and the
/// texel-major one, the light bundles at `scale` times the directions'
/// rays.
fn point_light_bakes(scene: &Scene, scale: u32) -> (BakeOutput, BakeOutput) {
    let settings = BakeSettings { light_resolution_scale: scale, ..direct_light_settings(16, 1.0) };
    let bundles = bake_checked(scene, &settings);
    let exact = bake_checked(scene, &BakeSettings { backend: Backend::Cpu, ..settings });
    (bundles, exact)
}

/// How deep [`bevel_at_a_wall`]'s strip runs, across the floor.
const BEVEL_DEPTH: f32 = 0.006;

/// The suns of the bevel tests, by the bevel's angle: 70° over the 45°
/// bevel, 47° over the 30° one.
const BEVEL_SUNS: [(f32, Vec3); 2] = [(45.0, Vec3::new(0.6, -1.0, 0.3)), (30.0, Vec3::new(0.3, -1.0, -0.9))];

/// A bevel narrower than the light bundles' ray spacing, between a floor
/// and a wall (Sponza's column bases and steps): a strip 6 mm deep,
/// `angle` over the floor, its own chart, one row of 12.5 cm texels
/// across it, and `lights`.
fn bevel_at_a_wall(name: &str, angle: f32, lights: &[LightSpec]) -> Scene {
    bevel_at_a_wall_with(name, angle, lights, Vec::new())
}

/// [`bevel_at_a_wall`] with `more` meshes.
fn bevel_at_a_wall_with(name: &str, angle: f32, lights: &[LightSpec], more: Vec<MeshSpec>) -> Scene {
    let depth = BEVEL_DEPTH;
    let height = depth * angle.to_radians().tan();
    let floor = MeshSpec::quad(
        "floor",
        Vec3::new(-1.0, 0.0, 1.0),
        Vec3::X * (2.0 - depth),
        Vec3::Z * -2.0,
        MaterialSpec::diffuse(0.5),
    );
    let mut strip = MeshSpec::quad(
        "bevel",
        Vec3::new(1.0 - depth, 0.0, 1.0),
        Vec3::new(depth, height, 0.0),
        Vec3::Z * -2.0,
        MaterialSpec::diffuse(0.5),
    );
    // The lightmap's scale both ways (2 m to its width): the strip runs
    // through its first row of texels, 12.5 cm square.
    let (v0, across) = (0.03, depth.hypot(height) / 2.0);
    strip.lightmap_uv = Some(vec![[0.0, v0], [0.0, v0 + across], [1.0, v0 + across], [1.0, v0]]);
    let wall = MeshSpec::quad(
        "wall",
        Vec3::new(1.0, height, 1.0),
        Vec3::Z * -2.0,
        Vec3::Y,
        MaterialSpec::diffuse(0.5).two_sided(),
    )
    .without_lightmap();
    let name = format!("{name}_{angle}");
    let mut meshes = vec![floor, strip, wall];
    meshes.extend(more);
    Scene::load(&write_gltf_with_lights(&test_dir(&name), &name, &meshes, lights), 1).unwrap()
}

/// The normal of [`bevel_at_a_wall`]'s strip.
fn bevel_normal(angle: f32) -> Vec3 {
    let (sin, cos) = angle.to_radians().sin_cos();
    Vec3::new(-sin, cos, 0.0)
}

/// The bevel's texels of `bundles` over those of `exact`, and how many are
/// off by more than 5%.
fn bevel_ratios(scene: &Scene, bundles: &BakeOutput, exact: &BakeOutput) -> (Vec<f32>, usize) {
    let l = lightmap_of(scene, bundles, "bevel");
    let ratios: Vec<f32> = texels_of(bundles, l).iter().zip(texels_of(exact, l)).map(|(b, e)| b.2.x / e.2.x).collect();
    let off = ratios.iter().filter(|&&r| (r - 1.0).abs() > 0.05).count();
    (ratios, off)
}

/// [`bevel_at_a_wall`] under a sun (travelling along `travel`) that lights
/// the bevel, the floor and the wall. The edge clearance takes a surface
/// bent 45° or less from the bevel for a facet of a curved surface and
/// sets no limit toward it, so the rays of the 3 × 3 cross the bevel's
/// plane under the floor or behind the wall, and what each meets first
/// from the sun is the lit floor or wall beside the sample. Read as an
/// occluder, the 45° bevel's texels, the sun 70° over it, read 0 to 0.25
/// of the texel-major baker at the directions' resolution and 0.06 to 0.56
/// at three times it (all 16 more than 5% dark). A first fragment rising
/// over the plane no more than the bend beside the sample, with the light
/// at least 10° higher, now counts as such a neighbour
/// (`meets_a_neighbour_first` in glsl/gather.comp). With the sun held 55°
/// over the plane whatever the bend, a 30° bevel (the floor bent 30° from
/// it, the wall 60°) under a sun 47° over it stayed dark.
#[test]
fn a_sun_lights_a_bevel_narrower_than_its_rays_between_a_floor_and_a_wall() {
    for (angle, travel) in BEVEL_SUNS {
        let (scene, normal) = (bevel_at_a_wall("sun_bevel_at_a_wall", angle, &[]), bevel_normal(angle));
        let travel = travel.normalize();
        let e0 = 1000.0;
        let lit = e0 * -travel.dot(normal);
        for scale in [1, 3] {
            let (bundles, exact) = sun_bakes(&scene, travel, e0, scale);
            let l = lightmap_of(&scene, &bundles, "bevel");
            let exact_texels = texels_of(&exact, l);
            assert!(exact_texels.iter().all(|t| (t.2.x - lit).abs() < 0.02 * lit), "texel-major {exact_texels:?}");
            let (ratios, off) = bevel_ratios(&scene, &bundles, &exact);
            assert_eq!(ratios.len(), exact_texels.len());
            println!(
                "{angle}° bevel, the sun {:.0}° over it, scale {scale}: the bevel's texels over the texel-major baker {ratios:.4?}, {off} off by more than 5%",
                (-travel.dot(normal)).asin().to_degrees(),
            );
            assert_eq!(off, 0, "{angle}° bevel, scale {scale}");
        }
    }
}

/// [`bevel_at_a_wall`] under a point light 2.5 m out along the bevel's
/// normal (70° or more over it along the whole strip), lighting the floor
/// and the wall too: its cube faces' rays cross the bevel's plane under
/// the floor or behind the wall as the sun's do. Before the point faces
/// took a lit neighbour met first (`meets_a_neighbour_first`), the 45°
/// bevel's texels read 0.25 to 1 of the texel-major baker at the
/// directions' resolution, 14 of 16 more than 5% dark.
#[test]
fn a_point_light_lights_a_bevel_narrower_than_its_rays_between_a_floor_and_a_wall() {
    for angle in [45f32, 30.0] {
        let light = point_light(100.0, Vec3::X + 2.5 * bevel_normal(angle));
        let scene = bevel_at_a_wall("point_bevel_at_a_wall", angle, &[light]);
        for scale in [1, 3] {
            let (bundles, exact) = point_light_bakes(&scene, scale);
            let (ratios, off) = bevel_ratios(&scene, &bundles, &exact);
            println!("{angle}° bevel, scale {scale}: the bevel's texels over the texel-major baker {ratios:.4?}, {off} off by more than 5%");
            assert!(ratios.len() == 16 && off == 0, "{angle}° bevel, scale {scale}");
        }
    }
}

/// The other side of `meets_a_neighbour_first`: a slab 1 cm thick held
/// 1 cm over a floor (a bench, a door's gap), under a sun 70° over the
/// floor. Seen from a floor sample under it, the slab's top rises less
/// than 45° over the floor wherever the ray's crossing lies more than
/// 1.4 cm beside the sample, but it is an occluder, not a neighbour. With
/// the rule for every sample, not only those on a crease, all 36 texels
/// the texel-major baker sees in its shadow read 0.33 to 0.64 of the lit
/// E at the directions' resolution; they must read dark.
#[test]
fn a_high_sun_keeps_the_shadow_of_a_slab_just_over_the_floor() {
    let floor =
        MeshSpec::quad("floor", Vec3::new(-1.0, 0.0, 1.0), Vec3::X * 2.0, Vec3::Z * -2.0, MaterialSpec::diffuse(0.5));
    let mut meshes = vec![floor];
    meshes.extend(
        solid_box("slab", Vec3::new(-0.4, 0.01, -0.4), Vec3::new(0.4, 0.02, 0.4), MaterialSpec::diffuse(0.5))
            .into_iter()
            .map(MeshSpec::without_lightmap),
    );
    let name = "sun_slab_over_a_floor";
    let scene = Scene::load(&write_gltf(&test_dir(name), name, &meshes), 1).unwrap();
    let travel = Vec3::new(0.3, -1.0, 0.2).normalize();
    let e0 = 1000.0;
    for scale in [1, 3] {
        let (bundles, exact) = sun_bakes(&scene, travel, e0, scale);
        let l = lightmap_of(&scene, &bundles, "floor");
        let lit = e0 * -travel.y;
        let pairs: Vec<(f32, f32)> =
            texels_of(&bundles, l).iter().zip(texels_of(&exact, l)).map(|(b, e)| (b.2.x, e.2.x)).collect();
        let dark = pairs.iter().filter(|(_, e)| *e < 0.05 * lit).count();
        let leaks: Vec<f32> =
            pairs.iter().filter(|(b, e)| *e < 0.05 * lit && *b > 0.1 * lit).map(|p| p.0 / lit).collect();
        println!(
            "scale {scale}: of the {dark} floor texels the texel-major baker sees in shadow, {} read lit: {leaks:?}",
            leaks.len()
        );
        assert!(dark >= 16 && leaks.is_empty(), "scale {scale}");
    }
}

/// Asserts that the texels of lightmap `name` whose sample positions
/// `keep` picks read dark under a shelf that runs to ±`shelf_end` along z,
/// in the bundles' bake and the texel-major one, and beside it lit at
/// `lit` (of the sample's position), as the texel-major baker reads them:
/// less the texels within a ray spacing (a texel) of the shadow's ends,
/// where the light passes' pixel grid decides.
fn assert_a_shelf_s_shadow(
    scene: &Scene,
    (bundles, exact): (&BakeOutput, &BakeOutput),
    name: &str,
    keep: impl Fn(Vec3) -> bool,
    shelf_end: f32,
    lit: impl Fn(Vec3) -> f32,
    case: &str,
) {
    let l = lightmap_of(scene, bundles, name);
    let texels: Vec<(f32, f32, f32)> = texels_of(bundles, l)
        .iter()
        .zip(texels_of(exact, l))
        .filter(|(b, _)| keep(b.1) && (b.1.z.abs() - shelf_end).abs() > 0.13)
        .map(|(b, e)| (b.1.z, b.2.x / lit(b.1), e.2.x / lit(b.1)))
        .collect();
    let (shadow, beside): (Vec<(f32, f32, f32)>, Vec<_>) = texels.into_iter().partition(|t| t.0.abs() < shelf_end);
    println!("{case}: (z, bundles, texel-major) over the lit E, under the shelf {shadow:.3?}, beside it {beside:.3?}");
    assert!(shadow.len() >= 8 && beside.len() >= 2, "{case}");
    assert!(shadow.iter().all(|t| t.2 < 0.05 && t.1 < 0.1), "{case}: {shadow:?}");
    assert!(beside.iter().all(|t| t.2 > 0.98 && (t.1 - t.2).abs() < 0.05), "{case}: {beside:?}");
}

/// A floor's samples on the crease at a wall's foot, under a shelf 1 cm
/// over the floor that runs out 15 cm from the wall, the sun in front of
/// the wall 70° over the floor. The floor's chart ends at the wall a
/// tenth of a texel into its last column, whose texels take the chart's
/// point nearest their centres, on the crease. On the wall's plane itself
/// the edge clearance's rays met nothing and half the light passes'
/// crossings lay behind the wall: away from the shelf those texels read
/// 0.37 to 0.75 of the lit E where the texel-major baker reads it all
/// (`FALLBACK_INSET` in src/bake/texels.rs). With the crease measured, the
/// shelf over it is a first fragment as low as the lit neighbour of a
/// bevel (`meets_a_neighbour_first`), and the shadowed texels under it read
/// 0.75 to 0.94 of the lit E, until the rule was kept to samples beside a
/// surface bent 45° or less (`smooth_bend_steps` in
/// src/bake/edge_clearance.rs).
#[test]
fn a_high_sun_lights_a_floor_at_a_wall_s_foot_and_keeps_the_shadow_of_a_low_shelf_there() {
    let shelf_end = 0.7;
    let mut meshes = floor_chart_ending_at_a_wall(0.945);
    meshes.extend(
        solid_box(
            "shelf",
            Vec3::new(0.85, 0.01, -shelf_end),
            Vec3::new(1.003, 0.02, shelf_end),
            MaterialSpec::diffuse(0.5),
        )
        .into_iter()
        .map(MeshSpec::without_lightmap),
    );
    let name = "sun_shelf_at_a_wall_s_foot";
    let scene = Scene::load(&write_gltf(&test_dir(name), name, &meshes), 1).unwrap();
    let travel = Vec3::new(0.3, -1.0, 0.2).normalize();
    let e0 = 1000.0;
    let lit = e0 * -travel.y;
    for scale in [1, 3] {
        let (bundles, exact) = sun_bakes(&scene, travel, e0, scale);
        // The column on the crease.
        let case = format!("the crease's texels, scale {scale}");
        assert_a_shelf_s_shadow(&scene, (&bundles, &exact), "floor", |p| p.x > 0.99, shelf_end, |_| lit, &case);
    }
}

/// How far [`shelf_over_a_bevel`]'s shelf runs along the wall each way.
const SHELF_END: f32 = 0.7;

/// [`bevel_at_a_wall_with`] a shelf 1 cm thick `gap` over the bevel's top,
/// running 10 cm out from the wall to ±[`SHELF_END`] along it.
fn shelf_over_a_bevel(name: &str, angle: f32, gap: f32, lights: &[LightSpec]) -> Scene {
    let top = BEVEL_DEPTH * angle.to_radians().tan();
    let shelf = solid_box(
        "shelf",
        Vec3::new(0.9, top + gap, -SHELF_END),
        Vec3::new(1.003, top + gap + 0.01, SHELF_END),
        MaterialSpec::diffuse(0.5),
    )
    .into_iter()
    .map(MeshSpec::without_lightmap)
    .collect();
    bevel_at_a_wall_with(&format!("{name}_{gap}"), angle, lights, shelf)
}

/// The other side of `meets_a_neighbour_first` on a bevel: a shelf 1 cm
/// thick over [`bevel_at_a_wall`]'s strip, 4 mm and 1 cm over its top,
/// running 10 cm out from the wall over 1.4 m of it, under the suns of
/// the bevel test. From a sample on the bevel the shelf's top is as low a
/// first fragment as the lit floor or wall beside it wherever the ray's
/// crossing lies a few centimetres aside, so the bevel's texels under the
/// shelf, in its shadow for the texel-major baker, read 0.75 to 1 of the
/// lit E at the directions' resolution and up to 0.56 at three times it
/// (the 45° bevel). The edge clearance now probes the directions over
/// such a sample, and the rule serves no light whose nearest probes met
/// something (`overhangs` in src/bake/edge_clearance.rs).
#[test]
fn a_sun_keeps_the_shadow_of_a_shelf_low_over_a_bevel() {
    for (angle, travel) in BEVEL_SUNS {
        let travel = travel.normalize();
        for gap in [0.004, 0.01] {
            let scene = shelf_over_a_bevel("sun_shelf_over_a_bevel", angle, gap, &[]);
            let e0 = 1000.0;
            let lit = e0 * -travel.dot(bevel_normal(angle));
            for scale in [1, 3] {
                let (bundles, exact) = sun_bakes(&scene, travel, e0, scale);
                let case = format!("{angle}° bevel, the shelf {gap} m over it, scale {scale}");
                assert_a_shelf_s_shadow(&scene, (&bundles, &exact), "bevel", |_| true, SHELF_END, |_| lit, &case);
            }
        }
    }
}

/// [`shelf_over_a_bevel`] under the point light of the point-light bevel
/// test, 2.5 m out along the bevel's normal, 68° or more over it. A point
/// face's test left out fragments nearer the sample's plane, along the
/// ray, than half the crossing's offset from the sample, and on a bevel
/// narrower than a ray every crossing lies a few centimetres aside: at the
/// directions' resolution the bevel's texels under the shelf read 0.25 to
/// 1 of the lit E (45°, the shelf 4 mm over it), 0.25 to 0.75 (1 cm), and
/// up to 0.25 over the 30° bevel, where the texel-major baker reads 0. The
/// margin now follows how steeply the sample's plane runs along the ray
/// (`point_face_sample` in glsl/gather.comp).
#[test]
fn a_point_light_keeps_the_shadow_of_a_shelf_low_over_a_bevel() {
    for angle in [45f32, 30.0] {
        let normal = bevel_normal(angle);
        let (candela, position) = (100.0, Vec3::X + 2.5 * normal);
        // E = I cos θ / d² of an unshadowed point on the bevel.
        let lit = |p: Vec3| {
            let to_light = position - p;
            candela * to_light.normalize().dot(normal) / to_light.length_squared()
        };
        for gap in [0.004, 0.01] {
            let scene = shelf_over_a_bevel("point_shelf_over_a_bevel", angle, gap, &[point_light(candela, position)]);
            for scale in [1, 3] {
                let (bundles, exact) = point_light_bakes(&scene, scale);
                let case = format!("{angle}° bevel, the shelf {gap} m over it, scale {scale}");
                assert_a_shelf_s_shadow(&scene, (&bundles, &exact), "bevel", |_| true, SHELF_END, lit, &case);
            }
        }
    }
}
