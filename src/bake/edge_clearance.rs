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
//! and keeps the distance to the nearest surface they meet (up to
//! [`REACH`] texels, and not counting facets of its own smooth surface,
//! [`SMOOTH_BEND_COS`]); the gather skips a direction whose crossing lies
//! farther from the sample than 3/4 of that (with the whole clearance, the
//! border texels of `tests/junctions.rs` still read 10% bright at one ray
//! per texel: a ray that starts right at the crease sees past it; with
//! half, 1% darker at four, and Suzanne on the Cornell box's floor 7%
//! darker than the texel-major baker, since skipping favours directions
//! near the normal). Skipped directions leave the receiver's cosine
//! weights too, so its estimate stays normalized, and the kept ones are
//! weighted by the inverse of their chance of being kept under the
//! direction's random grid offset (about π·(¾·clearance)²·|cos θ| over a
//! ray cell, floored at 0.3; `gather_sample` in `glsl/gather.comp`), so
//! that it does not lean toward steep directions. At one ray per texel
//! the room's border texels went from 2.27× the texel-major baker to
//! 1.0075× with the skip and 0.9987× with the weights (1.014× before the
//! fix of rays with a −0 component, which let some of these tangent rays
//! through axis-aligned walls), the second ring from 1.14× to 1.005× and
//! 1.0017×; at four rays per texel from 1.059× to 1.000× and 0.998×.
//!
//! The clearance is at least [`MIN_CLEARANCE`] of a texel, the distance
//! of the quadrant-centre samples from their chart's edge, so that a
//! sample on a crease (a thin chart's fallback point) is not starved of
//! directions; vertex receivers, which sit on their mesh's corners, keep
//! no limit. It travels in `TexelSample.edge.w` (0: no limit), the
//! direction of the surface that limits it in `edge.xyz`.

use crate::bake::scene_bvh::per_texel_sample;
use crate::bake::texels::TexelData;

/// Directions along the tangent plane, evenly spread.
pub const DIRECTIONS: usize = 8;

/// Surfaces farther than this many texels do not limit the rays.
pub const REACH: f32 = 4.0;

/// Surfaces whose normal lies within 45° of the sample's (facets of a
/// curved mesh) do not limit it: measured on the Cornell box's Suzanne,
/// counting them darkened it by 9% against the texel-major baker.
pub const SMOOTH_BEND_COS: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// The least clearance a sample gets, in texels.
pub const MIN_CLEARANCE: f32 = 0.2;

/// Measures every texel sample's clearance and stores it in the sample.
pub fn measure_edge_clearance(texels: &mut TexelData) {
    let edges = per_texel_sample(texels, |bvh, sample| {
        let (p, n, texel) = (sample.position, sample.geometric_normal, sample.texel);
        let (u, v) = n.any_orthonormal_pair();
        let origin = p + n * bvh.epsilon;
        let reach = REACH * texel;
        let (distance, direction) = (0..DIRECTIONS)
            .filter_map(|i| {
                let (sin, cos) = (std::f32::consts::TAU * i as f32 / DIRECTIONS as f32).sin_cos();
                let direction = u * cos + v * sin;
                let hit = bvh.first_hit(origin, direction, reach)?;
                // A facet of the same smooth surface bending up is not a
                // junction.
                let bend = bvh.face_normal(hit.triangle).dot(n).abs();
                (bend < SMOOTH_BEND_COS).then(|| ((hit.point - origin).length(), direction))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))?;
        Some(direction.extend(distance.max(MIN_CLEARANCE * texel)).to_array())
    });
    for (sample, edge) in texels.receivers.samples.iter_mut().zip(edges) {
        sample.edge = edge.unwrap_or([0.0; 4]);
    }
}
