//! Predicted tiling: how many fragments a bundle pass will append, and
//! where on its screen, before it is rasterized (Tokuyoshi et al. 2013,
//! "Adaptive Ray-bundle Tracing with Memory Usage Prediction").
//!
//! An orthographic bundle appends one fragment per triangle per covered
//! ray, so a pass's fragments are the scene's area projected along its
//! direction over the area of one ray: Σ aᵢ·|nᵢ·d| / spacing². The
//! triangles are grouped once into clusters (a cell of a grid over the
//! scene, and the axis its normals lean on), each keeping its area a, the
//! second moment of its normals M = Σ aᵢ·nᵢnᵢᵀ and its box. By
//! Cauchy–Schwarz, Σ aᵢ·|nᵢ·d| ≤ √(a · dᵀMd), with equality for a flat
//! cluster, so the prediction errs on the side of splitting. Each cluster's
//! fragments are spread evenly over its box's projection on a grid of
//! cells over the virtual screen, and a tile's prediction is the sum over
//! the cells it covers.
//!
//! The queue ([`super::tile_queue`]) splits a tile whose prediction exceeds
//! [`TARGET_OCCUPANCY`] of the pool before rendering it, so that almost no
//! pass overflows and is redone; the overflow retry stays as the fallback
//! (the spread is even within a cluster, cut-outs discard fragments, and
//! tessellation adds some). The cost is a pass over the clusters per
//! direction, not a raster pass.

use glam::{Mat3, Vec2, Vec3};

use crate::bake::screen::ortho_screen_box;
use crate::gpu::interface::{BundlePush, BundleVertex};
use crate::gpu::shared;

/// A tile predicted to fill more of the pool than this is split before it
/// is rendered.
pub const TARGET_OCCUPANCY: f64 = 0.75;

/// Cells of the clustering grid along the scene box's longest side.
const CLUSTER_CELLS: f32 = 16.0;

/// Cells of the prediction grid along a side of one tile.
const CELLS_PER_TILE: u32 = 16;

/// Triangles that share a grid cell and the axis their normals lean on.
#[derive(Debug, Clone, Copy)]
struct Cluster {
    area: f32,
    normal_moment: Mat3,
    min: Vec3,
    max: Vec3,
}

/// The scene's triangles as clusters, built once per bake.
#[derive(Debug, Clone, Default)]
pub struct FragmentPredictor {
    clusters: Vec<Cluster>,
}

/// The fragments predicted in each cell of a grid over one pass's virtual
/// screen.
#[derive(Debug, Clone)]
pub struct PredictionGrid {
    /// Cells on a side.
    side: u32,
    /// Rays on a side of one cell.
    cell_rays: f32,
    counts: Vec<f64>,
}

impl PredictionGrid {
    /// Fragments predicted over the whole screen.
    pub fn total(&self) -> f64 {
        self.counts.iter().sum()
    }

    /// Fragments predicted in the rays `origin .. origin + extent` of the
    /// virtual screen (cells that straddle its edge count by their overlap).
    pub fn tile(&self, origin: [u32; 2], extent: [u32; 2]) -> f64 {
        let lo = Vec2::new(origin[0] as f32, origin[1] as f32) / self.cell_rays;
        let hi = Vec2::new((origin[0] + extent[0]) as f32, (origin[1] + extent[1]) as f32) / self.cell_rays;
        let mut sum = 0.0;
        for y in lo.y.floor() as u32..(hi.y.ceil() as u32).min(self.side) {
            let wy = (hi.y.min(y as f32 + 1.0) - lo.y.max(y as f32)).max(0.0);
            for x in lo.x.floor() as u32..(hi.x.ceil() as u32).min(self.side) {
                let wx = (hi.x.min(x as f32 + 1.0) - lo.x.max(x as f32)).max(0.0);
                sum += self.counts[(y * self.side + x) as usize] * f64::from(wx * wy);
            }
        }
        sum
    }
}

