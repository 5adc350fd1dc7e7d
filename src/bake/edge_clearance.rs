//! Stage "measure edge clearance": how far each texel sample's tangent
//! plane runs clear of other surfaces, so that no bundle ray starts beyond
//! a junction.
//!
//! A bundle ray starts where its pixel's line crosses the sample's tangent
//! plane (`tangent_plane_depth` in `glsl/projection.glsl`), up to about
//! half a ray spacing beside the sample, more at grazing angles. Near a
//! crease (a floor meeting a wall) that crossing can lie beyond the other
//! surface: the ray then starts outside the room and sees the sky. The
//! leak is what made a room's border texels read 2.3× bright at one ray
//! per texel. This stage casts rays from each sample along its tangent
//! plane, lifted off it by the BVH's epsilon, in [`DIRECTIONS`] directions,
//! and keeps the distance to the nearest surface each meets (up to
//! [`REACH`] texels, and not counting facets of its own smooth surface,
//! [`SMOOTH_BEND_COS`]). The gather takes, of the 3 × 3 pixels around a
//! sample, the nearest whose crossing lies within 3/4 of the clearance in
//! the crossing's own direction (the lesser of the two measured either
//! side: a plane wall comes nearer between them by at most 8%), and skips
//! the direction only where none does (`nearest_crossing_pixel` in
//! `glsl/projection.glsl`; with the whole clearance a ray that starts right
//! at a crease sees past it). A sample beside one wall so keeps nearly
//! every direction, crossings along the wall and away from it included,
//! and a sample in a corner is held off both walls.
//!
//! The first version kept one distance, the nearest, and skipped every
//! direction whose crossing lay beyond 3/4 of it, weighting the kept ones
//! by the inverse of their chance of being kept under the direction's
//! random grid offset. At one ray per texel in `tests/junctions.rs` the
//! room's border texels read 1.0043× the texel-major baker (2.27× before
//! any skip), but a sample at a crease kept about a tenth of its
//! directions: the border was 4× as noisy as the interior (relative noise
//! per texel 0.16 against 0.04). Now 1.0046× and 0.038 against 0.036. A
//! half-plane toward the nearest surface alone, with no limit along it,
//! let the room's corners see past their second wall (4× bright).
//!
//! The levels: direction j, counted from the nearest toward normal ×
//! nearest, holds its distance as edge.w · 2^(level/2) rounded down (so
//! never farther than measured), past 8× the nearest as 8×, and nothing
//! met within reach as [`shared::EDGE_LEVEL_CLEAR`]; 3 bits each, in
//! `TexelSample.shading_normal.w`.
//!
//! The clearance is at least [`MIN_CLEARANCE`] of a texel, the distance
//! of the quadrant-centre samples from their chart's edge, so that a
//! sample on a crease (a thin chart's fallback point) is not starved of
//! directions; vertex receivers, which sit on their mesh's corners, keep
//! no limit. It travels in `TexelSample.edge.w` (0: no limit), the
//! direction of the surface that limits it in `edge.xyz`.

use crate::bake::scene_bvh::per_texel_sample;
use crate::bake::texels::TexelData;
use crate::gpu::shared;
use glam::Vec3;

/// Directions along the tangent plane, evenly spread.
pub const DIRECTIONS: usize = shared::EDGE_DIRECTIONS as usize;

/// Surfaces farther than this many texels do not limit the rays.
pub const REACH: f32 = 4.0;

/// Surfaces whose normal lies within 45° of the sample's (facets of a
/// curved mesh) do not limit it: measured on the Cornell box's Suzanne,
/// counting them darkened it by 9% against the texel-major baker.
pub const SMOOTH_BEND_COS: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// The least clearance a sample gets, in texels.
pub const MIN_CLEARANCE: f32 = 0.2;

/// The largest level of a measured surface: past it, 2^(6/2) = 8 times the
/// nearest, a surface counts as that far.
const MAX_LEVEL: u32 = shared::EDGE_LEVEL_CLEAR - 1;

/// The clearance of one sample: `edge` as `TexelSample.edge` holds it, and
/// the levels of every direction as `TexelSample.shading_normal.w` does.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Clearance {
    edge: [f32; 4],
    levels: f32,
}

/// The clearance of a sample from the distances its tangent rays met a
/// surface at, `None` where they met none, along `directions` (evenly
/// spread about `normal`); `floor` is the least clearance. `None` where no
/// direction met one.
fn clearance(directions: &[Vec3], distances: &[Option<f32>], normal: Vec3, floor: f32) -> Option<Clearance> {
    let (nearest, distance) =
        distances.iter().enumerate().filter_map(|(i, d)| d.map(|d| (i, d))).min_by(|a, b| a.1.total_cmp(&b.1))?;
    let clearance = distance.max(floor);
    let first = directions[nearest];
    let n = directions.len();
    // The levels run from the nearest toward normal × nearest.
    let step = if directions[(nearest + 1) % n].dot(normal.cross(first)) > 0.0 { 1 } else { n - 1 };
    let levels = (0..n).fold(0u32, |code, j| {
        let level = match distances[(nearest + j * step) % n] {
            Some(d) => {
                let octaves = (d / clearance).log2() * shared::EDGE_LEVELS_PER_OCTAVE as f32;
                (octaves.floor().max(0.0) as u32).min(MAX_LEVEL)
            }
            None => shared::EDGE_LEVEL_CLEAR,
        };
        code | level << (shared::EDGE_LEVEL_BITS as usize * j)
    });
    Some(Clearance { edge: first.extend(clearance).to_array(), levels: levels as f32 })
}

