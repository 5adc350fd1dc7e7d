//! Irradiance volumes: a grid of probes, baked by the same bundles as the
//! lightmaps, each storing irradiance as SH L2 for any normal.
//!
//! **Grid.** A box split into `counts` cells per axis; one probe at the
//! centre of each cell (so no probe sits on the box's faces, where walls
//! usually are). Probe `(i, j, k)` is at `min + (i + ½, j + ½, k + ½) ·
//! (max − min) / counts`, and probes are stored x fastest, then y, then z.
//!
//! **From a node.** `--volume-node NAME`: the node's world translation is
//! the centre; a node with a non-unit scale spans centre ± scale (the
//! convention of Blender's cube empties, whose display size is 1); a node
//! with unit scale spans the scene's bounds, moved to be centred on it.
//!
//! **SH.** Real spherical harmonics, l ≤ 2, in the order (0,0), (1,−1),
//! (1,0), (1,1), (2,−2), (2,−1), (2,0), (2,1), (2,2), with the constants of
//! [`sh_basis`]. A probe stores *irradiance* coefficients `e_k`, already
//! convolved with the clamped cosine (Ramamoorthi and Hanrahan 2001: Â₀ =
//! π, Â₁ = 2π/3, Â₂ = π/4), so that `E(n) = Σ_k e_k · Y_k(n)`, with the
//! same units as the lightmaps (a surface of albedo ρ facing n shows ρ·E/π).
//!
//! **Validity.** A probe whose rays mostly met back faces of one-sided
//! surfaces is inside geometry: it is marked invalid and filled with the
//! mean of its valid neighbours (6-connected), ring by ring.

use glam::{Mat4, Vec3};
use serde::Serialize;

use crate::error::{BakeError, Result};
use crate::scene::Scene;

/// The irradiance-convolution weight of each coefficient's band.
pub const BAND_WEIGHTS: [f32; 9] = {
    let pi = std::f32::consts::PI;
    [pi, 2.0 * pi / 3.0, 2.0 * pi / 3.0, 2.0 * pi / 3.0, pi / 4.0, pi / 4.0, pi / 4.0, pi / 4.0, pi / 4.0]
};

/// A probe is invalid when more than this fraction of its rays met back faces.
pub const INVALID_BACK_FACE_FRACTION: f32 = 0.5;

/// The real SH basis up to l = 2 at unit direction `d`.
pub fn sh_basis(d: Vec3) -> [f32; 9] {
    [
        0.282095,
        0.488603 * d.y,
        0.488603 * d.z,
        0.488603 * d.x,
        1.092548 * d.x * d.y,
        1.092548 * d.y * d.z,
        0.315392 * (3.0 * d.z * d.z - 1.0),
        1.092548 * d.x * d.z,
        0.546274 * (d.x * d.x - d.y * d.y),
    ]
}

/// Where the probes are.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VolumeGrid {
    pub min: [f32; 3],
    pub max: [f32; 3],
    pub counts: [u32; 3],
}

impl VolumeGrid {
    /// A grid over `[min, max]`, with `counts` probes per axis, or as many
    /// as keep probes at most `spacing` apart.
    pub fn new(min: Vec3, max: Vec3, spacing: Option<f32>, counts: Option<[u32; 3]>) -> Result<Self> {
        let invalid = |problem: String| BakeError::InvalidSetting { setting: "--volume", problem };
        if !(min.is_finite() && max.is_finite()) || min.cmpge(max).any() {
            return Err(invalid(format!("the box {min} .. {max} is empty or not finite")));
        }
        let counts = match (counts, spacing) {
            (Some(c), _) if c.iter().all(|&n| n > 0) => c,
            (Some(_), _) => return Err(invalid("probe counts must be at least 1".into())),
            (None, Some(s)) if s.is_finite() && s > 0.0 => {
                let size = max - min;
                [0, 1, 2].map(|a| ((size[a] / s).ceil() as u32).max(1))
            }
            (None, Some(_)) => return Err(invalid("--probe-spacing must be a positive length".into())),
            (None, None) => [8, 8, 8],
        };
        let total: u64 = counts.iter().map(|&c| u64::from(c)).product();
        if total > 16 << 20 {
            return Err(invalid(format!("{total} probes is more than this baker handles (16 M)")));
        }
        Ok(VolumeGrid { min: min.to_array(), max: max.to_array(), counts })
    }

