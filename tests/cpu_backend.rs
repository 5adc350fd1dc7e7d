//! The two backends agree on the Cornell box within their noise (the
//! analytic scenes run on both in `analytic.rs`).

mod common;

use std::path::PathBuf;

use bundlebake::bake::texels::LayoutSettings;
use bundlebake::bake::{Backend, BakeSettings};
use bundlebake::scene::Scene;
use common::*;

#[test]
fn cpu_and_gpu_agree_on_the_cornell_box() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell-box/cornellBox-2.80-Eevee-gltf.gltf");
    let scene = Scene::load(&path, 1).unwrap();
    let mut settings = test_settings();
    settings.directions = 512;
    settings.bounces = Some(1);
    settings.bundle_resolution = Some(384);
    settings.layout = LayoutSettings { texels_per_meter: 8.0, ..LayoutSettings::default() };
    let gpu = bake_checked(&scene, &settings);
    let cpu = bake_checked(&scene, &BakeSettings { backend: Backend::Cpu, ..settings.clone() });
    for l in 0..gpu.texels.lightmaps.len() as u32 {
        let (g, c) = (mean_texel_irradiance(&gpu, l), mean_texel_irradiance(&cpu, l));
        let name = &scene.instances[gpu.texels.lightmaps[l as usize].instance].node_name;
        let difference = (g - c).length() / c.length();
        println!("{name}: GPU {g} CPU {c} relative difference {difference:.4}");
        assert!(difference < 0.05, "{name}: GPU and CPU means differ by {difference}");
    }
}

#[test]
fn a_sun_in_an_axis_plane_casts_the_same_shadow_on_both_backends() {
    // A black box on a black floor under a sun from +x at 26.6° above the
    // horizon: its direction has a zero z component, which the texel-major
    // baker's rays once carried as −0 and passed through every surface.
    use bundlebake::bake::texels::{ReceiverKind, SAMPLES_PER_TEXEL};
    use glam::Vec3;
    let dir = test_dir("axis_plane_sun");
    let mut meshes = vec![MeshSpec::quad(
        "floor",
        Vec3::new(-2.0, 0.0, -2.0),
        Vec3::Z * 4.0,
        Vec3::X * 4.0,
        MaterialSpec::diffuse(0.0),
    )];
    meshes.extend(solid_box(
        "box_",
        Vec3::new(-0.53, 0.0, -0.51),
        Vec3::new(0.57, 1.0, 0.59),
        MaterialSpec::diffuse(0.0),
    ));
    let scene = Scene::load(&write_gltf(&dir, "box_on_floor", &meshes), 1).unwrap();
    let direction = Vec3::new(-1.0, -0.5, 0.0);
    let settings = BakeSettings {
        suns: vec![sun(direction, 1000.0)],
        directions: 16,
        layout: fixed_layout(32),
        ..test_settings()
    };
    let lit = 1000.0 * 0.5 / 1.25f32.sqrt();
    for backend in [Backend::Vulkan, Backend::Cpu] {
        let output = bake_checked(&scene, &BakeSettings { backend, ..settings.clone() });
        let floor = lightmap_of(&scene, &output, "floor");
        let (mut shadowed, mut sunny) = (Vec::new(), Vec::new());
        for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
            let ReceiverKind::Texel { lightmap, .. } = *kind else { continue };
            if lightmap != floor || output.resolved.invalid[r] {
                continue;
            }
            let samples = &output.texels.receivers.samples[r * SAMPLES_PER_TEXEL..(r + 1) * SAMPLES_PER_TEXEL];
            let c = samples.iter().map(|s| Vec3::from_slice(&s.position[..3])).sum::<Vec3>() / 4.0;
            // Well inside the shadow (west of the box, up to 1.5 m) or
            // well in the sun (east of it).
            if c.z.abs() < 0.3 && c.x < -0.7 && c.x > -1.9 {
                shadowed.push(output.resolved.irradiance[r].x);
            } else if c.z.abs() < 0.3 && c.x > 0.7 {
                sunny.push(output.resolved.irradiance[r].x);
            }
        }
        let brightest = shadowed.iter().copied().fold(0.0, f32::max);
        let worst_sun = sunny.iter().map(|e| (e / lit - 1.0).abs()).fold(0.0, f32::max);
        println!(
            "{backend:?}: {} shadowed texels, the brightest {brightest}; {} in the sun, within {worst_sun:.2e}",
            shadowed.len(),
            sunny.len()
        );
        assert!(shadowed.len() > 20 && sunny.len() > 20);
        assert_eq!(brightest, 0.0, "{backend:?}: light through the box");
        assert!(worst_sun < 1e-4, "{backend:?}: {worst_sun}");
    }
}
