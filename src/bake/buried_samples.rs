//! Stage "lift buried samples": texel samples that lie inside other
//! geometry are moved out of it, where it is near.
//!
//! Real assets interpenetrate: Sponza's floors run on under its columns
//! and walls, walls run through walls, props rest sunk in floors. A texel
//! sample under such a surface meets back faces along most of its rays.
//! Where all of a texel's footprint samples are buried the texel is
//! flagged invalid and filled from its neighbours ([`crate::bake::resolve`]);
//! where some are, it reads too dark: the dark seam along junctions that
//! Unity answers with its "backface tolerance" and Bakery with sample
//! adjustment. Here each texel sample casts [`TEST_RAYS`] rays over its
//! hemisphere, uniform in solid angle as the bundles' directions are; a
//! sample whose rays meet a back face first more often than
//! [`crate::bake::resolve::INVALID_BACK_FACE_FRACTION`] of the time is
//! buried. It then moves just past the nearest back face its rays (and
//! [`TANGENT_RAYS`] more along its tangent plane) met, if that lies within
//! [`MAX_LIFT`] texels, and stays there if it is clear at the new place.
//! A sample deeper inside takes the place of one of its texel's clear
//! samples, so that the texel reads the part of it that can be seen (its
//! value reaches the visible floor through bilinear filtering); a texel
//! with no clear sample keeps its samples and is invalid: that surface is
//! never seen.
//!
//! The sample keeps its normals, so it still gathers the hemisphere of its
//! own surface, from just in front of the surface that buried it.
//! Tessellated meshes are left as they are: the host's BVH holds their
//! base triangles, not the displaced surface their samples lie on.
//!
//! Before any of that, [`triangle_burial`] finds, by the same test at
//! [`TRIANGLE_POINTS`] points of each, the triangles that are buried whole
//! or in part, so that generated UVs give their buried parts few texels
//! ([`crate::scene::refine`], [`crate::scene::unwrap`]).

use glam::Vec3;
use serde::Serialize;

use crate::bake::emitters::EmitterSelection;
use crate::bake::resolve::INVALID_BACK_FACE_FRACTION;
use crate::bake::scene_bvh::{per_texel_sample, SceneBvh};
use crate::bake::texels::{rasterize_texels, LayoutSettings, ReceiverKind, TexelData, SAMPLES_PER_TEXEL};
use crate::gpu::interface::TexelSample;
use crate::scene::refine::Burial;
use crate::scene::Scene;

/// Rays over the hemisphere that decide whether a sample is buried.
pub const TEST_RAYS: usize = 16;

/// Rays along the tangent plane that look for a way out, besides the
/// hemisphere's.
pub const TANGENT_RAYS: usize = 8;

/// A sample moves at most this many texels.
pub const MAX_LIFT: f32 = 1.0;

/// How far past the back face a sample lands, in texels.
const LANDING: f32 = 0.25;

/// Ways out tried per buried sample, nearest first.
const TRIES: usize = 3;

/// Where a triangle is tested for [`buried_triangles`], barycentric: its
/// centre, and toward each corner and each edge's middle, inset so that
/// a point is not on an edge another surface meets.
pub const TRIANGLE_POINTS: [[f32; 3]; 7] = [
    [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
    [0.8, 0.1, 0.1],
    [0.1, 0.8, 0.1],
    [0.1, 0.1, 0.8],
    [0.45, 0.45, 0.1],
    [0.1, 0.45, 0.45],
    [0.45, 0.1, 0.45],
];

/// What the stage did.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct BuriedSampleCounts {
    /// Texel samples tested, found buried, moved out, and replaced by
    /// one of their texel's clear samples.
    pub samples: usize,
    pub buried: usize,
    pub lifted: usize,
    pub replaced: usize,
    /// Texels left with every sample buried.
    pub buried_texels: usize,
}