    /// The grid that the node named `name` marks (see the module doc).
    pub fn from_node(scene: &Scene, name: &str, spacing: Option<f32>, counts: Option<[u32; 3]>) -> Result<Self> {
        let node = scene.nodes.iter().find(|n| n.name == name).ok_or_else(|| BakeError::InvalidScene {
            path: scene.path.clone(),
            problem: format!("no node named '{name}' for --volume-node"),
        })?;
        let (scale, _, centre) = node.world.to_scale_rotation_translation();
        let half = if (scale - Vec3::ONE).abs().max_element() > 1e-4 {
            scale.abs()
        } else {
            let (lo, hi) = scene.bounds();
            (hi - lo) * 0.5
        };
        VolumeGrid::new(centre - half, centre + half, spacing, counts)
    }

    pub fn probe_count(&self) -> usize {
        self.counts.iter().map(|&c| c as usize).product()
    }

    pub fn cell_size(&self) -> Vec3 {
        (Vec3::from(self.max) - Vec3::from(self.min)) / Vec3::from(self.counts.map(|c| c as f32))
    }

    /// Probe positions, x fastest, then y, then z.
    pub fn positions(&self) -> Vec<Vec3> {
        let [nx, ny, nz] = self.counts;
        let cell = self.cell_size();
        let min = Vec3::from(self.min);
        (0..nz)
            .flat_map(|k| (0..ny).flat_map(move |j| (0..nx).map(move |i| (i, j, k))))
            .map(|(i, j, k)| min + (Vec3::new(i as f32, j as f32, k as f32) + 0.5) * cell)
            .collect()
    }

    fn index(&self, i: u32, j: u32, k: u32) -> usize {
        ((k * self.counts[1] + j) * self.counts[0] + i) as usize
    }
}

/// A baked volume.
#[derive(Debug, Clone)]
pub struct IrradianceVolume {
    pub grid: VolumeGrid,
    /// Irradiance SH coefficients per probe (see the module doc).
    pub coefficients: Vec<[Vec3; 9]>,
    pub back_face_fraction: Vec<f32>,
    pub invalid: Vec<bool>,
    /// Invalid probes that were filled from valid neighbours.
    pub repaired: usize,
}

impl IrradianceVolume {
    /// From the probe accumulators (nine vec4 per probe) over `directions`
    /// bundles, each used in both orientations.
    pub fn resolve(grid: VolumeGrid, accumulators: &[[f32; 4]], directions: u32) -> Self {
        let n = grid.probe_count();
        // 2N samples uniform over the sphere: weight 4π / 2N each.
        let weight = std::f32::consts::TAU / directions.max(1) as f32;
        let mut coefficients: Vec<[Vec3; 9]> = (0..n)
            .map(|p| {
                std::array::from_fn(|k| Vec3::from_slice(&accumulators[p * 9 + k][..3]) * weight * BAND_WEIGHTS[k])
            })
            .collect();
        let back_face_fraction: Vec<f32> =
            (0..n).map(|p| accumulators[p * 9][3] / (2 * directions.max(1)) as f32).collect();
        let invalid: Vec<bool> = back_face_fraction.iter().map(|&f| f > INVALID_BACK_FACE_FRACTION).collect();
        let repaired = fill_invalid(&grid, &mut coefficients, &invalid);
        IrradianceVolume { grid, coefficients, back_face_fraction, invalid, repaired }
    }

    /// Irradiance at probe `p` for unit normal `n`.
    pub fn probe_irradiance(&self, p: usize, n: Vec3) -> Vec3 {
        let y = sh_basis(n);
        self.coefficients[p].iter().zip(y).map(|(c, y)| *c * y).sum()
    }

