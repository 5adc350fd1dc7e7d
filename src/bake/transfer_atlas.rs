//! The transfer atlas on the device (see [`crate::bake::glossy`] and
//! `glsl/transfer_atlas.glsl`): the receivers' specular lobes, the atlas's
//! two halves over the radiance-cache layout, each pass's direction
//! order, which the gather needs to aim at the next direction, and each
//! glossy receiver's history of the radiance it met. A bake with
//! nothing glossy allocates them at their least and never reads them.

use std::sync::Arc;

use glam::Vec3;

use crate::bake::glossy::{history_slots, GLOSSY_WARM_UP};
use crate::bake::memory::{BufferUse, MemoryEntry};
use crate::bake::settings::BakeSettings;
use crate::bake::texels::TexelData;
use crate::bake::tracer::PassState;
use crate::error::Result;
use crate::gpu::interface::GlossyReceiver;
use crate::gpu::{shared, Buffer, CommandRecorder, Device, Submitter, TexelView};

/// The transfer atlas's buffers.
#[derive(Debug, Clone)]
pub struct TransferAtlasMemory {
    pub receivers: MemoryEntry,
    pub atlas: MemoryEntry,
    pub directions: MemoryEntry,
    pub history: MemoryEntry,
}

impl TransferAtlasMemory {
    pub fn new(texels: &TexelData, lobes: Option<&[GlossyReceiver]>, settings: &BakeSettings) -> Self {
        let entry = |name, bytes| MemoryEntry::new(name, "transfer atlas", bytes, BufferUse::Storage);
        let active = lobes.is_some();
        let (receivers, cache, directions) = if active {
            (
                texels.receivers.len() as u64,
                u64::from(texels.cache_len),
                u64::from(settings.directions) + GLOSSY_WARM_UP as u64 + 1,
            )
        } else {
            // One direction at least: a texel view is never empty.
            (0, 0, 1)
        };
        // One slot at least: a texel view is never empty.
        let history = lobes.map_or(0, history_slots).max(1);
        TransferAtlasMemory {
            history: MemoryEntry::new(
                "glossy history",
                "transfer atlas",
                u64::from(history) * u64::from(shared::GLOSSY_HISTORY_SLOT_BYTES),
                BufferUse::StorageTexels,
            ),
            receivers: entry("glossy receivers", receivers * u64::from(shared::GLOSSY_RECEIVER_BYTES)),
            atlas: entry("transfer atlas", 2 * cache * u64::from(shared::TRANSFER_ENTRY_BYTES)),
            directions: MemoryEntry::new(
                "pass directions",
                "transfer atlas",
                directions * u64::from(shared::PASS_DIRECTION_BYTES),
                BufferUse::StorageTexels,
            ),
        }
    }

    pub fn entries(&self) -> Vec<MemoryEntry> {
        vec![self.receivers.clone(), self.atlas.clone(), self.directions.clone(), self.history.clone()]
    }
}

/// The atlas's buffers in a checkpoint.
const ATLAS: &str = "transfer atlas";
const HISTORY: &str = "glossy history";

/// The atlas's buffers on the device.
pub struct TransferAtlas {
    receivers: Buffer,
    atlas: Buffer,
    /// The pass's directions as vec4 texels, the gather's view of them:
    /// every glossy receiver reads its whole history's directions for each
    /// direction of a pass (glsl/gather.comp says why texels).
    direction_texels: TexelView,
    /// The pass's directions, read only through `direction_texels`.
    directions: Buffer,
    /// The histories as texels of two words, the gather's view of them.
    history_texels: TexelView,
    history: Buffer,
    active: bool,
}

impl TransferAtlas {
    /// Allocates `memory` and uploads the lobes, when there are any.
    pub fn new(
        device: &Arc<Device>,
        submitter: &mut Submitter,
        memory: &TransferAtlasMemory,
        lobes: Option<&[GlossyReceiver]>,
    ) -> Result<Self> {
        let receivers = Buffer::new(device, memory.receivers.buffer_desc())?;
        if let Some(lobes) = lobes {
            submitter.upload(&receivers, bytemuck::cast_slice(lobes))?;
        }
        let directions = Buffer::new(device, memory.directions.buffer_desc())?;
        let history = Buffer::new(device, memory.history.buffer_desc())?;
        Ok(TransferAtlas {
            receivers,
            atlas: Buffer::new(device, memory.atlas.buffer_desc())?,
            direction_texels: TexelView::vec4s(device, &directions)?,
            directions,
            history_texels: TexelView::uvec2s_storage(device, &history)?,
            history,
            active: lobes.is_some(),
        })
    }

    /// Whether anything reflects through the atlas.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// A pass's direction order, and an empty atlas and history for it.
    pub fn start_pass(&self, submitter: &mut Submitter, directions: &[Vec3]) -> Result<()> {
        let mut entries: Vec<[f32; 4]> = directions.iter().map(|d| d.extend(1.0).to_array()).collect();
        entries.push([0.0; 4]);
        submitter.upload(&self.directions, bytemuck::cast_slice(&entries))?;
        let (atlas, history) = (&self.atlas, &self.history);
        submitter.submit("clear transfer atlas", |recorder: &mut CommandRecorder<'_>| {
            recorder.fill(atlas, 0);
            recorder.fill(history, 0);
            recorder.barrier();
            Ok(())
        })
    }

    /// The atlas and the histories so far, into `state`.
    pub fn save(&self, submitter: &mut Submitter, state: &mut PassState) -> Result<()> {
        state.buffers.push((ATLAS.into(), submitter.download(&self.atlas)?));
        state.buffers.push((HISTORY.into(), submitter.download(&self.history)?));
        Ok(())
    }

    /// The atlas and histories `state` saved, back on the device.
    pub fn restore(&self, submitter: &mut Submitter, state: &PassState) -> Result<()> {
        submitter.upload(&self.atlas, state.buffer(ATLAS)?)?;
        submitter.upload(&self.history, state.buffer(HISTORY)?)
    }

    pub fn bindings(&self) -> Vec<(u32, &Buffer)> {
        vec![(shared::BINDING_GLOSSY_RECEIVERS, &self.receivers), (shared::BINDING_TRANSFER_ATLAS, &self.atlas)]
    }

    /// The texel views the gather binds, by binding number.
    pub fn texel_views(&self) -> Vec<(u32, &TexelView)> {
        vec![
            (shared::BINDING_PASS_DIRECTIONS, &self.direction_texels),
            (shared::BINDING_GLOSSY_HISTORY, &self.history_texels),
        ]
    }
}