impl FragmentPredictor {
    /// Clusters the bundle geometry's triangles (`vertices` indexed by
    /// `indices`, three per triangle).
    pub fn new(vertices: &[BundleVertex], indices: &[u32]) -> Self {
        let position = |i: u32| Vec3::from(vertices[i as usize].position);
        let (lo, hi) = crate::scene::bounds_of(indices.iter().map(|&i| position(i)));
        if indices.is_empty() {
            return FragmentPredictor::default();
        }
        let cell = ((hi - lo).max_element() / CLUSTER_CELLS).max(f32::MIN_POSITIVE);
        let cells = ((hi - lo) / cell).floor().as_uvec3() + 1;
        let mut clusters: std::collections::HashMap<(u32, u32), Cluster> = std::collections::HashMap::new();
        for t in indices.chunks_exact(3) {
            let p = [position(t[0]), position(t[1]), position(t[2])];
            let cross = (p[1] - p[0]).cross(p[2] - p[0]);
            let area = 0.5 * cross.length();
            if area.is_nan() || area <= 0.0 {
                continue;
            }
            let n = cross / (2.0 * area);
            let centroid = (p[0] + p[1] + p[2]) / 3.0;
            let c = ((centroid - lo) / cell).floor().as_uvec3().min(cells - 1);
            let axis = n.abs().max_position() as u32;
            let key = ((c.z * cells.y + c.y) * cells.x + c.x, axis);
            let cluster = clusters.entry(key).or_insert(Cluster {
                area: 0.0,
                normal_moment: Mat3::ZERO,
                min: Vec3::splat(f32::INFINITY),
                max: Vec3::splat(f32::NEG_INFINITY),
            });
            cluster.area += area;
            cluster.normal_moment += Mat3::from_cols(n * n.x, n * n.y, n * n.z) * area;
            cluster.min = cluster.min.min(p[0]).min(p[1]).min(p[2]);
            cluster.max = cluster.max.max(p[0]).max(p[1]).max(p[2]);
        }
        let mut clusters: Vec<(u64, Cluster)> =
            clusters.into_iter().map(|((c, a), cluster)| ((u64::from(c) << 2) | u64::from(a), cluster)).collect();
        // A fixed order keeps the prediction, so the tiling, reproducible.
        clusters.sort_unstable_by_key(|(key, _)| *key);
        FragmentPredictor { clusters: clusters.into_iter().map(|(_, c)| c).collect() }
    }

    /// The prediction for the direction pass `push` describes (its axes,
    /// centre and half-size as the raster uses them); `None` for a light
    /// pass, which appends no nodes (its pixels keep one occluder depth).
    pub fn predict(&self, push: &BundlePush, tile_side: u32) -> Option<PredictionGrid> {
        if push.mode & shared::MODE_MASK != shared::MODE_SAMPLE {
            return None;
        }
        let resolution = push.virtual_resolution;
        let tiles = resolution.div_ceil(tile_side.max(1));
        let side = (tiles * CELLS_PER_TILE).min(resolution).max(1);
        let cell_rays = resolution as f32 / side as f32;
        let mut counts = vec![0f64; (side * side) as usize];
        let d = Vec3::from_slice(&push.axis_d[..3]);
        let spacing = 2.0 * push.center_radius[3] / resolution as f32;
        for cluster in &self.clusters {
            let projected = (cluster.area * d.dot(cluster.normal_moment * d)).max(0.0).sqrt().min(cluster.area);
            let fragments = f64::from(projected / (spacing * spacing));
            if fragments <= 0.0 {
                continue;
            }
            let (lo, hi) = ortho_screen_box(push, cluster.min, cluster.max);
            splat(&mut counts, side, lo * side as f32, hi * side as f32, fragments);
        }
        Some(PredictionGrid { side, cell_rays, counts })
    }
}

