//! `bundlebake bench`: bake throughput against the fragment pool size and
//! the tiling, as ratios to a baseline run in the same process (run-to-run
//! noise on shared machines is ±25%, so absolute rates across runs mean
//! little).

use serde::Serialize;

use crate::bake::{bake, BakeSettings};
use crate::error::Result;
use crate::scene::Scene;

/// One configuration's measurement.
#[derive(Debug, Clone, Serialize)]
pub struct PoolBenchRow {
    pub fragment_pool_mib: u64,
    pub tiles_per_side: u32,
    pub ray_spacing: f32,
    pub bundle_passes: u64,
    pub overflowed_passes: u64,
    pub trace_seconds: f64,
    pub directions_per_second: f64,
    pub fragments_per_second: f64,
    /// Rates relative to the baseline (the first pool size, untiled).
    pub directions_ratio: f64,
    pub fragments_ratio: f64,
}

/// Bakes `scene` once per (pool, tiling) pair with `base` settings; the
/// first pool size without tiling is the baseline.
pub fn pool_and_tiling(scene: &Scene, base: &BakeSettings, pools_mib: &[u64], tilings: &[u32]) -> Result<Vec<PoolBenchRow>> {
    let mut rows: Vec<PoolBenchRow> = Vec::new();
    for &tiles in tilings {
        for &pool in pools_mib {
            let settings = BakeSettings { fragment_pool_mib: pool, tiles: Some(tiles), ..base.clone() };
            let output = bake(scene, &settings, &mut |_| {})?;
            let stats = &output.stats;
            let seconds = stats.timings.trace_and_gather.max(1e-9);
            let directions = f64::from(stats.directions * stats.passes);
            let fragments = stats.mean_fragments_per_direction * directions;
            rows.push(PoolBenchRow {
                fragment_pool_mib: pool,
                tiles_per_side: tiles,
                ray_spacing: stats.ray_spacing,
                bundle_passes: stats.bundle_passes,
                overflowed_passes: stats.overflowed_passes,
                trace_seconds: seconds,
                directions_per_second: directions / seconds,
                fragments_per_second: fragments / seconds,
                directions_ratio: 1.0,
                fragments_ratio: 1.0,
            });
        }
    }
    if let Some(baseline) = rows.first().cloned() {
        for row in &mut rows {
            row.directions_ratio = row.directions_per_second / baseline.directions_per_second;
            row.fragments_ratio = row.fragments_per_second / baseline.fragments_per_second;
        }
    }
    Ok(rows)
}

/// The rows as a table for the terminal.
pub fn table(rows: &[PoolBenchRow]) -> String {
    let mut text = String::from(
        "pool MiB  tiles  ray spacing  passes  overflowed  trace s  directions/s  ratio  Mfragments/s  ratio\n",
    );
    for r in rows {
        text += &format!(
            "{:>8}  {:>3}x{:<1}  {:>9.4} m  {:>6}  {:>10}  {:>7.2}  {:>12.2}  {:>5.2}  {:>12.2}  {:>5.2}\n",
            r.fragment_pool_mib,
            r.tiles_per_side,
            r.tiles_per_side,
            r.ray_spacing,
            r.bundle_passes,
            r.overflowed_passes,
            r.trace_seconds,
            r.directions_per_second,
            r.directions_ratio,
            r.fragments_per_second / 1e6,
            r.fragments_ratio
        );
    }
    text
}
