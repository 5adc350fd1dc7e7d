//! The GPU bake against an independent CPU estimator (texel-major ray
//! casting against the scene's triangles, written here in the test), and
//! bake reproducibility.

mod common;

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;
use rand::{Rng, SeedableRng};

struct Triangle {
    p: [Vec3; 3],
    normal: Vec3,
    emission: Vec3,
    two_sided: bool,
}

fn triangles(scene: &Scene) -> Vec<Triangle> {
    let mut out = Vec::new();
    for instance in &scene.instances {
        for (t, tri) in instance.triangles.iter().enumerate() {
            let p = tri.map(|i| instance.positions[i as usize]);
            let material = &scene.materials[instance.triangle_materials[t] as usize];
            out.push(Triangle {
                p,
                normal: (p[1] - p[0]).cross(p[2] - p[0]).normalize(),
                emission: material.emission(&[glam::Vec2::ZERO, glam::Vec2::ZERO]),
                two_sided: material.double_sided,
            });
        }
    }
    out
}

/// Möller–Trumbore; the distance along the ray, if it hits.
fn intersect(t: &Triangle, origin: Vec3, dir: Vec3) -> Option<f32> {
    let e1 = t.p[1] - t.p[0];
    let e2 = t.p[2] - t.p[0];
    let pv = dir.cross(e2);
    let det = e1.dot(pv);
    if det.abs() < 1e-12 {
        return None;
    }
    let tv = origin - t.p[0];
    let u = tv.dot(pv) / det;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = tv.cross(e1);
    let v = dir.dot(qv) / det;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let dist = e2.dot(qv) / det;
    (dist > 1e-4).then_some(dist)
}

/// Radiance along a ray with direct light only: emission of the first
/// surface met (nothing from the back of a one-sided one), or the sky.
fn trace(tris: &[Triangle], origin: Vec3, dir: Vec3, sky: Vec3) -> Vec3 {
    match first_hit(tris, origin, dir) {
        None => sky,
        Some((_, t)) if t.two_sided || t.normal.dot(dir) < 0.0 => t.emission,
        Some(_) => Vec3::ZERO,
    }
}

/// Cosine-weighted hemisphere direction around `n`.
fn cosine_direction(n: Vec3, rng: &mut rand_pcg::Pcg64) -> Vec3 {
    let (u1, u2): (f32, f32) = (rng.random(), rng.random());
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (t, b) = n.any_orthonormal_pair();
    (t * r * phi.cos() + b * r * phi.sin() + n * (1.0 - u1).max(0.0).sqrt()).normalize()
}

fn lit_scene(dir: &std::path::Path) -> Scene {
    let mut meshes = vec![
        MeshSpec::quad("floor", Vec3::new(-1.0, 0.0, 1.0), Vec3::X * 2.0, Vec3::Z * -2.0, MaterialSpec::diffuse(0.5)),
        MeshSpec::quad(
            "lamp",
            Vec3::new(0.2, 1.2, -0.6),
            Vec3::new(0.0, -0.3, 0.8),
            Vec3::new(0.7, 0.0, 0.0),
            MaterialSpec::emitter(0.0, 3.0),
        )
        .without_lightmap(),
    ];
    meshes.extend(
        solid_box("box_", Vec3::new(-0.6, 0.0, -0.3), Vec3::new(-0.1, 0.5, 0.4), MaterialSpec::diffuse(0.3))
            .into_iter()
            .map(MeshSpec::without_lightmap),
    );
    let path = write_gltf(dir, "lit", &meshes);
    Scene::load(&path, 1).unwrap()
}

