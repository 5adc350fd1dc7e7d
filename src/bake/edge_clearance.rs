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
//! direction of the surface that limits it in `edge.xyz`. A sample whose
//! nearest surface lies nearer than that floor stores its levels as
//! −1 − levels: a light pass, whose one test per sample decides its light,
//! then trusts no crossing toward that surface (`clear_light_crossing` in
//! `glsl/projection.glsl`). Where a chart ends at a wall or a step, the
//! samples of its border texels lie on the crease, a hair from the other
//! surface, and a crossing within 3/4 of the floor toward it starts past
//! it: with the suns' bundles at three times the directions' rays,
//! Sponza's sunlit chart borders read shadowed. A sun pass also takes a
//! first fragment low over such a sample's plane for a lit neighbour that
//! bends up by 45° or less, which sets no limit here
//! (`meets_a_neighbour_first` in `glsl/gather.comp`: a bevel narrower than
//! a ray between a floor and a wall), where such a surface lies nearer than
//! the floor: direction 0's level, 0 by construction, carries the steepest
//! bend of those in its bits ([`smooth_bend_steps`]). Elsewhere the first
//! fragment may be an occluder as low: a shelf 1 cm over the floor at a
//! wall's foot. And beside such a bend too, where something stands over
//! the sample: a shelf a few millimetres over a bevel. So a sample with
//! such a bend near is probed by rays over it in the cone of lights the
//! rule serves, and the rule does not serve toward a light whose nearest
//! rays met something within [`OVERHANG_REACH`] texels ([`overhangs`]).
//! Rays that rise over the plane more steeply than any neighbour the rule
//! takes meet no such neighbour. Taking the rule away from a sample with
//! anything over it, whatever the light, darkened 350 of Sponza's sunlit
//! texels that the texel-major baker sees lit.
//!
//! The surface that limits the clearance is measured too
//! ([`LimitingSurface`]): its tilt against the sample's plane, and how far
//! it runs up from its foot and along the foot either way, by short rays
//! toward it from just in front of it at [`EXTENT_PROBES`] texels. They
//! travel in `edge.xyz`: the unit direction scaled to 1 + the run up in
//! clearances, plus, times the sample's normal, the tilt and the levels of
//! the runs aside ([`with_limiting_surface`]), which the clearance's own
//! readings, along the plane, do not see (`limiting_surface_shadows` in
//! `glsl/projection.glsl` reads them). The light passes need it where a
//! light lies behind that surface: seen from the sample across it where it
//! is known to stand, the light is shadowed by it
//! (`limiting_surface_shadows`). Before, the crossing that stood in for a
//! sample whose nearest lay past the junction lay further out, where its
//! line to the light could pass the surface's top edge or the lip of a
//! chamfer hanging over the floor: the Cornell box's bloc, whose bevelled
//! foot leaves a 2 cm wedge under it, printed a bright rim on the floor
//! along its lit sides.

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
/// spread about `normal`); `floor` is the least clearance; `smooth_bend_near`:
/// the steepest bend of the surfaces bent up by 45° or less
/// ([`SMOOTH_BEND_COS`], which set no limit) that lie nearer than `floor`,
/// as [`smooth_bend_steps`] gives it. `None` where no direction met one.
fn clearance(
    directions: &[Vec3],
    distances: &[Option<f32>],
    normal: Vec3,
    floor: f32,
    smooth_bend_near: u32,
) -> Option<Clearance> {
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
    // Direction 0's level is 0: its surface is the nearest.
    let levels = levels | smooth_bend_near;
    // Nearer than the floor: the light passes trust no crossing toward it.
    let levels = if distance < floor { -1.0 - levels as f32 } else { levels as f32 };
    Some(Clearance { edge: first.extend(clearance).to_array(), levels })
}

// The steps fill direction 0's level bits, never the next direction's.
const _: () = assert!(shared::EDGE_SMOOTH_BEND_STEPS < 1 << shared::EDGE_LEVEL_BITS);

/// One step of a smooth bend in `TexelSample.shading_normal.w`'s direction
/// 0, in radians: [`shared::EDGE_SMOOTH_BEND_STEPS`] of them make 45°
/// (`smooth_bend_near` in glsl/projection.glsl reads them so).
const SMOOTH_BEND_STEP: f32 = std::f32::consts::FRAC_PI_4 / shared::EDGE_SMOOTH_BEND_STEPS as f32;

