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
