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
