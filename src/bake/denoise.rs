//! Stage "denoise" (`--denoise`): an edge-stopping à-trous wavelet filter
//! over each lightmap, guided by where its texels are and which way they
//! face.
//!
//! Every direction of a bundle bake is shared by all texels, so part of
//! the noise is smooth across a surface and no small filter removes it;
//! the rest (each texel's footprint samples and ray offsets) is white from
//! texel to texel, and that part a filter of a few texels halves. The
//! filter is the à-trous wavelet of Dammertz et al. (B3-spline taps
//! 1/16, 1/4, 3/8, 1/4, 1/16 on a 5 × 5 grid, spread 1, 2, 4 texels apart
//! over [`LEVELS`] passes), each tap weighed by:
//!
//! - **the chart and the crease**: zero unless both texels baked validly,
//!   their shading normals agree within [`CREASE_COS`] and the tap's
//!   surface lies within [`PLANE_TEXELS`] texels of the centre texel's
//!   tangent plane and within its grid distance in the world (atlas
//!   neighbours from other charts are far away in the world): it never
//!   blurs across charts, creases or steps, and never pulls in a filled
//!   (invalid or outside-chart) texel;
//! - **the normal**: (n·n′)^[`NORMAL_POWER`], since irradiance follows the
//!   normal on curved surfaces;
//! - **the light**: exp(−|ΔE| / (σ · Ē)), σ = [`LIGHT_SIGMA`] relative to
//!   the pair's mean irradiance, so that shadow edges, contact shadows and
//!   penumbrae much steeper than the noise survive.
//!
//! Measured on the Cornell box at its default bake (512 directions)
//! against 4096 directions of another seed, relative RMSE: room 3.47% →
//! 3.07%, Suzanne 3.41% → 3.33%, the tall box 1.61% → 1.33%, the logo
//! 3.51% → 3.37%, in 0.02 s. The gain is modest because most of the error
//! of shared directions is smooth.
//!
//! It filters the light the bundles gathered (sky, bounces, emitters not
//! sampled as lights), before dilation and seam stitching, on every
//! lightmap texel; the direct light of suns, point lights and sampled
//! emitters, exact per texel, is added after it unfiltered (filtered, the
//! sharp peak a point light makes on a ceiling above it read 11× farther
//! from the reference). Vertex receivers and the A channel are left as
//! they are.

use glam::Vec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::bake::resolve::Resolved;
use crate::bake::texels::{texel_sizes, ReceiverKind, TexelData, SAMPLES_PER_TEXEL};

/// Passes of the filter: taps 1, 2 and 4 texels apart.
pub const LEVELS: u32 = 3;

/// Shading normals must agree this closely (about 25°).
pub const CREASE_COS: f32 = 0.9;

/// Within that, a tap weighs (n·n′)^NORMAL_POWER: irradiance follows the
/// normal, so on a curved surface a tap 5° off counts 0.3, 10° off 0.002
/// (with only the 25° limit, Suzanne on the Cornell box read 56% farther
/// from the reference than unfiltered).
pub const NORMAL_POWER: i32 = 256;

/// A tap's surface may lie this many texels off the centre's tangent
/// plane.
pub const PLANE_TEXELS: f32 = 0.5;

/// The light's edge-stopping width, relative to the irradiance.
pub const LIGHT_SIGMA: f32 = 0.1;

const TAPS: [f32; 5] = [1.0 / 16.0, 1.0 / 4.0, 3.0 / 8.0, 1.0 / 4.0, 1.0 / 16.0];

/// What the stage did, for `bake.json`.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct DenoiseReport {
    pub levels: u32,
    pub texels: usize,
    pub seconds: f64,
}

/// One lightmap's texels as a grid: each cell's receiver, position and
/// shading normal (`None` outside the charts and for invalid texels).
struct Grid {
    width: usize,
    height: usize,
    texel: f32,
    cells: Vec<Option<Cell>>,
}

#[derive(Clone, Copy)]
struct Cell {
    receiver: usize,
    position: Vec3,
    normal: Vec3,
}

