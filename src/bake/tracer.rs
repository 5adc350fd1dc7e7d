//! The seam between the bake driver and its backends.
//!
//! The driver owns the bounce scheme: which radiance cache each pass sees,
//! how passes combine, the direct/indirect split and the stats. A
//! [`Tracer`] only answers two questions about the scene it was built
//! for: the direct light of the punctual lights at every receiver, and one
//! pass, a radiance cache in and per-receiver sums out. The ray-bundle
//! tracer ([`super::bundle_tracer`]) and the texel-major CPU tracer
//! ([`super::cpu_tracer`]) implement it; passes that return sums rather
//! than finished lightmaps are also where split and partial bakes attach.
//!
//! A pass also hears its checkpoints ([`PassCheckpoints`]): it offers its
//! state (its accumulators, as named blobs) after every
//! [`CHECKPOINT_GRANULE`] directions the driver wants saved and at its end,
//! and starts from a saved state when one is given, so that a resumed bake
//! adds the same numbers in the same order as an uninterrupted one.

use serde::{Deserialize, Serialize};

use crate::bake::resolve::{DirectLight, PassSums};
use crate::bake::stats::{StageTimings, TracerReport};
use crate::bake::texels::TexelData;
use crate::error::Result;
use crate::scene::PunctualLight;
use crate::sky::Sky;
use crate::volume::IrradianceVolume;

/// One pass the driver asks for.
#[derive(Debug, Clone, Copy)]
pub struct PassRequest<'a> {
    /// Which pass of the bake: each has its own direction set.
    pub pass: u32,
    /// Directions (bundles, or rays per receiver) of this pass.
    pub directions: u32,
    /// Outgoing radiance per radiance-cache entry (see
    /// [`crate::bake::resolve::radiance_cache`]).
    pub cache: &'a [[f32; 4]],
    /// What rays that leave the scene see.
    pub sky: &'a Sky,
    /// Also gather the irradiance volume's probes (direct light included)
    /// in this pass.
    pub probes: bool,
    /// The cache is the whole outgoing light (not one more bounce of it):
    /// direct light reflected by glossy surfaces belongs to this pass.
    pub whole_light: bool,
}

/// A pass is traced in runs of this many directions (whether or not
/// anything is saved), and may be checkpointed between them: the same
/// runs in a resumed bake as in an uninterrupted one keep their sums
/// identical.
pub const CHECKPOINT_GRANULE: u32 = 64;

/// A pass's state after some of its directions: what a checkpoint keeps
/// and a resumed pass starts from.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PassState {
    pub directions_done: u32,
    /// The tracer's buffers, by name.
    pub buffers: Vec<(String, Vec<u8>)>,
}

impl PassState {
    /// Adds `value` as the buffer `name`.
    pub fn encode<T: Serialize>(&mut self, name: &str, value: &T) -> Result<()> {
        let bytes = bincode::serialize(value).map_err(|e| crate::error::BakeError::Output {
            path: crate::bake::checkpoint::CHECKPOINT_DIR.into(),
            message: format!("{name}: {e}"),
        })?;
        self.buffers.push((name.to_owned(), bytes));
        Ok(())
    }

    /// The buffer `name`, as [`PassState::encode`] added it.
    pub fn decode<T: serde::de::DeserializeOwned>(&self, name: &str) -> Result<T> {
        bincode::deserialize(self.buffer(name)?).map_err(|e| crate::error::BakeError::InvalidSetting {
            setting: "--resume",
            problem: format!("the checkpoint's {name}: {e}; bake without --resume to start over"),
        })
    }

    /// The buffer named `name`.
    pub fn buffer(&self, name: &str) -> Result<&[u8]> {
        self.buffers.iter().find(|(n, _)| n == name).map(|(_, b)| b.as_slice()).ok_or_else(|| {
            crate::error::BakeError::InvalidSetting {
                setting: "--resume",
                problem: format!("the checkpoint lacks the buffer '{name}'; bake without --resume to start over"),
            }
        })
    }
}

/// Where a pass resumes and what it saves.
pub trait PassCheckpoints {
    /// The state this pass resumes from, if a checkpoint holds one.
    fn resume(&mut self) -> Result<Option<PassState>>;
    /// Whether to save the state after `directions_done` of the pass's
    /// directions (always at its end).
    fn wants(&mut self, directions_done: u32) -> bool;
    fn save(&mut self, state: PassState) -> Result<()>;
}

/// A bake without checkpoints.
pub struct NoCheckpoints;

impl PassCheckpoints for NoCheckpoints {
    fn resume(&mut self) -> Result<Option<PassState>> {
        Ok(None)
    }
    fn wants(&mut self, _: u32) -> bool {
        false
    }
    fn save(&mut self, _: PassState) -> Result<()> {
        Ok(())
    }
}

/// A backend of the bake driver.
pub trait Tracer {
    /// The direct light of every punctual light at every receiver.
    fn direct_light(&mut self, timings: &mut StageTimings) -> Result<DirectLight>;

    /// Adds point lights after the direct light (the lit surfaces sampled
    /// for their first bounce, `bounce_lights.rs`): their light at every
    /// receiver. The passes that gather probes light them too, and glossy
    /// surfaces reflect it with the direct light.
    fn add_lights(
        &mut self,
        texels: &TexelData,
        lights: &[PunctualLight],
        timings: &mut StageTimings,
    ) -> Result<DirectLight>;

    /// One pass: every receiver gathers the radiance its rays meet on
    /// surfaces that emit and reflect `request.cache`. `progress` hears
    /// how many of the pass's directions are done; `checkpoints` says where
    /// the pass resumes and takes its states.
    fn trace_pass(
        &mut self,
        request: &PassRequest<'_>,
        timings: &mut StageTimings,
        checkpoints: &mut dyn PassCheckpoints,
        progress: &mut dyn FnMut(u64),
    ) -> Result<PassSums>;

    /// The irradiance volume, from the last pass that gathered probes.
    fn volume(&mut self) -> Result<Option<IrradianceVolume>>;

    /// Ends the tracer's work and says what it ran on and did.
    fn finish(self: Box<Self>, timings: &mut StageTimings) -> Result<TracerReport>;
}