/// A bend of 45° or less, by the cosine between the two normals, in
/// [`SMOOTH_BEND_STEP`]s, rounded up: 1 to `EDGE_SMOOTH_BEND_STEPS`.
fn smooth_bend_steps(cos: f32) -> u32 {
    ((cos.clamp(-1.0, 1.0).acos() / SMOOTH_BEND_STEP).ceil() as u32).clamp(1, shared::EDGE_SMOOTH_BEND_STEPS)
}

/// Where the surface that limits a sample is probed, in texels from its
/// foot: up it, and along the foot either way (`limiting_surface`).
pub const EXTENT_PROBES: [f32; 14] = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0];

/// How many times the interval between the last of [`EXTENT_PROBES`] that
/// met the limiting surface and the first that did not is halved.
const EXTENT_REFINEMENTS: u32 = 4;

/// The least cosine between the direction a clearance ray met the
/// limiting surface along and that surface's normal, along the sample's
/// plane, for the surface to be measured (30°: the clearance's directions
/// are 45° apart, so a wall is met within 22.5° of square by one of them).
const SQUARE_ENOUGH_COS: f32 = 0.866;

/// A probe meets the limiting surface where it meets a face turned from
/// the surface's normal by less than this cosine's angle (26°), at the
/// standoff within half of it: the next face of a box past a chamfer's
/// lip is no part of the chamfer's plane.
const PROBE_SAME_PLANE_COS: f32 = 0.9;

/// How far in front of the limiting surface its probes start, in texels.
const PROBE_STANDOFF: f32 = 0.1;

/// The surface that limits a sample, as the light passes read it: a plane
/// through where the clearance ray met it (its foot), and how far it is
/// known to run from there, up it (away from the sample's plane) and
/// along the foot either way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitingSurface {
    /// The cosine between its normal and the sample's.
    pub tilt: f32,
    /// How far it is known to run up from its foot (0: not a quarter
    /// texel).
    pub extent: f32,
    /// How far it is known to run along its foot, toward normal × up and
    /// the other way.
    pub aside: [f32; 2],
}

/// Levels per octave of the clearance in which [`LimitingSurface::aside`]
/// travels, rounded down: level k ≥ 1 stands for 2^((k − 1)/4)
/// clearances, 0 for less than one (`glsl/shared.glsl`).
const ASIDE_LEVELS_PER_OCTAVE: f32 = shared::EDGE_ASIDE_LEVELS_PER_OCTAVE as f32;

/// The levels of one side of [`LimitingSurface::aside`]: the other side's
/// count in multiples of it.
const ASIDE_LEVELS: f32 = shared::EDGE_ASIDE_LEVELS as f32;

/// The level of a run `aside` from the foot, for a clearance `clearance`.
fn aside_level(aside: f32, clearance: f32) -> f32 {
    if aside < clearance {
        return 0.0;
    }
    ((aside / clearance).log2() * ASIDE_LEVELS_PER_OCTAVE).floor().min(ASIDE_LEVELS - 2.0) + 1.0
}

/// The surface that limits a sample at normal `n`, met by the clearance
/// ray along `toward` at `foot` on triangle `triangle`: its tilt, and how
/// far it runs up and aside, by short rays toward it from just in front of
/// it at each of [`EXTENT_PROBES`] texels from the foot, up it and along
/// the foot either way, to the first that does not meet it there
/// ([`PROBE_SAME_PLANE_COS`]).
fn limiting_surface(
    bvh: &crate::bake::scene_bvh::SceneBvh<'_>,
    n: Vec3,
    toward: Vec3,
    foot: Vec3,
    triangle: usize,
    texel: f32,
) -> LimitingSurface {
    let face = bvh.face_normal(triangle);
    let normal = if face.dot(toward) > 0.0 { -face } else { face };
    let tilt = normal.dot(n).clamp(-SMOOTH_BEND_COS, SMOOTH_BEND_COS);
    // The gathers take the surface square to `toward`: one met aslant
    // (a box's corner, met along the diagonal) is not measured.
    if (-normal).reject_from(n).normalize_or_zero().dot(toward) < SQUARE_ENOUGH_COS {
        return LimitingSurface { tilt, extent: 0.0, aside: [0.0; 2] };
    }
    // Probed in the face's own frame.
    let up = n.reject_from(normal).normalize_or_zero();
    let aside = normal.cross(up);
    let standoff = PROBE_STANDOFF * texel;
    let on_plane = |at: Vec3| {
        let origin = at + normal * standoff;
        bvh.first_hit(origin, -normal, 1.5 * standoff).is_some_and(|hit| {
            (hit.point - origin).length() >= 0.5 * standoff
                && bvh.face_normal(hit.triangle).dot(normal).abs() > PROBE_SAME_PLANE_COS
        })
    };
    // Up from the foot, and along it either way at the first probe's
    // height up it (at the foot, in front of a chamfer hanging over the
    // sample's plane, a probe would start on that plane).
    let base = foot + up * (EXTENT_PROBES[0] * texel);
    let reach = |probe: &dyn Fn(f32) -> Vec3| {
        let met = EXTENT_PROBES.iter().take_while(|&&k| on_plane(probe(k * texel))).count();
        if met == 0 {
            return 0.0;
        }
        // Between the last probe that met it and the first that did not,
        // halved EXTENT_REFINEMENTS times: the probes grow by up to half
        // again, and a box's wall 16 texels high read 12 (the light of a
        // point over it, crossing its plane at 15, came past it).
        let mut known = EXTENT_PROBES[met - 1] * texel;
        if let Some(&next) = EXTENT_PROBES.get(met) {
            let mut past = next * texel;
            for _ in 0..EXTENT_REFINEMENTS {
                let middle = 0.5 * (known + past);
                if on_plane(probe(middle)) {
                    known = middle;
                } else {
                    past = middle;
                }
            }
        }
        known
    };
    LimitingSurface {
        tilt,
        extent: reach(&|d| foot + up * d),
        aside: [reach(&|d| base + aside * d), reach(&|d| base - aside * d)],
    }
}