    /// The reference evaluation: irradiance at `point` for unit normal `n`,
    /// trilinear between the eight nearest probes (clamped at the grid's
    /// outer probes). Engines should match this.
    pub fn irradiance(&self, point: Vec3, n: Vec3) -> Vec3 {
        let g = &self.grid;
        let cell = g.cell_size();
        let f = (point - Vec3::from(g.min)) / cell - 0.5;
        let top = Vec3::from(g.counts.map(|c| (c - 1) as f32));
        let f = f.clamp(Vec3::ZERO, top);
        let base = f.floor().min(top);
        let t = f - base;
        let mut sum = Vec3::ZERO;
        for corner in 0..8u32 {
            let offset = Vec3::new((corner & 1) as f32, ((corner >> 1) & 1) as f32, ((corner >> 2) & 1) as f32);
            let at = (base + offset).min(top);
            let w = (Vec3::ONE - offset + t * (2.0 * offset - Vec3::ONE)).element_product();
            if w > 0.0 {
                sum += self.probe_irradiance(g.index(at.x as u32, at.y as u32, at.z as u32), n) * w;
            }
        }
        sum
    }
}

/// Fills invalid probes with the mean of their valid 6-neighbours, ring by
/// ring; returns how many were filled.
fn fill_invalid(grid: &VolumeGrid, coefficients: &mut [[Vec3; 9]], invalid: &[bool]) -> usize {
    let [nx, ny, nz] = grid.counts.map(|c| c as i64);
    let mut known: Vec<bool> = invalid.iter().map(|&i| !i).collect();
    if !known.iter().any(|&k| k) {
        return 0;
    }
    let mut repaired = 0;
    loop {
        let mut filled = Vec::new();
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let p = grid.index(i as u32, j as u32, k as u32);
                    if known[p] {
                        continue;
                    }
                    let mut sum = [Vec3::ZERO; 9];
                    let mut count = 0;
                    for (di, dj, dk) in [(-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)] {
                        let (a, b, c) = (i + di, j + dj, k + dk);
                        if a < 0 || b < 0 || c < 0 || a >= nx || b >= ny || c >= nz {
                            continue;
                        }
                        let q = grid.index(a as u32, b as u32, c as u32);
                        if known[q] {
                            for (s, v) in sum.iter_mut().zip(&coefficients[q]) {
                                *s += *v;
                            }
                            count += 1;
                        }
                    }
                    if count > 0 {
                        filled.push((p, sum.map(|s| s / count as f32)));
                    }
                }
            }
        }
        if filled.is_empty() {
            return repaired;
        }
        for (p, value) in filled {
            coefficients[p] = value;
            known[p] = true;
            repaired += 1;
        }
    }
}

/// `volume.json`.
#[derive(Debug, Clone, Serialize)]
pub struct VolumeReport {
    pub file: String,
    pub grid: VolumeGrid,
    pub probe_spacing: [f32; 3],
    pub probes: usize,
    pub layout: &'static str,
    pub channels: &'static str,
    pub sh_convention: &'static str,
    pub invalid_probes: usize,
    pub repaired_probes: usize,
    pub invalid_probe_indices: Vec<usize>,
    pub transform: [f32; 16],
}

impl VolumeReport {
    pub fn new(volume: &IrradianceVolume) -> Self {
        let invalid_probe_indices: Vec<usize> =
            volume.invalid.iter().enumerate().filter(|(_, &i)| i).map(|(p, _)| p).collect();
        VolumeReport {
            file: "volume.exr".into(),
            grid: volume.grid.clone(),
            probe_spacing: volume.grid.cell_size().to_array(),
            probes: volume.grid.probe_count(),
            layout: "width = counts[0] (x), height = counts[1] * counts[2]: z-slice k occupies rows \
                     k*counts[1] .. (k+1)*counts[1], row j within it is y = j; probe (i,j,k) sits at \
                     min + (i+0.5, j+0.5, k+0.5) * (max-min)/counts",
            channels: "sh0.R sh0.G sh0.B ... sh8.B: irradiance SH coefficient k; validity: 1 valid, \
                       0 invalid (filled from neighbours)",
            sh_convention: "real SH l<=2, order (0,0) (1,-1) (1,0) (1,1) (2,-2) (2,-1) (2,0) (2,1) (2,2); \
                            Y = 0.282095; 0.488603 y, z, x; 1.092548 xy, yz; 0.315392 (3z^2-1); \
                            1.092548 xz; 0.546274 (x^2-y^2). Coefficients are irradiance (cosine-convolved): \
                            E(n) = sum_k sh_k * Y_k(n)",
            invalid_probes: invalid_probe_indices.len(),
            repaired_probes: volume.repaired,
            invalid_probe_indices,
            transform: Mat4::IDENTITY.to_cols_array(),
        }
    }
}