/// Measures every texel sample's clearance and stores it in the sample.
pub fn measure_edge_clearance(texels: &mut TexelData) {
    let clearances = per_texel_sample(texels, |bvh, sample| {
        let (p, n, texel) = (sample.position, sample.geometric_normal, sample.texel);
        let (u, v) = n.any_orthonormal_pair();
        let origin = p + n * bvh.epsilon;
        let reach = REACH * texel;
        let directions: [Vec3; DIRECTIONS] = std::array::from_fn(|i| {
            let (sin, cos) = (std::f32::consts::TAU * i as f32 / DIRECTIONS as f32).sin_cos();
            u * cos + v * sin
        });
        let distances = directions.map(|direction| {
            let hit = bvh.first_hit(origin, direction, reach)?;
            // A facet of the same smooth surface bending up is not a
            // junction.
            let bend = bvh.face_normal(hit.triangle).dot(n).abs();
            (bend < SMOOTH_BEND_COS).then(|| (hit.point - origin).length())
        });
        clearance(&directions, &distances, n, MIN_CLEARANCE * texel)
    });
    for (sample, clearance) in texels.receivers.samples.iter_mut().zip(clearances) {
        let Clearance { edge, levels } = clearance.unwrap_or(Clearance { edge: [0.0; 4], levels: 0.0 });
        sample.edge = edge;
        sample.shading_normal[3] = levels;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(c: &Clearance, j: usize) -> u32 {
        (c.levels as u32 >> (shared::EDGE_LEVEL_BITS as usize * j)) & ((1 << shared::EDGE_LEVEL_BITS) - 1)
    }

    /// Eight directions about +y from +z, turning toward +x (or, mirrored,
    /// toward -x), and what a sample met along each: the nearest, 0.1 m,
    /// along the third.
    fn sample(mirrored: bool) -> (Vec<Vec3>, Vec<Option<f32>>) {
        let side = if mirrored { -1.0 } else { 1.0 };
        let directions = (0..8)
            .map(|i| {
                let a = std::f32::consts::TAU * i as f32 / 8.0;
                Vec3::new(side * a.sin(), 0.0, a.cos())
            })
            .collect();
        let distances = vec![None, Some(0.3), Some(0.1), Some(0.15), Some(0.45), None, None, Some(0.9)];
        (directions, distances)
    }

    #[test]
    fn levels_run_from_the_nearest_surface_toward_normal_cross_it_rounded_down() {
        // The nearest is +x; +y × +x = -z, the way the directions turn:
        // 0.15 m is 1.5× (0.58 octaves: level 1), 0.45 m 4.5× (4.3: 4),
        // 0.9 m 9× (6.3: 6), 0.3 m 3× (3.2: 3).
        let (directions, distances) = sample(false);
        let c = clearance(&directions, &distances, Vec3::Y, 0.0).unwrap();
        assert!(Vec3::from_slice(&c.edge[..3]).abs_diff_eq(Vec3::X, 1e-6) && (c.edge[3] - 0.1).abs() < 1e-6);
        assert_eq!((0..8).map(|j| level(&c, j)).collect::<Vec<_>>(), [0, 1, 4, 7, 7, 6, 7, 3]);
        // Mirrored, the nearest is -x and +y × -x = +z: the levels run the
        // other way round the same list.
        let (directions, distances) = sample(true);
        let c = clearance(&directions, &distances, Vec3::Y, 0.0).unwrap();
        assert!(Vec3::from_slice(&c.edge[..3]).abs_diff_eq(Vec3::NEG_X, 1e-6));
        assert_eq!((0..8).map(|j| level(&c, j)).collect::<Vec<_>>(), [0, 3, 7, 6, 7, 7, 4, 1]);
    }

    #[test]
    fn a_floored_clearance_measures_the_levels_from_the_floor() {
        // Against 0.5 m: 0.9 m is 1.8× (0.85 octaves: level 1), the rest
        // nearer than the floor (level 0).
        let (directions, distances) = sample(false);
        let c = clearance(&directions, &distances, Vec3::Y, 0.5).unwrap();
        assert_eq!(c.edge[3], 0.5);
        assert_eq!((0..8).map(|j| level(&c, j)).collect::<Vec<_>>(), [0, 0, 0, 7, 7, 1, 7, 0]);
    }

    #[test]
    fn no_surface_within_reach_gives_no_clearance() {
        let directions = [Vec3::X, Vec3::Z, Vec3::NEG_X, Vec3::NEG_Z];
        assert_eq!(clearance(&directions, &[None; 4], Vec3::Y, 0.0), None);
    }
}
