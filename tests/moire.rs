//! No moiré: the bundle grid's aliasing with the geometry must average out
//! over the directions into noise, not add up into structure.
//!
//! The scene: a 2 × 2 m floor at 64 texels per metre under a grating of
//! black two-sided 6 cm slats every 20 cm, 30 cm above it, in a uniform
//! sky of radiance 1 (E ≈ 2.6 on the floor); 512 directions, one bundle
//! ray per texel (half the density `auto` aims at: the coarser the grid,
//! the stronger its aliasing).
//!
//! The statistic: the error image e, the bake minus a reference, in the
//! floor's interior; the variance of its means over 8 × 8 texel blocks
//! times 64, over the variance of e. That is the power e has at spatial
//! frequencies below 1/8 of the texel rate relative to its total, in units
//! of white noise's: white noise of any RMS gives 1 (its block means have
//! 1/64 of its variance); error that varies smoothly, or in lines or
//! bands (moiré), gives more. Over three seeds the 3 × 15² blocks pin a
//! white error's ratio to 1 ± 0.055.
//!
//! The reference is the same directions traced at a quarter of the ray
//! spacing (bundle-major with 16 rays per texel), so that e is the grid's
//! error alone. Against an independent texel-major reference e also holds
//! the error of the 512 directions themselves, which every texel shares
//! by construction (each direction casts one sharp shadow of every slat:
//! their sum prints the slats' period; measured against 2 048 texel-major
//! rays per texel: 3.4 for jittered grids, 4.0 for fixed ones, 3.5 for the
//! fine reference itself); only more directions lower it.

mod common;

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::bake::{BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;

const SIDE: u32 = 128;
const BLOCK: u32 = 8;
/// Texels left out along the floor's border (its junction-free edge).
const MARGIN: u32 = 4;

/// The floor's irradiance, row-major, SIDE × SIDE.
fn floor_image(scene: &Scene, output: &BakeOutput) -> Vec<f32> {
    let floor = lightmap_of(scene, output, "floor");
    let mut image = vec![f32::NAN; (SIDE * SIDE) as usize];
    for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap, x, y } = *kind {
            if lightmap == floor && !output.resolved.invalid[r] {
                image[(y * SIDE + x) as usize] = output.resolved.irradiance[r].x;
            }
        }
    }
    image
}

/// The interior's error values and their BLOCK × BLOCK means.
fn blocks(error: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let count = (SIDE - 2 * MARGIN) / BLOCK;
    let (mut values, mut means) = (Vec::new(), Vec::new());
    for by in 0..count {
        for bx in 0..count {
            let mut sum = 0.0;
            for y in 0..BLOCK {
                for x in 0..BLOCK {
                    let e = error[((MARGIN + by * BLOCK + y) * SIDE + MARGIN + bx * BLOCK + x) as usize];
                    assert!(e.is_finite(), "an invalid floor texel");
                    sum += e;
                    values.push(e);
                }
            }
            means.push(sum / (BLOCK * BLOCK) as f32);
        }
    }
    (values, means)
}

fn variance(v: &[f32]) -> f32 {
    let mean = v.iter().sum::<f32>() / v.len() as f32;
    v.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / v.len() as f32
}

/// BLOCK² × the variance of the block means over the variance of the
/// values, pooled over several error images.
fn low_frequency_power(errors: &[Vec<f32>]) -> f32 {
    let (mut block_variance, mut total) = (0.0, 0.0);
    for error in errors {
        let (values, means) = blocks(error);
        block_variance += variance(&means);
        total += variance(&values);
    }
    block_variance * (BLOCK * BLOCK) as f32 / total
}

fn grating_scene() -> Scene {
    let mut meshes = vec![MeshSpec::quad(
        "floor",
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::Z * 2.0,
        Vec3::X * 2.0,
        MaterialSpec::diffuse(0.5),
    )];
    for i in 0..13 {
        let corner = Vec3::new(-1.2 + i as f32 * 0.2, 0.3, -1.2);
        let slat = MeshSpec::quad(
            &format!("slat{i}"),
            corner,
            Vec3::Z * 2.4,
            Vec3::X * 0.06,
            MaterialSpec::diffuse(0.0).two_sided(),
        );
        meshes.push(slat.without_lightmap());
    }
    Scene::load(&write_gltf(&test_dir("moire"), "grating", &meshes), 1).unwrap()
}

/// Writes `error` as a grey PNG (mid grey 0, ±`scale` black and white).
fn save_error(error: &[f32], scale: f32, path: &std::path::Path) {
    let pixels: Vec<u8> = error.iter().map(|e| (127.5 + 127.5 * e / scale).clamp(0.0, 255.0) as u8).collect();
    let image = image::GrayImage::from_raw(SIDE, SIDE, pixels).unwrap();
    image.save(path).unwrap();
}

#[test]
fn jittered_bundle_grids_leave_no_spatial_structure_in_the_error() {
    let scene = grating_scene();
    let texel = 2.0 / SIDE as f32;
    let settings = BakeSettings {
        directions: 512,
        bounces: Some(0),
        sky: Vec3::ONE,
        bundle_resolution: None,
        ray_spacing: Some(texel),
        layout: fixed_layout(SIDE),
        ..test_settings()
    };
    let (mut jittered, mut fixed) = (Vec::new(), Vec::new());
    for seed in 1..=3 {
        let at = |s: BakeSettings| floor_image(&scene, &bake_checked(&scene, &BakeSettings { seed, ..s }));
        let reference = at(BakeSettings { ray_spacing: Some(texel / 4.0), ..settings.clone() });
        let error = |image: Vec<f32>| image.iter().zip(&reference).map(|(a, b)| a - b).collect::<Vec<f32>>();
        jittered.push(error(at(settings.clone())));
        fixed.push(error(at(BakeSettings { jittered_grids: false, ..settings.clone() })));
    }
    let rms = |errors: &[Vec<f32>]| (errors.iter().map(|e| variance(&blocks(e).0)).sum::<f32>() / 3.0).sqrt();
    let (power, fixed_power) = (low_frequency_power(&jittered), low_frequency_power(&fixed));
    println!(
        "grid error, 1 ray per texel: jittered grids RMS {:.4}, low-frequency power {power:.2} × white noise's; \
         fixed grids RMS {:.4}, {fixed_power:.2} ×",
        rms(&jittered),
        rms(&fixed)
    );
    let pictures = test_dir("moire_errors");
    save_error(&jittered[0], 0.15, &pictures.join("jittered-grids.png"));
    save_error(&fixed[0], 0.15, &pictures.join("fixed-grids.png"));
    // Measured: 1.08 (RMS 0.034); fixed grids 1.63, their aliasing lines
    // along the slats.
    assert!(power < 1.2, "the jittered grids' error has structure: {power:.2} × white noise's low-frequency power");
    assert!(fixed_power > 1.3, "fixed grids no longer show moiré here ({fixed_power:.2}): the test lost its power");
}