/// `TEST_RAYS` directions over the hemisphere about `n`, uniform in solid
/// angle (a spherical Fibonacci set: heights evenly spaced, turned by the
/// golden angle).
fn hemisphere_directions(n: Vec3) -> [Vec3; TEST_RAYS] {
    let (u, v) = n.any_orthonormal_pair();
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    std::array::from_fn(|i| {
        let z = (i as f32 + 0.5) / TEST_RAYS as f32;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let (sin, cos) = (golden * i as f32).sin_cos();
        (u * (r * cos) + v * (r * sin) + n * z).normalize()
    })
}

/// How many of the `directions` from `origin` meet a back face first, and
/// the back faces they met: (distance, direction).
fn back_faces(bvh: &SceneBvh<'_>, origin: Vec3, directions: &[Vec3], reach: f32) -> Vec<(f32, Vec3)> {
    directions
        .iter()
        .filter_map(|&d| {
            let hit = bvh.first_hit(origin, d, reach)?;
            (!bvh.meets_surface(hit.triangle, d)).then(|| ((hit.point - origin).length(), d))
        })
        .collect()
}

fn is_buried(back_face_count: usize) -> bool {
    back_face_count as f32 > INVALID_BACK_FACE_FRACTION * TEST_RAYS as f32
}

/// [`is_buried`] of the back faces met along `directions` from `origin`,
/// leaving as soon as the rays left cannot change the answer: a clear
/// sample (nearly every one) is decided by the first half of its rays.
fn meets_back_faces_mostly(bvh: &SceneBvh<'_>, origin: Vec3, directions: &[Vec3; TEST_RAYS], reach: f32) -> bool {
    let (mut back, mut other) = (0, 0);
    for &d in directions {
        let back_face = bvh.first_hit(origin, d, reach).is_some_and(|hit| !bvh.meets_surface(hit.triangle, d));
        if back_face {
            back += 1;
            if is_buried(back) {
                return true;
            }
        } else {
            other += 1;
            if !is_buried(TEST_RAYS - other) {
                return false;
            }
        }
    }
    is_buried(back)
}

/// Where a sample at `p` with geometric normal `n`, on texels of side
/// `texel` metres, should be; `None` where it is not buried, `Some(None)`
/// where it is and no way out was found.
fn way_out(bvh: &SceneBvh<'_>, p: Vec3, n: Vec3, texel: f32) -> Option<Option<Vec3>> {
    let origin = p + n * bvh.epsilon;
    let reach = 2.0 * bvh.texels.radius;
    let hemisphere = hemisphere_directions(n);
    if !meets_back_faces_mostly(bvh, origin, &hemisphere, reach) {
        return None;
    }
    let mut exits = back_faces(bvh, origin, &hemisphere, reach);
    let (u, v) = n.any_orthonormal_pair();
    let tangent: Vec<Vec3> = (0..TANGENT_RAYS)
        .map(|i| {
            let (sin, cos) = (std::f32::consts::TAU * i as f32 / TANGENT_RAYS as f32).sin_cos();
            u * cos + v * sin
        })
        .collect();
    exits.extend(back_faces(bvh, origin, &tangent, MAX_LIFT * texel));
    exits.retain(|(distance, _)| *distance <= MAX_LIFT * texel);
    exits.sort_by(|a, b| a.0.total_cmp(&b.0));
    let landing = (LANDING * texel).max(16.0 * bvh.epsilon);
    Some(
        exits
            .into_iter()
            .take(TRIES)
            .map(|(distance, d)| origin + d * (distance + landing))
            .find(|&q| !meets_back_faces_mostly(bvh, q + n * bvh.epsilon, &hemisphere, reach)),
    )
}

/// The scene's geometry for [`triangle_burial`]: instances without
/// lightmap UVs as vertex receivers, the others with the smallest
/// lightmaps.
pub fn burial_geometry(scene: &Scene) -> TexelData {
    let layout =
        LayoutSettings { texels_per_meter: 1.0, min_resolution: 1, max_resolution: 1, fixed_resolution: Some(1) };
    rasterize_texels(scene, &layout, &EmitterSelection::default())
}

