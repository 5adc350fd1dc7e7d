//! How sharply a triangle mesh's own smooth surface rises over a sample's
//! tangent plane: the concavity κ of `TexelSample.geometric_normal.w` for
//! surfaces that are not tessellated (a tessellated one has its patch's,
//! `tessellation.rs`).
//!
//! A bundle ray, and a light pass's shadow test, start where a pixel's line
//! crosses the sample's tangent plane, up to about half a pixel beside the
//! sample. On a curved low-poly mesh (the Cornell box's Suzanne) that
//! crossing can lie under the next facets, which rise over the plane: the
//! light pass then finds the mesh's own facet between the light and the
//! crossing, and the sample is shadowed by its own surface. The edge
//! clearance (`edge_clearance.rs`) lets the crossing lie past such facets
//! (those bending up by less than 45°, [`SMOOTH_BEND_COS`]) and does not
//! say how far they rise; κ does. The gathers lift the ray's start by
//! ½·κ·s² at s from the sample (`concave_clearance` and the point faces'
//! margin in `glsl/`), as for a tessellated patch.
//!
//! κ is the largest 2·rise/d² over the corners of the facets around the
//! sample's triangle (those sharing a corner position with it, welded
//! across UV and normal seams) that bend from it by less than 45°, each
//! `rise` above its plane and d along it from the sample: one-sided (a
//! surface that only falls away has κ = 0), and zero on flat surfaces and
//! across creases, which the edge clearance keeps apart. The lift is at
//! most the highest of those corners' rises (the sample's own-surface rise,
//! `TexelSample::own_surface_rise`): beyond its ring the parabola would
//! go on rising where the surface need not. A groove of millimetre facets
//! in a flat wall (Sponza's mouldings) has a large κ, and lifted by it
//! alone a ray's start passed real occluders up to two ray spacings away.

use std::collections::HashMap;

use glam::Vec3;

use crate::bake::edge_clearance::SMOOTH_BEND_COS;
use crate::scene::MeshInstance;

/// Corners closer than this share of their mesh's extent are one.
const WELD_SHARE: f32 = 1e-6;

/// Per triangle of one mesh instance, the corners of its smooth
/// neighbourhood.
pub struct FacetRings {
    /// Per triangle, its unit face normal (zero for a degenerate one).
    normals: Vec<Vec3>,
    /// Per triangle, the range of its ring's corners in `corners`.
    rings: Vec<std::ops::Range<usize>>,
    corners: Vec<Vec3>,
}

impl FacetRings {
    /// The rings of every triangle of `instance`.
    pub fn new(instance: &MeshInstance) -> Self {
        Self::of_mesh(&instance.positions, &instance.triangles)
    }

