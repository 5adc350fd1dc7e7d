//! The tile-pass queue: every pass template (a direction, a light sample
//! or a light's cube face) as the tiles of its window (its `tile_origin`
//! and `tile_extent`: the whole virtual screen, or the part a split bake's
//! region projects into, see [`crate::bake::far_rays`]) cut along the
//! screen's grid of `side` × `side` tiles (a light pass's along
//! `light_side`: the list heads of a bake whose suns' bundles or point
//! lights' faces are finer than its directions hold more rays), recorded in batches, with
//! the pool's promise kept.
//!
//! Each tile pass's fragment count is read back. A pass that needed more
//! nodes than the pool holds gathered nothing (the shaders check), so it is
//! split into smaller tiles of the same screen and put back at the front
//! of the queue. Tiles keep the whole-screen viewport, so they rasterize
//! exactly the rays the untiled pass would, and each also the rays one
//! beside its edges that are not its window's (its apron,
//! [`BundlePush::with_apron_within`]), so that a receiver the tile gathers
//! reads every list around the ray it takes: the result does not depend on
//! the pool size or the tiling. A pass's fragments per direction count its
//! tile's alone; the pool holds the apron's too. Only a single ray that
//! overflows the pool is an error.
//!
//! With a [`FragmentPredictor`], tiles are split before they are rendered
//! where their predicted fragments exceed
//! [`fragment_prediction::TARGET_OCCUPANCY`] of the pool, so that the retry
//! is a fallback that almost never runs.

use std::collections::VecDeque;

use serde::Serialize;

use crate::bake::fragment_prediction::{self, FragmentPredictor, PredictionGrid};
use crate::error::{BakeError, Result};
use crate::gpu::interface::BundlePush;
use crate::gpu::shared;

/// One bundle pass: a tile of one pass template's virtual screen.
#[derive(Debug, Clone, Copy)]
struct TilePass {
    template: usize,
    origin: [u32; 2],
    extent: [u32; 2],
}

impl TilePass {
    /// The tiles of `push`'s window, cut along the `side` × `side` grid of
    /// its virtual screen.
    fn covering(template: usize, push: &BundlePush, side: u32) -> Vec<TilePass> {
        let cuts = |origin: u32, extent: u32| {
            let end = origin + extent;
            let mut cuts = Vec::new();
            let mut start = origin;
            while start < end {
                let stop = ((start / side + 1) * side).min(end);
                cuts.push((start, stop - start));
                start = stop;
            }
            cuts
        };
        let mut tiles = Vec::new();
        for (y, h) in cuts(push.tile_origin[1], push.tile_extent[1]) {
            for (x, w) in cuts(push.tile_origin[0], push.tile_extent[0]) {
                tiles.push(TilePass { template, origin: [x, y], extent: [w, h] });
            }
        }
        tiles
    }

    /// The tile split into `k` × `k` tiles (fewer along a side shorter
    /// than `k` rays).
    fn split(&self, k: u32) -> Vec<TilePass> {
        let parts = |origin: u32, extent: u32| {
            let n = k.min(extent);
            (0..n).map(|i| (origin + extent * i / n, extent * (i + 1) / n - extent * i / n)).collect::<Vec<_>>()
        };
        let mut children = Vec::new();
        for (y, h) in parts(self.origin[1], self.extent[1]) {
            for (x, w) in parts(self.origin[0], self.extent[0]) {
                children.push(TilePass { template: self.template, origin: [x, y], extent: [w, h] });
            }
        }
        children
    }
}

/// What one tile pass appended to the pool: every fragment, and of them
/// those of its apron (duplicates of the rays beside its edges, which the
/// passes of the tiles there append too).
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct PassFragments {
    pub all: u64,
    pub apron: u64,
}

/// Counts over every bundle pass of a bake.
#[derive(Debug, Default, Clone, Copy)]
pub struct PassCounts {
    pub bundle_passes: u64,
    pub overflowed_passes: u64,
    pub retried_passes: u64,
    pub peak_pass_fragments: u64,
    pub prediction: PredictionCounts,
}

/// How the fragment prediction fared over the predicted pass templates.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct PredictionCounts {
    /// Pass templates (directions, sun samples) that were predicted.
    pub predicted_templates: u64,
    pub predicted_fragments: f64,
    pub actual_fragments: u64,
    /// The largest ratio of actual to predicted fragments of one template.
    pub worst_actual_over_predicted: f64,
    /// Tile passes that exist because a prediction split their tile.
    pub presplit_tiles: u64,
}

impl PredictionCounts {
    fn record(&mut self, predicted: f64, actual: u64) {
        self.predicted_templates += 1;
        self.predicted_fragments += predicted;
        self.actual_fragments += actual;
        if predicted > 0.0 {
            self.worst_actual_over_predicted = self.worst_actual_over_predicted.max(actual as f64 / predicted);
        }
    }
}