/// Where each of `triangles` (world corners) of instance `instance` lies
/// against the other geometry, by the buried-sample test at its
/// [`TRIANGLE_POINTS`]; `None` for a tessellated instance (the BVH holds
/// its base triangles).
pub fn triangle_burial(bvh: &SceneBvh<'_>, instance: usize, triangles: &[[Vec3; 3]]) -> Option<Vec<Burial>> {
    use rayon::prelude::*;
    if bvh.texels.tessellator.tessellates(instance) {
        return None;
    }
    let reach = 2.0 * bvh.texels.radius;
    Some(
        triangles
            .par_iter()
            .map(|p| {
                let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
                if n == Vec3::ZERO {
                    return Burial::Clear;
                }
                let hemisphere = hemisphere_directions(n);
                let buried = TRIANGLE_POINTS
                    .iter()
                    .map(|b| {
                        let q = p[0] * b[0] + p[1] * b[1] + p[2] * b[2] + n * bvh.epsilon;
                        meets_back_faces_mostly(bvh, q, &hemisphere, reach)
                    })
                    .filter(|&b| b)
                    .count();
                match buried {
                    0 => Burial::Clear,
                    b if b == TRIANGLE_POINTS.len() => Burial::Whole,
                    _ => Burial::Partly,
                }
            })
            .collect(),
    )
}

/// Moves every buried texel sample of `texels` out where it can.
pub fn lift_buried_samples(texels: &mut TexelData) -> BuriedSampleCounts {
    let tessellated: Vec<bool> = texels.lightmaps.iter().map(|l| texels.tessellator.tessellates(l.instance)).collect();
    // The BVH holds a tessellated mesh's base triangles, not the displaced
    // surface its samples lie on.
    let moves: Vec<Option<Option<Vec3>>> = per_texel_sample(texels, |bvh, sample| {
        (!tessellated[sample.lightmap]).then(|| way_out(bvh, sample.position, sample.geometric_normal, sample.texel))?
    });
    let mut counts = BuriedSampleCounts {
        samples: texels.receivers.kinds.iter().filter(|k| matches!(k, ReceiverKind::Texel { .. })).count()
            * SAMPLES_PER_TEXEL,
        ..BuriedSampleCounts::default()
    };
    let receivers = &mut texels.receivers;
    for ((samples, moves), buried) in receivers
        .samples
        .chunks_exact_mut(SAMPLES_PER_TEXEL)
        .zip(moves.chunks_exact(SAMPLES_PER_TEXEL))
        .zip(&mut receivers.buried)
    {
        for (sample, moved) in samples.iter_mut().zip(moves) {
            let Some(way) = moved else { continue };
            counts.buried += 1;
            if let Some(q) = way {
                sample.position[..3].copy_from_slice(&q.to_array());
                counts.lifted += 1;
            }
        }
        let clear: Vec<TexelSample> =
            samples.iter().zip(moves).filter(|(_, m)| !matches!(m, Some(None))).map(|(s, _)| *s).collect();
        if clear.is_empty() {
            *buried = moves.iter().all(|m| matches!(m, Some(None)));
            continue;
        }
        let mut next = clear.iter().cycle();
        for (sample, moved) in samples.iter_mut().zip(moves) {
            if matches!(moved, Some(None)) {
                *sample = *next.next().expect("clear samples cycle");
                counts.replaced += 1;
            }
        }
    }
    counts.buried_texels = receivers.buried.iter().filter(|&&b| b).count();
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_test_directions_cover_the_hemisphere_evenly() {
        let n = Vec3::new(0.3, -0.5, 0.8).normalize();
        let directions = hemisphere_directions(n);
        assert!(directions.iter().all(|d| d.dot(n) > 0.0 && (d.length() - 1.0).abs() < 1e-5));
        // Uniform in solid angle: the mean cosine is 1/2.
        let mean_cos: f32 = directions.iter().map(|d| d.dot(n)).sum::<f32>() / TEST_RAYS as f32;
        assert!((mean_cos - 0.5).abs() < 1e-5, "{mean_cos}");
        // And balanced around the normal.
        let mean: Vec3 = directions.iter().sum::<Vec3>() / TEST_RAYS as f32;
        assert!((mean - n * 0.5).length() < 0.05, "{mean}");
    }
}
