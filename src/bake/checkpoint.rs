//! Checkpoints and resume: a long bake saves its passes' states under
//! `DIR/.bundlebake-checkpoint/` every `--checkpoint-every` directions, and
//! `--resume` continues a killed bake from the last of them, to the same
//! bits as an uninterrupted bake.
//!
//! What is saved is what the driver cannot recompute cheaply and exactly:
//! each pass's state ([`PassState`]: its accumulators, the transfer
//! atlas's and the probes' buffers) after the directions done, one file per
//! pass (`pass-NNN.bin`), and `manifest.json`, which lists them and is
//! written last, so that it only ever names complete files. Everything
//! else is deterministic and is redone on resume: the layout, the direct
//! light, the radiance cache of each pass (from the sums of the passes
//! before it, which resume from their saved end states without tracing a
//! direction). Passes run in runs of [`CHECKPOINT_GRANULE`] directions with
//! or without checkpoints, so a resumed pass adds the same numbers in the
//! same order.
//!
//! A checkpoint belongs to one bake: its manifest holds a fingerprint of
//! the scene's files and geometry and of every setting that changes a
//! number, and `--resume` refuses one that differs. A finished bake
//! removes its checkpoint.
//!
//! [`CHECKPOINT_GRANULE`]: crate::bake::tracer::CHECKPOINT_GRANULE

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bake::settings::BakeSettings;
use crate::bake::tracer::{PassCheckpoints, PassState};
use crate::error::{BakeError, Result};
use crate::output::write_atomically;
use crate::scene::Scene;

/// The checkpoint directory inside a bake's output directory.
pub const CHECKPOINT_DIR: &str = ".bundlebake-checkpoint";
const MANIFEST: &str = "manifest.json";

