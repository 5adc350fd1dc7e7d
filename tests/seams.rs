//! Seams: where a flat floor's two triangles lie in two charts, the
//! lightmap read along their shared edge must not depend on which side a
//! runtime samples.

mod common;

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::bake::{BakeOutput, BakeSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::{Vec2, Vec3};
use serde_json::json;

/// UV leg of each triangle's chart.
const LEG: f32 = 0.46;
/// Where the second chart lies: off the texel grid of the first.
const SECOND: Vec2 = Vec2::new(0.5 + 0.37 / 64.0, 0.5 + 0.21 / 64.0);

/// A 2 × 2 m floor of two triangles, each its own chart, under a point
/// light and a dim sky.
fn split_floor() -> Scene {
    let dir = test_dir("seams_floor");
    let [p0, p1, p2, p3] =
        [Vec3::new(-1.0, 0.0, -1.0), Vec3::new(-1.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(1.0, 0.0, -1.0)];
    let first = Vec2::splat(0.02);
    let chart = |origin: Vec2, corner: [f32; 2]| (origin + Vec2::from(corner) * LEG).to_array();
    let floor = MeshSpec {
        name: "floor".into(),
        positions: [p0, p1, p2, p0, p2, p3].map(|p| p.to_array()).to_vec(),
        normals: Some(vec![[0.0, 1.0, 0.0]; 6]),
        lightmap_uv: Some(vec![
            chart(first, [0.0, 0.0]),
            chart(first, [1.0, 0.0]),
            chart(first, [1.0, 1.0]),
            chart(SECOND, [0.0, 0.0]),
            chart(SECOND, [1.0, 1.0]),
            chart(SECOND, [0.0, 1.0]),
        ]),
        indices: vec![0, 1, 2, 3, 4, 5],
        material: MaterialSpec::diffuse(0.5),
    };
    let light = LightSpec {
        light: json!({"type": "point", "intensity": 4.0}),
        translation: Vec3::new(0.3, 0.8, 0.2),
        rotation: glam::Quat::IDENTITY,
    };
    Scene::load(&write_gltf_with_lights(&dir, "split_floor", &[floor], &[light]), 1).unwrap()
}

/// Bilinear read of lightmap `image` (`side`²) at `uv`, texel (x, y)
/// covering uv·side in [x, x+1) × [y, y+1).
fn bilinear(image: &[Vec3], side: u32, uv: Vec2) -> f32 {
    let c = uv * side as f32 - 0.5;
    let (x0, y0) = (c.x.floor(), c.y.floor());
    let (fx, fy) = (c.x - x0, c.y - y0);
    let at = |x: f32, y: f32| {
        let (x, y) = ((x as i64).clamp(0, side as i64 - 1), (y as i64).clamp(0, side as i64 - 1));
        image[(y * side as i64 + x) as usize].x
    };
    at(x0, y0) * (1.0 - fx) * (1.0 - fy)
        + at(x0 + 1.0, y0) * fx * (1.0 - fy)
        + at(x0, y0 + 1.0) * (1.0 - fx) * fy
        + at(x0 + 1.0, y0 + 1.0) * fx * fy
}

/// The mean difference between the two sides along the seam, and the mean
/// difference between horizontal neighbours of valid texels inside the
/// charts, both relative to the mean irradiance.
fn seam_and_neighbours(output: &BakeOutput, side: u32) -> (f32, f32) {
    let image = &output.lightmaps[0];
    let first = Vec2::splat(0.02);
    let n = 400;
    let (mut seam, mut level) = (0.0, 0.0);
    for i in 0..n {
        let t = (i as f32 + 0.5) / n as f32;
        let (a, b) = (first + Vec2::splat(t * LEG), SECOND + Vec2::splat(t * LEG));
        let (va, vb) = (bilinear(image, side, a), bilinear(image, side, b));
        seam += (va - vb).abs();
        level += 0.5 * (va + vb);
    }
    let mut valid = vec![false; (side * side) as usize];
    for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { x, y, .. } = *kind {
            valid[(y * side + x) as usize] = !output.resolved.invalid[r] && output.texels.receivers.coverage[r] == 1.0;
        }
    }
    let (mut neighbours, mut pairs, mut sum) = (0.0, 0, 0.0);
    for i in 0..(side * side - 1) as usize {
        if valid[i] && valid[i + 1] && (i + 1) % side as usize != 0 {
            neighbours += (image[i].x - image[i + 1].x).abs();
            sum += image[i].x;
            pairs += 1;
        }
    }
    (seam / level, (neighbours / pairs as f32) / (sum / pairs as f32))
}

#[test]
fn the_two_sides_of_a_seam_agree_better_than_neighbouring_texels() {
    let scene = split_floor();
    let settings = BakeSettings {
        directions: 256,
        bounces: Some(0),
        sky: Vec3::splat(0.2),
        layout: fixed_layout(64),
        ..test_settings()
    };
    let stitched = bake_checked(&scene, &settings);
    let unstitched = bake_checked(&scene, &BakeSettings { stitch_seams: false, ..settings.clone() });
    let report = stitched.stats.seams.expect("the stage ran");
    println!("{report:?}");
    assert_eq!(report.edges, 1, "the diagonal is the floor's one seam");

    let (seam, neighbours) = seam_and_neighbours(&stitched, 64);
    let (seam_before, neighbours_before) = seam_and_neighbours(&unstitched, 64);
    println!(
        "seam difference {:.3}% (unstitched {:.3}%), neighbouring texels {:.3}% ({:.3}%)",
        100.0 * seam,
        100.0 * seam_before,
        100.0 * neighbours,
        100.0 * neighbours_before
    );
    assert!(seam < 0.25 * neighbours, "seam {seam} against neighbours {neighbours}");
    assert!(seam < 0.25 * seam_before, "stitching changed little: {seam_before} -> {seam}");
    // The texels away from the seam keep their values, so the floor's
    // mean stays.
    let mean = |o: &BakeOutput| mean_texel_irradiance(o, 0).x;
    assert!((mean(&stitched) / mean(&unstitched) - 1.0).abs() < 0.002, "{} vs {}", mean(&stitched), mean(&unstitched));
}
