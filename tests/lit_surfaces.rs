//! Lit surfaces sampled as lights (src/bake/bounce_lights.rs): a closed
//! room whose ceiling a point light 5 cm below it lights in one bright
//! spot, which reflects two fifths of the room's light. Left to the
//! direction bundles, that spot is a small emitter for the rest of the
//! room: each direction meets it from a band of receivers at once, and
//! the room's light comes out noisy and streaked.

mod common;

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::bake::{Backend, BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;

const SURFACES: [&str; 5] = ["floor", "wall_x0", "wall_x1", "wall_z0", "wall_z1"];

fn settings(backend: Backend, directions: u32, bounce_light_samples: u32) -> BakeSettings {
    BakeSettings {
        backend,
        directions,
        bounces: None,
        bounce_light_samples,
        bundle_resolution: None,
        layout: fixed_layout(32),
        ..test_settings()
    }
}

/// Per surface of [`SURFACES`], its texels' irradiance (the mean of R, G
/// and B), by receiver.
fn surfaces(scene: &Scene, output: &BakeOutput) -> Vec<Vec<(usize, f32)>> {
    SURFACES
        .iter()
        .map(|name| {
            let lightmap = lightmap_of(scene, output, name);
            output
                .texels
                .receivers
                .kinds
                .iter()
                .enumerate()
                .filter(|(r, k)| {
                    matches!(k, ReceiverKind::Texel { lightmap: l, .. } if *l == lightmap)
                        && !output.resolved.invalid[*r]
                })
                .map(|(r, _)| (r, output.resolved.irradiance[r].element_sum() / 3.0))
                .collect()
        })
        .collect()
}

fn mean(texels: &[(usize, f32)]) -> f32 {
    texels.iter().map(|t| t.1).sum::<f32>() / texels.len() as f32
}

/// The relative RMS difference of two bakes over the surfaces' texels.
fn relative_difference(a: &[Vec<(usize, f32)>], b: &[Vec<(usize, f32)>]) -> f32 {
    let (mut squares, mut sum, mut n) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        for (p, q) in x.iter().zip(y) {
            assert_eq!(p.0, q.0);
            squares += (p.1 - q.1).powi(2);
            sum += q.1;
            n += 1.0;
        }
    }
    (squares / n).sqrt() / (sum / n)
}

#[test]
fn a_hot_spot_sampled_as_lights_keeps_the_room_s_light_and_quiets_it() {
    let scene = hot_spot_room("lit_surfaces");
    let reference = surfaces(&scene, &bake_checked(&scene, &settings(Backend::Cpu, 2048, 0)));
    // The texel-major baker's converged bounces read 1–2% bright at 128
    // rays per texel in this room, with or without the sampling (its
    // ceiling too, which never sees the spot): 512 keep it within 0.5–1%.
    for (backend, directions) in [(Backend::Vulkan, 128), (Backend::Cpu, 512)] {
        let bake = |samples: u32, seed: u64| {
            let output = bake_checked(&scene, &BakeSettings { seed, ..settings(backend, directions, samples) });
            (surfaces(&scene, &output), output.stats.bounce.lit_surfaces.clone())
        };
        let ((sampled, lit), (sampled_2, _)) = (bake(64, 1), bake(64, 2));
        let ((bundled, unlit), (bundled_2, _)) = (bake(0, 1), bake(0, 2));
        println!("{backend:?}: {lit:?}");
        let lit = lit.expect("a bake with a light may sample lit surfaces");
        assert_eq!(lit.rule, "sampled: small and bright", "{lit:?}");
        assert!(lit.samples == 64 && lit.sampled_texels > 0 && lit.power_share > 0.1, "{lit:?}");
        assert!(unlit.is_none(), "--bounce-light-samples 0 samples none: {unlit:?}");
        for (k, name) in SURFACES.iter().enumerate() {
            let (with, without, truth) = (mean(&sampled[k]), mean(&bundled[k]), mean(&reference[k]));
            println!(
                "{backend:?} {name}: sampled {:.4}, bundles alone {:.4} of the texel-major bake's",
                with / truth,
                without / truth
            );
            assert!((with / truth - 1.0).abs() < 0.02, "{backend:?} {name}: {with} against {truth}");
        }
        // A seed pair's difference: √2 times one bake's noise.
        let noise = relative_difference(&sampled, &sampled_2) / 2f32.sqrt();
        let bundled_noise = relative_difference(&bundled, &bundled_2) / 2f32.sqrt();
        println!("{backend:?}: relative noise {noise:.4} sampled, {bundled_noise:.4} bundles alone");
        assert!(noise < 0.5 * bundled_noise, "{backend:?}: noise {noise} against {bundled_noise}");
    }
}