/// Writes the volume as an EXR at `path` (see [`VolumeReport::layout`]).
pub fn write_exr(path: &std::path::Path, volume: &IrradianceVolume) -> std::result::Result<(), String> {
    use exr::prelude::*;
    let [nx, ny, nz] = volume.grid.counts.map(|c| c as usize);
    let (width, height) = (nx, ny * nz);
    // EXR rows run top to bottom: row r = k * ny + j holds probes (·, j, k).
    let probe_of = |x: usize, row: usize| volume.grid.index(x as u32, (row % ny) as u32, (row / ny) as u32);
    let mut channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
    for k in 0..9 {
        for (c, name) in ["R", "G", "B"].iter().enumerate() {
            let samples: Vec<f32> = (0..height)
                .flat_map(|row| (0..width).map(move |x| (x, row)))
                .map(|(x, row)| volume.coefficients[probe_of(x, row)][k][c])
                .collect();
            channels.push(AnyChannel::new(format!("sh{k}.{name}").as_str(), FlatSamples::F32(samples)));
        }
    }
    let validity: Vec<f32> = (0..height)
        .flat_map(|row| (0..width).map(move |x| (x, row)))
        .map(|(x, row)| if volume.invalid[probe_of(x, row)] { 0.0 } else { 1.0 })
        .collect();
    channels.push(AnyChannel::new("validity", FlatSamples::F32(validity)));
    let layer = Layer::new(
        (width, height),
        LayerAttributes::named("irradiance volume"),
        // Increasing line order: chunks compressed in parallel are still
        // written in one order, so the same bake writes the same bytes.
        Encoding { line_order: LineOrder::Increasing, ..Encoding::FAST_LOSSLESS },
        AnyChannels::sort(channels),
    );
    Image::from_layer(layer).write().to_file(path).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_positions_are_cell_centred_x_fastest() {
        let grid = VolumeGrid::new(Vec3::ZERO, Vec3::new(2.0, 1.0, 1.0), None, Some([2, 1, 1])).unwrap();
        assert_eq!(grid.positions(), vec![Vec3::new(0.5, 0.5, 0.5), Vec3::new(1.5, 0.5, 0.5)]);
        let grid = VolumeGrid::new(Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0), Some(0.5), None).unwrap();
        assert_eq!(grid.counts, [2, 4, 6]);
    }

    #[test]
    fn uniform_radiance_projects_to_pi_l_for_every_normal() {
        // c_0 = ∫ L·Y_0 = 4π·0.282095·L; e_0 = π·c_0; E = e_0·Y_0 = π·L.
        let l = 2.0;
        let c0 = 4.0 * std::f32::consts::PI * 0.282095 * l;
        let mut coefficients = [Vec3::ZERO; 9];
        coefficients[0] = Vec3::splat(c0 * BAND_WEIGHTS[0]);
        let grid = VolumeGrid::new(Vec3::ZERO, Vec3::ONE, None, Some([1, 1, 1])).unwrap();
        let volume = IrradianceVolume {
            grid,
            coefficients: vec![coefficients],
            back_face_fraction: vec![0.0],
            invalid: vec![false],
            repaired: 0,
        };
        for n in [Vec3::X, Vec3::NEG_Y, Vec3::new(1.0, 1.0, 1.0).normalize()] {
            let e = volume.irradiance(Vec3::splat(0.5), n);
            assert!((e.x - std::f32::consts::PI * l).abs() < 1e-3 * l, "{e}");
        }
    }
}