    /// The rings of the triangles `triangles` over `positions`.
    fn of_mesh(positions: &[Vec3], triangles: &[[u32; 3]]) -> Self {
        let (lo, hi) =
            positions.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        let weld = (WELD_SHARE * (hi - lo).length()).max(f32::MIN_POSITIVE);
        // From the mesh's corner, so the key stays within about 10⁶ steps
        // however far from the origin the mesh lies.
        let key = |p: Vec3| ((p - lo) / weld).round().as_ivec3().to_array();
        let mut welded: HashMap<[i32; 3], u32> = HashMap::new();
        let ids: Vec<u32> = positions
            .iter()
            .map(|&p| {
                let next = welded.len() as u32;
                *welded.entry(key(p)).or_insert(next)
            })
            .collect();
        let mut by_corner: Vec<Vec<u32>> = vec![Vec::new(); welded.len()];
        for (t, triangle) in triangles.iter().enumerate() {
            for &v in triangle {
                by_corner[ids[v as usize] as usize].push(t as u32);
            }
        }
        let normals: Vec<Vec3> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| positions[v as usize]);
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();
        let mut rings = Vec::with_capacity(normals.len());
        let mut corners = Vec::new();
        let mut seen: Vec<u32> = Vec::new();
        for (t, triangle) in triangles.iter().enumerate() {
            let start = corners.len();
            let own = triangle.map(|v| ids[v as usize]);
            seen.clear();
            for &corner in &own {
                for &other in &by_corner[corner as usize] {
                    if other as usize == t || seen.contains(&other) {
                        continue;
                    }
                    seen.push(other);
                    if normals[other as usize].dot(normals[t]) < SMOOTH_BEND_COS {
                        continue;
                    }
                    for &v in &triangles[other as usize] {
                        if !own.contains(&ids[v as usize]) {
                            corners.push(positions[v as usize]);
                        }
                    }
                }
            }
            rings.push(start..corners.len());
        }
        FacetRings { normals, rings, corners }
    }

    /// κ at `point` on `triangle` (1/world units), and the highest its
    /// ring's corners rise over the point's plane, which caps the lift:
    /// see the module doc.
    pub fn concavity(&self, triangle: usize, point: Vec3) -> (f32, f32) {
        let normal = self.normals[triangle];
        self.corners[self.rings[triangle].clone()].iter().fold((0.0, 0.0), |(concavity, highest), &corner| {
            let offset = corner - point;
            let rise = offset.dot(normal);
            let lateral = offset.length_squared() - rise * rise;
            if rise > 0.0 && lateral > 0.0 {
                (concavity.max(2.0 * rise / lateral), highest.max(rise))
            } else {
                (concavity, highest)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fan of `n` triangles around a centre at the origin whose rim, at
    /// radius 1, lies at height `rim`, each facet's corners duplicated (a
    /// seam between every two, welded by position).
    fn fan(n: u32, rim: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let corner = |k: u32| {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            Vec3::new(a.cos(), rim, -a.sin())
        };
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for k in 0..n {
            let first = positions.len() as u32;
            positions.extend([Vec3::ZERO, corner(k), corner(k + 1)]);
            triangles.push([first, first + 1, first + 2]);
        }
        (positions, triangles)
    }

    #[test]
    fn a_bowl_rises_a_cone_falls_a_plane_is_flat_and_a_crease_is_not_its_surface() {
        // Over the middle of a facet of a shallow bowl, the next facets'
        // far corners rise above its plane.
        let (positions, triangles) = fan(12, 0.2);
        let rings = FacetRings::of_mesh(&positions, &triangles);
        let centroid = (positions[0] + positions[1] + positions[2]) / 3.0;
        let (bowl, rise) = rings.concavity(0, centroid);
        assert!(bowl > 0.05, "a bowl's concavity {bowl}");
        // Its rim is 0.2 over its centre, so no corner rises 0.4 over a
        // facet's plane through the centre.
        assert!(rise > 0.0 && rise < 0.4, "the bowl's rim rises {rise} over the facet");
        // The same fan upside down (a cone's tip) falls away: zero.
        let (positions, triangles) = fan(12, -0.2);
        let rings = FacetRings::of_mesh(&positions, &triangles);
        let centroid = (positions[0] + positions[1] + positions[2]) / 3.0;
        assert_eq!(rings.concavity(0, centroid), (0.0, 0.0));
        // A plane: zero.
        let (positions, triangles) = fan(12, 0.0);
        let rings = FacetRings::of_mesh(&positions, &triangles);
        assert_eq!(rings.concavity(0, (positions[0] + positions[1] + positions[2]) / 3.0), (0.0, 0.0));
        // A fan so steep that its facets bend by more than 45° from each
        // other is a crease, the edge clearance's to keep apart: zero.
        let (positions, triangles) = fan(4, 3.0);
        let rings = FacetRings::of_mesh(&positions, &triangles);
        let n = |t: [u32; 3]| {
            let [a, b, c] = t.map(|v| positions[v as usize]);
            (b - a).cross(c - a).normalize()
        };
        assert!(n(triangles[0]).dot(n(triangles[1])) < SMOOTH_BEND_COS);
        assert_eq!(rings.concavity(0, (positions[0] + positions[1] + positions[2]) / 3.0), (0.0, 0.0));
    }
}