/// Adds `amount` spread evenly over the cell-space box `lo`..`hi` (clipped
/// to the grid; a box thinner than a cell counts as one cell wide).
fn splat(counts: &mut [f64], side: u32, lo: Vec2, hi: Vec2, amount: f64) {
    let limit = side as f32;
    let centre = (lo + hi) * 0.5;
    let half = ((hi - lo) * 0.5).max(Vec2::splat(0.5));
    let (lo, hi) =
        ((centre - half).clamp(Vec2::ZERO, Vec2::splat(limit)), (centre + half).clamp(Vec2::ZERO, Vec2::splat(limit)));
    let area = (4.0 * half.x * half.y) as f64;
    for y in lo.y.floor() as u32..(hi.y.ceil() as u32).min(side) {
        let wy = (hi.y.min(y as f32 + 1.0) - lo.y.max(y as f32)).max(0.0);
        for x in lo.x.floor() as u32..(hi.x.ceil() as u32).min(side) {
            let wx = (hi.x.min(x as f32 + 1.0) - lo.x.max(x as f32)).max(0.0);
            counts[(y * side + x) as usize] += amount * f64::from(wx * wy) / area;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vertex(p: Vec3) -> BundleVertex {
        BundleVertex { position: p.to_array(), ..bytemuck::Zeroable::zeroed() }
    }

    fn push_along(d: Vec3, u: Vec3, v: Vec3, half: f32, resolution: u32) -> BundlePush {
        BundlePush {
            axis_u: u.extend(0.0).to_array(),
            axis_v: v.extend(0.0).to_array(),
            axis_d: d.extend(0.0).to_array(),
            center_radius: [0.0, 0.0, 0.0, half],
            virtual_resolution: resolution,
            mode: shared::MODE_SAMPLE,
            ..bytemuck::Zeroable::zeroed()
        }
    }

    #[test]
    fn a_square_seen_at_an_angle_projects_its_area_times_the_cosine() {
        // A 1 m square in the xz-plane: normal +Y.
        let vertices: Vec<BundleVertex> =
            [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)].map(|(x, z)| vertex(Vec3::new(x, 0.0, z))).to_vec();
        let predictor = FragmentPredictor::new(&vertices, &[0, 1, 2, 0, 2, 3]);
        let d = Vec3::new(0.0, 0.6, 0.8);
        let u = Vec3::X;
        let v = d.cross(u);
        let (half, resolution) = (1.0, 256);
        let grid = predictor.predict(&push_along(d, u, v, half, resolution), resolution).unwrap();
        let spacing = 2.0 * half / resolution as f32;
        let expected = f64::from(0.6 / (spacing * spacing));
        assert!((grid.total() - expected).abs() < 1e-6 * expected, "{} vs {expected}", grid.total());
        // Its projection lies in the middle of the screen: the left half of
        // the screen holds half of it, a corner tile beyond it nothing.
        let left = grid.tile([0, 0], [resolution / 2, resolution]);
        assert!((left / expected - 0.5).abs() < 1e-3, "left half {}", left / expected);
        assert_eq!(grid.tile([0, 0], [32, 32]), 0.0);
    }

    #[test]
    fn a_folded_cluster_is_never_under_predicted() {
        // Two perpendicular unit squares in one cell: the bound is at least
        // their projected area in every direction.
        let p = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 0.0, 1.0), Vec3::Z, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)];
        let vertices: Vec<BundleVertex> = p.map(vertex).to_vec();
        let predictor = FragmentPredictor::new(&vertices, &[0, 1, 2, 0, 2, 3, 0, 1, 5, 0, 5, 4]);
        for d in [Vec3::Y, Vec3::Z, Vec3::new(0.0, 1.0, 1.0).normalize(), Vec3::new(1.0, 2.0, 3.0).normalize()] {
            let u = d.any_orthonormal_vector();
            let grid = predictor.predict(&push_along(d, u, d.cross(u), 4.0, 128), 128).unwrap();
            let spacing = 8.0 / 128.0;
            let exact = f64::from((d.y.abs() + d.z.abs()) / (spacing * spacing));
            assert!(grid.total() >= exact * (1.0 - 1e-5), "{d}: {} < {exact}", grid.total());
        }
    }
}
