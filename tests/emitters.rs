//! Small emitters sampled as lights: the bundled Cornell box's lamp, which
//! subtends about 1% of the hemisphere, lights the room as a 2048-ray
//! texel-major bake does that meets it only by its hemisphere rays.

mod common;

use std::path::PathBuf;

use bundlebake::bake::texels::{LayoutSettings, ReceiverKind};
use bundlebake::bake::{Backend, BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;

fn cornell() -> Scene {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell-box/cornellBox-2.80-Eevee-gltf.gltf");
    Scene::load(&path, 1).unwrap()
}

/// The lamp's direct light alone: no bounce, so the one pass over the
/// radiance cache carries only emission the bundles still hold.
/// The lamp's direct light: every surface Lambertian (the lamp's light
/// reflected by Suzanne's metal has its own tests, in tests/glossy.rs).
fn lamp_settings(backend: Backend) -> BakeSettings {
    BakeSettings {
        backend,
        glossy: bundlebake::bake::glossy::GlossyMode::Off,
        bundle_resolution: None,
        layout: LayoutSettings { texels_per_meter: 16.0, ..LayoutSettings::default() },
        ..test_settings()
    }
}

/// Per lightmap, over the texels valid in both: (mean of `output`, mean of
/// `reference`, standard error of the mean difference).
fn lightmap_means(output: &BakeOutput, reference: &BakeOutput) -> Vec<(f64, f64, f64)> {
    let mut per_map = vec![Vec::new(); output.texels.lightmaps.len()];
    for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap, .. } = *kind {
            if !output.resolved.invalid[r] && !reference.resolved.invalid[r] {
                let (a, b) = (output.resolved.irradiance[r], reference.resolved.irradiance[r]);
                per_map[lightmap as usize].push((f64::from(a.element_sum() / 3.0), f64::from(b.element_sum() / 3.0)));
            }
        }
    }
    per_map
        .iter()
        .map(|pairs| {
            let n = pairs.len() as f64;
            let mean = |f: &dyn Fn(&(f64, f64)) -> f64| pairs.iter().map(f).sum::<f64>() / n;
            let (a, b) = (mean(&|p| p.0), mean(&|p| p.1));
            let d = a - b;
            let variance = pairs.iter().map(|p| (p.0 - p.1 - d).powi(2)).sum::<f64>() / (n - 1.0);
            (a, b, (variance / n).sqrt())
        })
        .collect()
}

#[test]
fn cornell_lamp_matches_a_2048_ray_texel_major_bake_on_both_backends() {
    let scene = cornell();
    let reference =
        bake_checked(&scene, &BakeSettings { directions: 2048, emitter_samples: 0, ..lamp_settings(Backend::Cpu) });
    assert!(reference.stats.emitters.iter().all(|e| e.samples == 0));
    for backend in [Backend::Vulkan, Backend::Cpu] {
        let output = bake_checked(&scene, &lamp_settings(backend));
        let lamp = &output.stats.emitters[0];
        assert_eq!(lamp.node, "lamp.000");
        assert!(lamp.samples > 0, "the lamp is sampled: {lamp:?}");
        for ((mean, reference_mean, error), lightmap) in
            lightmap_means(&output, &reference).into_iter().zip(&output.texels.lightmaps)
        {
            let node = &scene.instances[lightmap.instance].node_name;
            let ratio = mean / reference_mean;
            println!(
                "{backend:?} {node}: mean {mean:.5} against {reference_mean:.5} (ratio {ratio:.4}, reference noise {:.4})",
                error / reference_mean
            );
            // 1%, plus three standard errors of the reference's own noise
            // (it meets the lamp with about 1% of its rays).
            assert!(
                (mean - reference_mean).abs() <= 0.01 * reference_mean + 3.0 * error,
                "{backend:?} {node}: {mean} against {reference_mean} ± {error}"
            );
        }
    }
}