/// `edge` (as `clearance` gives it: a unit direction and the clearance)
/// with the surface that limits it: the direction scaled to 1 + its extent
/// in clearances, plus, times the sample's normal `n` (which the
/// clearance's own reading, along the plane, does not see), its tilt
/// (|tilt| < 0.71) plus twice the levels of its runs aside, the first
/// plus `EDGE_ASIDE_LEVELS` times the second.
pub fn with_limiting_surface(edge: [f32; 4], n: Vec3, surface: LimitingSurface) -> [f32; 4] {
    let clearance = edge[3];
    if clearance <= 0.0 {
        return edge;
    }
    let [first, second] = surface.aside.map(|aside| aside_level(aside, clearance));
    let normal_part = surface.tilt + 2.0 * (first + ASIDE_LEVELS * second);
    let toward = Vec3::from_slice(&edge[..3]) * (1.0 + surface.extent / clearance) + n * normal_part;
    toward.extend(clearance).to_array()
}

/// How far over a sample its overhang rays reach ([`overhangs`]), in
/// texels.
const OVERHANG_REACH: f32 = 8.0;

// The overhang rays' bits, the zenith's last, fill at most a word.
const _: () = assert!(shared::OVERHANG_AZIMUTHS * shared::OVERHANG_RINGS < 32);