fn grids(texels: &TexelData, resolved: &Resolved) -> Vec<Grid> {
    let sizes = texel_sizes(texels);
    let mut grids: Vec<Grid> = texels
        .lightmaps
        .iter()
        .zip(&sizes)
        .map(|(l, &texel)| Grid {
            width: l.width as usize,
            height: l.height as usize,
            texel,
            cells: vec![None; (l.width * l.height) as usize],
        })
        .collect();
    for (r, kind) in texels.receivers.kinds.iter().enumerate() {
        let ReceiverKind::Texel { lightmap, x, y } = *kind else { continue };
        if resolved.invalid[r] {
            continue;
        }
        let samples = &texels.receivers.samples[r * SAMPLES_PER_TEXEL..(r + 1) * SAMPLES_PER_TEXEL];
        let position = samples.iter().map(|s| Vec3::from_slice(&s.position[..3])).sum::<Vec3>() / samples.len() as f32;
        let normal = samples.iter().map(|s| Vec3::from_slice(&s.shading_normal[..3])).sum::<Vec3>().normalize_or_zero();
        let grid = &mut grids[lightmap as usize];
        grid.cells[y as usize * grid.width + x as usize] = Some(Cell { receiver: r, position, normal });
    }
    grids
}

/// One à-trous pass over `grid` with taps `step` texels apart.
fn pass(grid: &Grid, values: &[Vec3], step: usize) -> Vec<Vec3> {
    (0..grid.cells.len())
        .into_par_iter()
        .map(|index| {
            let Some(centre) = grid.cells[index] else { return values[index] };
            let (x, y) = (index % grid.width, index / grid.width);
            let e = values[index];
            let level = e.element_sum() / 3.0;
            let (mut sum, mut weights) = (Vec3::ZERO, 0.0);
            for (j, wy) in TAPS.iter().enumerate() {
                let qy = y as i64 + (j as i64 - 2) * step as i64;
                if qy < 0 || qy >= grid.height as i64 {
                    continue;
                }
                for (i, wx) in TAPS.iter().enumerate() {
                    let qx = x as i64 + (i as i64 - 2) * step as i64;
                    if qx < 0 || qx >= grid.width as i64 {
                        continue;
                    }
                    let q = qy as usize * grid.width + qx as usize;
                    let Some(tap) = grid.cells[q] else { continue };
                    if centre.normal.dot(tap.normal) < CREASE_COS {
                        continue;
                    }
                    let offset = tap.position - centre.position;
                    let grid_distance =
                        (((i as f32 - 2.0).powi(2) + (j as f32 - 2.0).powi(2)).sqrt() * step as f32 + 1.5) * grid.texel;
                    if centre.normal.dot(offset).abs() > PLANE_TEXELS * grid.texel || offset.length() > grid_distance {
                        continue;
                    }
                    let tap_level = values[q].element_sum() / 3.0;
                    let mean = 0.5 * (level + tap_level);
                    let light =
                        if mean > 0.0 { (-(level - tap_level).abs() / (LIGHT_SIGMA * mean)).exp() } else { 1.0 };
                    let w = wx * wy * light * centre.normal.dot(tap.normal).powi(NORMAL_POWER);
                    sum += values[q] * w;
                    weights += w;
                }
            }
            if weights > 0.0 {
                sum / weights
            } else {
                e
            }
        })
        .collect()
}

/// Filters the irradiance of every lightmap texel of `resolved`.
pub fn denoise(texels: &TexelData, resolved: &mut Resolved) -> DenoiseReport {
    let start = std::time::Instant::now();
    let mut report = DenoiseReport { levels: LEVELS, ..DenoiseReport::default() };
    for grid in grids(texels, resolved) {
        if grid.texel <= 0.0 {
            continue;
        }
        let mut values: Vec<Vec3> =
            grid.cells.iter().map(|c| c.map_or(Vec3::ZERO, |c| resolved.irradiance[c.receiver])).collect();
        for level in 0..LEVELS {
            values = pass(&grid, &values, 1 << level);
        }
        for (cell, value) in grid.cells.iter().zip(values) {
            if let Some(c) = cell {
                resolved.irradiance[c.receiver] = value;
                report.texels += 1;
            }
        }
    }
    report.seconds = start.elapsed().as_secs_f64();
    report
}