#[test]
fn gpu_bake_agrees_with_cpu_texel_major_estimator() {
    let dir = test_dir("cpu_reference");
    let scene = lit_scene(&dir);
    let mut settings = test_settings();
    settings.directions = 1024;
    settings.sky = Vec3::new(0.2, 0.3, 0.5);
    let output = bake_checked(&scene, &settings);

    let tris = triangles(&scene);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(99);
    let rays_per_sample = 256;
    let floor = lightmap_of(&scene, &output, "floor");
    let receivers = &output.texels.receivers;
    let (mut gpu_sum, mut cpu_sum, mut n) = (Vec3::ZERO, Vec3::ZERO, 0);
    let mut squared_difference = 0f32;
    let mut squared_noise = 0f32;
    for (r, kind) in receivers.kinds.iter().enumerate() {
        let ReceiverKind::Texel { lightmap, .. } = *kind else { continue };
        if lightmap != floor || output.resolved.invalid[r] {
            continue;
        }
        let mut sum = Vec3::ZERO;
        let mut sum_sq = 0f32;
        for s in &receivers.samples[r * 4..r * 4 + 4] {
            let origin = Vec3::from_slice(&s.position[..3]);
            let normal = Vec3::from_slice(&s.shading_normal[..3]);
            for _ in 0..rays_per_sample {
                // E = π · mean radiance for cosine-weighted rays.
                let l = trace(&tris, origin, cosine_direction(normal, &mut rng), settings.sky) * std::f32::consts::PI;
                sum += l;
                sum_sq += l.x * l.x;
            }
        }
        let count = 4.0 * rays_per_sample as f32;
        let cpu = sum / count;
        let variance_of_mean = (sum_sq / count - cpu.x * cpu.x).max(0.0) / count;
        let gpu = output.resolved.irradiance[r];
        squared_difference += (gpu.x - cpu.x).powi(2);
        squared_noise += variance_of_mean;
        gpu_sum += gpu;
        cpu_sum += cpu;
        n += 1;
    }
    let (gpu_mean, cpu_mean) = (gpu_sum / n as f32, cpu_sum / n as f32);
    let mean_error = ((gpu_mean - cpu_mean) / cpu_mean).abs().max_element();
    let rms_difference = (squared_difference / n as f32).sqrt();
    let rms_cpu_noise = (squared_noise / n as f32).sqrt();
    println!(
        "floor, {n} texels: GPU mean {gpu_mean}, CPU mean {cpu_mean}, mean error {mean_error:.4}; \
         per-texel RMS difference {rms_difference:.4} vs CPU noise {rms_cpu_noise:.4}"
    );
    assert!(mean_error < 0.01, "lightmap means differ by {mean_error}");
    // The CPU estimate's own noise dominates the per-texel difference; the
    // GPU's error (stratified directions, bundle discretisation) adds less.
    assert!(rms_difference < 2.0 * rms_cpu_noise, "per-texel RMS {rms_difference} vs noise {rms_cpu_noise}");
}

#[test]
fn same_scene_and_seed_give_bit_identical_lightmaps() {
    let dir = test_dir("reproducible");
    let scene = lit_scene(&dir);
    let mut settings = test_settings();
    settings.directions = 128;
    settings.bounces = Some(1);
    settings.sky = Vec3::splat(0.5);
    let first = bake_checked(&scene, &settings);
    let second = bake_checked(&scene, &settings);
    let bits = |o: &bundlebake::bake::BakeOutput| -> Vec<u32> {
        o.lightmaps.iter().flatten().flat_map(|v| v.to_array().map(f32::to_bits)).collect()
    };
    assert_eq!(bits(&first), bits(&second), "two bakes with seed {} differ", settings.seed);
    settings.seed = 2;
    let other = bake_checked(&scene, &settings);
    assert_ne!(bits(&first), bits(&other), "a different seed should draw different directions");
}

/// A closed room whose only opening is a window in the ceiling.
fn room_with_skylight(dir: &std::path::Path, albedo: f32) -> Scene {
    let m = MaterialSpec::diffuse(albedo);
    let (lo, hi) = (Vec3::new(-2.0, 0.0, -2.0), Vec3::new(2.0, 3.0, 2.0));
    let mut meshes: Vec<MeshSpec> =
        closed_box("room_", lo, hi, m).into_iter().filter(|w| w.name != "room_ceiling").collect();
    let y = Vec3::Y * 3.0;
    // The ceiling around a 1 m window, facing down (u × v = −Y).
    for (name, x0, x1, z0, z1) in [
        ("ceiling_a", -2.0, 2.0, -2.0, -0.5),
        ("ceiling_b", -2.0, 2.0, 0.5, 2.0),
        ("ceiling_c", -2.0, -0.5, -0.5, 0.5),
        ("ceiling_d", 0.5, 2.0, -0.5, 0.5),
    ] {
        meshes.push(MeshSpec::quad(name, y + Vec3::new(x0, 0.0, z0), Vec3::X * (x1 - x0), Vec3::Z * (z1 - z0), m));
    }
    Scene::load(&write_gltf(dir, "room", &meshes), 1).unwrap()
}

/// The first surface a ray meets.
fn first_hit(tris: &[Triangle], origin: Vec3, dir: Vec3) -> Option<(f32, &Triangle)> {
    tris.iter().filter_map(|t| intersect(t, origin, dir).map(|d| (d, t))).min_by(|a, b| a.0.total_cmp(&b.0))
}