/// Where and how often a bake saves its state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckpointSettings {
    pub dir: PathBuf,
    /// Save after at least this many directions since the last save (and
    /// at every pass's end).
    pub every: u32,
    /// Continue from the checkpoint in `dir` instead of starting over.
    pub resume: bool,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Manifest {
    fingerprint: String,
    passes: Vec<PassEntry>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct PassEntry {
    file: String,
    directions_done: u32,
    complete: bool,
}

/// A bake's checkpoint, open for saving (and, on resume, reading).
pub struct Checkpoint {
    settings: CheckpointSettings,
    manifest: Manifest,
    /// Directions traced over the bake when the state was last saved.
    saved_at: u64,
}

/// Everything that changes a bake's numbers: the scene's file and
/// geometry, and the settings (without those that only say where files go
/// or whether to validate).
pub fn fingerprint(scene: &Scene, settings: &BakeSettings) -> String {
    let mut hasher = blake3::Hasher::new();
    hasher.update(env!("CARGO_PKG_VERSION").as_bytes());
    if let Ok(bytes) = std::fs::read(&scene.path) {
        hasher.update(&bytes);
    }
    for instance in &scene.instances {
        hasher.update(instance.node_name.as_bytes());
        hasher.update(bytemuck::cast_slice(&instance.positions));
        hasher.update(bytemuck::cast_slice(&instance.triangles));
        if let Some(uv) = &instance.lightmap_uv {
            hasher.update(bytemuck::cast_slice(uv));
        }
    }
    let numbers = BakeSettings { sky_map: None, frozen: None, checkpoint: None, validate: false, ..settings.clone() };
    hasher.update(format!("{numbers:?}").as_bytes());
    if let Some(map) = &settings.sky_map {
        hasher.update(bytemuck::cast_slice(&map.texels));
        hasher.update(&map.rotation.to_le_bytes());
        hasher.update(&map.intensity.to_le_bytes());
    }
    if let Some(frozen) = &settings.frozen {
        let mut instances: Vec<_> = frozen.lightmaps.iter().collect();
        instances.sort_by_key(|(k, _)| **k);
        for (k, lightmap) in instances {
            hasher.update(&k.to_le_bytes());
            hasher.update(bytemuck::cast_slice(&lightmap.irradiance));
        }
    }
    hasher.finalize().to_hex().to_string()
}

impl Checkpoint {
    /// Opens the checkpoint of the bake `fingerprint` names: the saved one
    /// on resume (refusing one of another bake), else a new one (removing
    /// whatever an earlier bake left).
    pub fn open(settings: &CheckpointSettings, fingerprint: String) -> Result<Self> {
        let dir = &settings.dir;
        let manifest = if settings.resume {
            let path = dir.join(MANIFEST);
            let text = std::fs::read_to_string(&path).map_err(|e| BakeError::InvalidSetting {
                setting: "--resume",
                problem: format!("no checkpoint to resume in {}: {e}", dir.display()),
            })?;
            let manifest: Manifest = serde_json::from_str(&text).map_err(|e| BakeError::InvalidSetting {
                setting: "--resume",
                problem: format!("{}: {e}", path.display()),
            })?;
            if manifest.fingerprint != fingerprint {
                return Err(BakeError::InvalidSetting {
                    setting: "--resume",
                    problem: format!(
                        "the checkpoint in {} is of another bake (the scene or a setting differs); bake without \
                         --resume to start over",
                        dir.display()
                    ),
                });
            }
            manifest
        } else {
            remove(dir)?;
            Manifest { fingerprint, passes: Vec::new() }
        };
        let saved_at = manifest.passes.iter().map(|p| u64::from(p.directions_done)).sum();
        Ok(Checkpoint { settings: settings.clone(), manifest, saved_at })
    }

    /// The checkpoints of the `order`-th pass of the bake, of `directions`,
    /// after `traced` directions of the passes before it.
    pub fn pass(&mut self, order: usize, directions: u32, traced: u64) -> PassCheckpointer<'_> {
        PassCheckpointer { checkpoint: self, order, directions, traced }
    }

    fn save(&mut self, order: usize, state: &PassState, complete: bool, traced: u64) -> Result<()> {
        let dir = &self.settings.dir;
        std::fs::create_dir_all(dir).map_err(|e| BakeError::io(dir, e))?;
        let file = format!("pass-{order:03}.bin");
        let bytes = bincode::serialize(state)
            .map_err(|e| BakeError::Output { path: dir.join(&file), message: e.to_string() })?;
        write_atomically(&dir.join(&file), &bytes)?;
        let entry = PassEntry { file, directions_done: state.directions_done, complete };
        match self.manifest.passes.get_mut(order) {
            Some(existing) => *existing = entry,
            None => self.manifest.passes.push(entry),
        }
        let text = serde_json::to_string_pretty(&self.manifest)
            .map_err(|e| BakeError::Output { path: dir.join(MANIFEST), message: e.to_string() })?;
        write_atomically(&dir.join(MANIFEST), text.as_bytes())?;
        self.saved_at = traced + u64::from(state.directions_done);
        Ok(())
    }

    fn load(&self, order: usize) -> Result<Option<PassState>> {
        let Some(entry) = self.manifest.passes.get(order) else {
            return Ok(None);
        };
        let path = self.settings.dir.join(&entry.file);
        let bytes = std::fs::read(&path).map_err(|e| BakeError::io(&path, e))?;
        let state = bincode::deserialize(&bytes).map_err(|e| BakeError::InvalidSetting {
            setting: "--resume",
            problem: format!("{}: {e}; bake without --resume to start over", path.display()),
        })?;
        Ok(Some(state))
    }
}

/// One pass's view of the checkpoint.
pub struct PassCheckpointer<'c> {
    checkpoint: &'c mut Checkpoint,
    order: usize,
    directions: u32,
    traced: u64,
}

impl PassCheckpoints for PassCheckpointer<'_> {
    fn resume(&mut self) -> Result<Option<PassState>> {
        if !self.checkpoint.settings.resume {
            return Ok(None);
        }
        self.checkpoint.load(self.order)
    }

    fn wants(&mut self, directions_done: u32) -> bool {
        let since = (self.traced + u64::from(directions_done)).saturating_sub(self.checkpoint.saved_at);
        directions_done >= self.directions || since >= u64::from(self.checkpoint.settings.every)
    }

    fn save(&mut self, state: PassState) -> Result<()> {
        let complete = state.directions_done >= self.directions;
        self.checkpoint.save(self.order, &state, complete, self.traced)
    }
}

/// Removes the checkpoint in `dir`, if there is one.
pub fn remove(dir: &Path) -> Result<()> {
    match std::fs::remove_dir_all(dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(BakeError::io(dir, e)),
        _ => Ok(()),
    }
}