/// The directions over a sample at normal `n` toward which something stands
/// within [`OVERHANG_REACH`] texels, in the cone of lights the light passes'
/// lit-neighbour rule serves beside a bend of `bend_steps`
/// ([`smooth_bend_steps`]): from `NEIGHBOUR_LIGHT_MARGIN_DEGREES` over the
/// bend up, as bits of the rays `OVERHANG_RINGS` in `glsl/shared.glsl`
/// describes, the azimuths turning from `toward` (the direction of the
/// surface that limits the sample, along its plane) toward `n` × it. A
/// light pass keeps one depth per ray, a ray spacing or more beside the
/// sample, so from a sample on a bevel a shelf a few millimetres over it is
/// as low a first fragment as the bevel's lit neighbour; toward a light
/// whose nearest rays here met something, the rule does not serve
/// (`meets_a_neighbour_first` in glsl/gather.comp).
fn overhangs(
    bvh: &crate::bake::scene_bvh::SceneBvh<'_>,
    origin: Vec3,
    n: Vec3,
    toward: Vec3,
    bend_steps: u32,
    texel: f32,
) -> u32 {
    use std::f32::consts::{FRAC_PI_2, TAU};
    let (rings, azimuths) = (shared::OVERHANG_RINGS, shared::OVERHANG_AZIMUTHS);
    let bend = SMOOTH_BEND_STEP * bend_steps as f32;
    let lowest = bend + (shared::NEIGHBOUR_LIGHT_MARGIN_DEGREES as f32).to_radians();
    let aside = n.cross(toward);
    let reach = OVERHANG_REACH * texel;
    let rays = (0..rings).flat_map(|r| (0..azimuths).map(move |k| (r, k))).chain([(rings, 0)]);
    rays.fold(0, |bits, (r, k)| {
        let (rise, out) = (lowest + (FRAC_PI_2 - lowest) * r as f32 / rings as f32).sin_cos();
        let (sin, cos) = (TAU * (k as f32 + 0.5 * (r % 2) as f32) / azimuths as f32).sin_cos();
        let direction = (toward * cos + aside * sin) * out + n * rise;
        if bvh.first_hit(origin, direction, reach).is_some() {
            bits | 1 << (azimuths * r + k)
        } else {
            bits
        }
    })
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
        let floor = MIN_CLEARANCE * texel;
        let mut smooth_bend_near = 0;
        let hits = directions.map(|direction| {
            let hit = bvh.first_hit(origin, direction, reach)?;
            // A facet of the same smooth surface bending up is not a
            // junction.
            let bend = bvh.face_normal(hit.triangle).dot(n).abs();
            let limits = bend < SMOOTH_BEND_COS;
            if !limits && (hit.point - origin).length() < floor {
                smooth_bend_near = smooth_bend_near.max(smooth_bend_steps(bend));
            }
            limits.then_some(hit)
        });
        let distances = hits.each_ref().map(|hit| hit.as_ref().map(|h| (h.point - origin).length()));
        let found = clearance(&directions, &distances, n, floor, smooth_bend_near)?;
        let nearest = hits
            .iter()
            .zip(&distances)
            .filter_map(|(hit, distance)| Some((hit.as_ref()?, (*distance)?)))
            .min_by(|a, b| a.1.total_cmp(&b.1))?
            .0;
        let toward = Vec3::from_slice(&found.edge[..3]);
        let surface = limiting_surface(bvh, n, toward, nearest.point, nearest.triangle, texel);
        let overhangs =
            if smooth_bend_near > 0 { overhangs(bvh, origin, n, toward, smooth_bend_near, texel) } else { 0 };
        Some((Clearance { edge: with_limiting_surface(found.edge, n, surface), ..found }, overhangs))
    });
    texels.overhangs = clearances.iter().map(|c| c.map_or(0, |c| c.1)).collect();
    for (sample, clearance) in texels.receivers.samples.iter_mut().zip(clearances) {
        let Clearance { edge, levels } = clearance.map_or(Clearance { edge: [0.0; 4], levels: 0.0 }, |c| c.0);
        sample.edge = edge;
        sample.shading_normal[3] = levels;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(c: &Clearance, j: usize) -> u32 {
        let code = if c.levels < 0.0 { -1.0 - c.levels } else { c.levels } as u32;
        (code >> (shared::EDGE_LEVEL_BITS as usize * j)) & ((1 << shared::EDGE_LEVEL_BITS) - 1)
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
        let c = clearance(&directions, &distances, Vec3::Y, 0.0, 0).unwrap();
        assert!(Vec3::from_slice(&c.edge[..3]).abs_diff_eq(Vec3::X, 1e-6) && (c.edge[3] - 0.1).abs() < 1e-6);
        assert_eq!((0..8).map(|j| level(&c, j)).collect::<Vec<_>>(), [0, 1, 4, 7, 7, 6, 7, 3]);
        // Mirrored, the nearest is -x and +y × -x = +z: the levels run the
        // other way round the same list.
        let (directions, distances) = sample(true);
        let c = clearance(&directions, &distances, Vec3::Y, 0.0, 0).unwrap();
        assert!(Vec3::from_slice(&c.edge[..3]).abs_diff_eq(Vec3::NEG_X, 1e-6));
        assert_eq!((0..8).map(|j| level(&c, j)).collect::<Vec<_>>(), [0, 3, 7, 6, 7, 7, 4, 1]);
    }

    #[test]
    fn a_floored_clearance_measures_the_levels_from_the_floor() {
        // Against 0.5 m: 0.9 m is 1.8× (0.85 octaves: level 1), the rest
        // nearer than the floor (level 0).
        let (directions, distances) = sample(false);
        let c = clearance(&directions, &distances, Vec3::Y, 0.5, 0).unwrap();
        assert_eq!(c.edge[3], 0.5);
        assert_eq!((0..8).map(|j| level(&c, j)).collect::<Vec<_>>(), [0, 0, 0, 7, 7, 1, 7, 0]);
        // The nearest, 0.1 m, lies nearer than the floor: the levels are
        // stored as −1 − levels; with the floor at 0.1 m, as they are.
        assert!(c.levels < 0.0);
        assert!(clearance(&directions, &distances, Vec3::Y, 0.1, 0).unwrap().levels >= 0.0);
    }

    #[test]
    fn smooth_bends_round_up_to_their_steps() {
        let steps = shared::EDGE_SMOOTH_BEND_STEPS;
        let cos = |degrees: f32| degrees.to_radians().cos();
        assert_eq!(smooth_bend_steps(1.0), 1);
        assert_eq!(smooth_bend_steps(cos(45.0 / steps as f32 * 0.99)), 1);
        assert_eq!(smooth_bend_steps(cos(45.0 / steps as f32 * 1.01)), 2);
        assert_eq!(smooth_bend_steps(cos(30.0)), 5);
        assert_eq!(smooth_bend_steps(SMOOTH_BEND_COS), steps);
    }

    #[test]
    fn a_smooth_bend_nearer_than_the_floor_is_told_in_direction_0_s_bits() {
        let (directions, distances) = sample(false);
        let plain = clearance(&directions, &distances, Vec3::Y, 0.5, 0).unwrap();
        let beside = clearance(&directions, &distances, Vec3::Y, 0.5, 5).unwrap();
        assert_eq!(level(&plain, 0), 0);
        assert_eq!(level(&beside, 0), 5);
        assert!(beside.levels < 0.0 && beside.edge == plain.edge);
        assert_eq!(
            (1..8).map(|j| level(&beside, j)).collect::<Vec<_>>(),
            (1..8).map(|j| level(&plain, j)).collect::<Vec<_>>()
        );
    }

    /// The run aside that level `level` stands for.
    fn aside_of_level(level: f32, clearance: f32) -> f32 {
        if level < 1.0 {
            0.0
        } else {
            clearance * ((level - 1.0) / ASIDE_LEVELS_PER_OCTAVE).exp2()
        }
    }

    /// The direction toward the limiting surface and the surface that
    /// [`with_limiting_surface`] put in `edge`, as the gathers read them
    /// (`limiting_surface_shadows` in `glsl/projection.glsl`): its runs aside
    /// rounded down to their levels.
    fn limiting_surface_of(edge: [f32; 4], n: Vec3) -> (Vec3, LimitingSurface) {
        let stored = Vec3::from_slice(&edge[..3]);
        let normal_part = stored.dot(n);
        let levels = (normal_part / 2.0).round();
        let second = (levels / ASIDE_LEVELS).floor();
        let first = levels - ASIDE_LEVELS * second;
        let along = stored - n * normal_part;
        let surface = LimitingSurface {
            tilt: normal_part - 2.0 * levels,
            extent: (along.length() - 1.0) * edge[3],
            aside: [aside_of_level(first, edge[3]), aside_of_level(second, edge[3])],
        };
        (along.normalize_or_zero(), surface)
    }

    #[test]
    fn the_limiting_surface_travels_in_the_direction_s_length_and_tilt() {
        let n = Vec3::Y;
        let edge = [0.0, 0.0, -1.0, 0.04];
        let surface = LimitingSurface { tilt: -0.5, extent: 0.3, aside: [0.5, 0.03] };
        let stored = with_limiting_surface(edge, n, surface);
        let (toward, read) = limiting_surface_of(stored, n);
        assert!(toward.abs_diff_eq(Vec3::NEG_Z, 1e-6) && stored[3] == 0.04);
        assert!((read.tilt + 0.5).abs() < 1e-4 && (read.extent - 0.3).abs() < 1e-5, "{read:?}");
        // 0.5 m is 12.5 clearances, 14.6 quarter-octaves: read as 2^3.5 of
        // them; 0.03 m is less than one, read as none.
        assert!((read.aside[0] - 0.04 * 2f32.powf(3.5)).abs() < 1e-5 && read.aside[1] == 0.0, "{read:?}");
        let other_way = with_limiting_surface(edge, n, LimitingSurface { tilt: 0.7, extent: 0.1, aside: [0.04, 4.0] });
        let (_, read) = limiting_surface_of(other_way, n);
        assert!((read.tilt - 0.7).abs() < 1e-4 && read.aside[0] == 0.04, "{read:?}");
        assert!(read.aside[1] <= 4.0 && read.aside[1] > 4.0 / 2f32.powf(0.25), "{read:?}");
        // The clearance's own reading along the plane sees neither.
        let along_plane = |e: [f32; 4]| Vec3::from_slice(&e[..3]).reject_from(n).normalize();
        assert!(along_plane(stored).abs_diff_eq(Vec3::from_slice(&edge[..3]), 1e-6));
        assert_eq!(with_limiting_surface([0.0; 4], n, surface), [0.0; 4]);
    }

    #[test]
    fn no_surface_within_reach_gives_no_clearance() {
        let directions = [Vec3::X, Vec3::Z, Vec3::NEG_X, Vec3::NEG_Z];
        assert_eq!(clearance(&directions, &[None; 4], Vec3::Y, 0.0, 0), None);
    }
}