/// How templates become tile passes.
#[derive(Debug)]
pub struct TileQueue {
    /// Rays on a side of a direction's tile (the bundle resolution), and
    /// of a light pass's (the list heads' side: a light pass uses no pool,
    /// and a sun's bundles and a point light's faces may be finer than the
    /// directions).
    pub side: u32,
    pub light_side: u32,
    pub passes_per_submit: u32,
    /// Nodes the fragment pool holds.
    pub capacity: u64,
    pub pool_mib: u64,
    pub counts: PassCounts,
    /// Splits tiles ahead of time; `None` leaves it all to the retry.
    pub predictor: Option<FragmentPredictor>,
}

impl TileQueue {
    /// Runs every template as the tile passes of its window, `trace`
    /// recording and submitting a batch and returning what each pass
    /// appended, and redoes overflowed tiles split smaller;
    /// `done(template, fragments)` hears when all of a template's tiles
    /// have gathered.
    pub fn run(
        &mut self,
        templates: &[BundlePush],
        trace: &mut dyn FnMut(&[BundlePush]) -> Result<Vec<PassFragments>>,
        done: &mut dyn FnMut(usize, u64),
    ) -> Result<()> {
        let side = self.side;
        let predictions: Vec<Option<PredictionGrid>> = templates
            .iter()
            .map(|t| self.predictor.as_ref().and_then(|predictor| predictor.predict(t, side)))
            .collect();
        let limit = fragment_prediction::TARGET_OCCUPANCY * self.capacity as f64;
        let mut queue = VecDeque::new();
        let mut pending = vec![0u32; templates.len()];
        for (template, prediction) in predictions.iter().enumerate() {
            let mode = templates[template].mode & shared::MODE_MASK;
            let light = mode == shared::MODE_POINT_FACE || mode == shared::MODE_DIRECTIONAL;
            let tile_side = if light { self.light_side } else { side };
            for tile in TilePass::covering(template, &templates[template], tile_side) {
                let before = queue.len();
                match prediction {
                    Some(grid) => presplit(tile, grid, limit, &mut queue),
                    None => queue.push_back(tile),
                }
                let added = (queue.len() - before) as u32;
                self.counts.prediction.presplit_tiles += u64::from(added - 1);
                pending[template] += added;
            }
        }
        let mut fragments = vec![0u64; templates.len()];
        while !queue.is_empty() {
            let take = queue.len().min(self.passes_per_submit as usize);
            let batch: Vec<TilePass> = queue.drain(..take).collect();
            let pushes: Vec<BundlePush> = batch
                .iter()
                .map(|tile| {
                    let template = &templates[tile.template];
                    BundlePush { tile_origin: tile.origin, tile_extent: tile.extent, ..*template }
                        .with_apron_within(template)
                })
                .collect();
            let pass_counts = trace(&pushes)?;
            self.counts.bundle_passes += batch.len() as u64;
            for (tile, &PassFragments { all: count, apron }) in batch.iter().zip(&pass_counts).rev() {
                if count > self.capacity {
                    self.counts.overflowed_passes += 1;
                    if tile.extent == [1, 1] {
                        return Err(BakeError::FragmentPoolOverflow {
                            direction: tile.template as u32,
                            needed: count,
                            capacity: self.capacity,
                            pool_mib: self.pool_mib,
                        });
                    }
                    // Fragments spread unevenly over a tile: aim for half
                    // of the pool per child, so one split is usually enough.
                    let k = ((2.0 * count as f64 / self.capacity as f64).sqrt().ceil() as u32).max(2);
                    let children = tile.split(k);
                    self.counts.retried_passes += children.len() as u64;
                    pending[tile.template] += children.len() as u32 - 1;
                    for child in children.into_iter().rev() {
                        queue.push_front(child);
                    }
                    continue;
                }
                self.counts.peak_pass_fragments = self.counts.peak_pass_fragments.max(count);
                fragments[tile.template] += count - apron;
                pending[tile.template] -= 1;
                if pending[tile.template] == 0 {
                    if let Some(grid) = &predictions[tile.template] {
                        let window = &templates[tile.template];
                        let predicted = grid.tile(window.tile_origin, window.tile_extent);
                        self.counts.prediction.record(predicted, fragments[tile.template]);
                    }
                    done(tile.template, fragments[tile.template]);
                }
            }
        }
        Ok(())
    }
}

/// Queues `tile`, split into quarters (recursively) while its predicted
/// fragments exceed `limit`.
fn presplit(tile: TilePass, grid: &PredictionGrid, limit: f64, queue: &mut VecDeque<TilePass>) {
    if tile.extent == [1, 1] || grid.tile(tile.origin, tile.extent) <= limit {
        queue.push_back(tile);
        return;
    }
    for child in tile.split(2) {
        presplit(child, grid, limit, queue);
    }
}