/// Sun irradiance at a surface point: E0·cos where the sun is unoccluded.
fn sun_irradiance(tris: &[Triangle], p: Vec3, n: Vec3, toward_sun: Vec3, e0: f32) -> f32 {
    let cos = n.dot(toward_sun);
    if cos <= 0.0 || first_hit(tris, p, toward_sun).is_some() {
        return 0.0;
    }
    e0 * cos
}

/// A room lit by a uniform sky and a sun, every wall of one albedo.
struct Lighting {
    sky: f32,
    albedo: f32,
    toward_sun: Vec3,
    e0: f32,
}

/// Everything but direct sun at `p`: sky seen directly plus up to
/// `bounces` diffuse bounces of sun and sky light (one path).
fn indirect_irradiance(
    tris: &[Triangle],
    p: Vec3,
    n: Vec3,
    bounces: u32,
    light: &Lighting,
    rng: &mut rand_pcg::Pcg64,
) -> f32 {
    let dir = cosine_direction(n, rng);
    let radiance = match first_hit(tris, p, dir) {
        None => light.sky,
        Some((_, t)) if t.normal.dot(dir) >= 0.0 => 0.0,
        Some(_) if bounces == 0 => 0.0,
        Some((d, t)) => {
            let y = p + dir * d;
            let e = sun_irradiance(tris, y, t.normal, light.toward_sun, light.e0)
                + indirect_irradiance(tris, y, t.normal, bounces - 1, light, rng);
            light.albedo / std::f32::consts::PI * e
        }
    };
    std::f32::consts::PI * radiance
}

#[test]
fn skylit_room_indirect_light_agrees_with_a_cpu_path_tracer() {
    let dir = test_dir("skylit_room");
    let albedo = 0.6;
    let scene = room_with_skylight(&dir, albedo);
    let (e0, sky) = (100.0f32, 0.5f32);
    let travel = Vec3::new(0.3, -1.0, 0.2).normalize();
    let mut settings = test_settings();
    settings.directions = 512;
    settings.bounces = Some(3);
    settings.sky = Vec3::splat(sky);
    settings.split_direct = true;
    settings.suns = vec![bundlebake::scene::PunctualLight {
        name: "sun".into(),
        kind: bundlebake::scene::LightKind::Directional,
        intensity: Vec3::splat(e0),
        range: None,
        position: Vec3::ZERO,
        direction: travel,
    }];
    let output = bake_checked(&scene, &settings);
    let floor = lightmap_of(&scene, &output, "room_floor") as usize;
    let (direct, rest) = output.direct_lightmaps.as_ref().unwrap();
    let gpu_indirect = rest[floor].iter().map(|e| e.x).sum::<f32>() / rest[floor].len() as f32;
    let gpu_direct = direct[floor].iter().map(|e| e.x).sum::<f32>() / direct[floor].len() as f32;

    let tris = triangles(&scene);
    let lighting = Lighting { sky, albedo, toward_sun: -travel, e0 };
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let receivers = &output.texels.receivers;
    let (mut sum, mut sun_sum, mut n) = (0f64, 0f64, 0);
    for (r, kind) in receivers.kinds.iter().enumerate() {
        let ReceiverKind::Texel { lightmap, .. } = *kind else { continue };
        if lightmap as usize != floor {
            continue;
        }
        for s in &receivers.samples[r * 4..r * 4 + 4] {
            let p = Vec3::from_slice(&s.position[..3]);
            let normal = Vec3::from_slice(&s.shading_normal[..3]);
            sun_sum += f64::from(sun_irradiance(&tris, p, normal, -travel, e0)) / 4.0;
            for _ in 0..64 {
                sum += f64::from(indirect_irradiance(
                    &tris,
                    p,
                    normal,
                    settings.bounces.unwrap_or(0),
                    &lighting,
                    &mut rng,
                )) / 256.0;
            }
        }
        n += 1;
    }
    let cpu_indirect = (sum / n as f64) as f32;
    let cpu_direct = (sun_sum / n as f64) as f32;
    let error = (gpu_indirect - cpu_indirect).abs() / cpu_indirect;
    println!(
        "skylit room floor: indirect GPU {gpu_indirect:.4} vs CPU {cpu_indirect:.4} (error {error:.4}); direct sun GPU {gpu_direct:.3} vs CPU {cpu_direct:.3}"
    );
    assert!((gpu_direct - cpu_direct).abs() < 0.03 * cpu_direct);
    assert!(error < 0.03);
}
