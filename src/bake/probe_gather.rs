//! The probe gather: the consumer of bundle passes that bakes the
//! irradiance volume.
//!
//! It owns `probe.comp`, the probe positions and their SH accumulators.
//! Probes gather in the last pass only, when the fragments carry every
//! bounce, together with the direct-light passes of that pass; the resolve
//! step projects the sums to irradiance SH ([`IrradianceVolume::resolve`]).
//! Each pass dispatches `BundlePush::probe_count` invocations.

use std::sync::Arc;

use glam::Vec3;

use crate::bake::bundle_tracer::Gather;
use crate::bake::memory::{BufferUse, MemoryEntry};
use crate::bake::tracer::PassState;
use crate::error::Result;
use crate::gpu::interface::BundlePush;
use crate::gpu::{shaders, shared, Buffer, CommandRecorder, ComputePipeline, Device, PipelineLayout, Submitter};
use crate::volume::{IrradianceVolume, VolumeGrid};

/// The probe gather's buffers.
#[derive(Debug, Clone)]
pub struct ProbeGatherMemory {
    pub positions: MemoryEntry,
    pub accumulators: MemoryEntry,
}

impl ProbeGatherMemory {
    pub fn new(probes: usize) -> Self {
        let probes = probes as u64;
        ProbeGatherMemory {
            positions: MemoryEntry::new(
                "probe positions",
                "volume",
                probes * u64::from(shared::PROBE_POSITION_BYTES),
                BufferUse::Storage,
            ),
            accumulators: MemoryEntry::new(
                "probe accumulators",
                "volume",
                probes * u64::from(shared::PROBE_ACCUMULATOR_BYTES),
                BufferUse::Storage,
            ),
        }
    }

    pub fn entries(&self) -> Vec<MemoryEntry> {
        vec![self.positions.clone(), self.accumulators.clone()]
    }
}

/// `probe.comp` and its buffers.
/// The probes' buffer in a checkpoint.
const PROBE_ACCUMULATORS: &str = "probe accumulators";

pub struct ProbeGather {
    pipeline: ComputePipeline,
    accumulators: Buffer,
    positions: Buffer,
    grid: Option<VolumeGrid>,
}

impl ProbeGather {
    /// Allocates the buffers of `memory`, uploads the probe positions of
    /// `grid` (none: nothing to gather) and builds the pipeline, reading
    /// the lists' nodes as `node_reads` says.
    pub fn new(
        device: &Arc<Device>,
        submitter: &mut Submitter,
        layout: &PipelineLayout,
        memory: &ProbeGatherMemory,
        grid: Option<&VolumeGrid>,
        node_reads: (u32, u32),
    ) -> Result<Self> {
        let probes: Vec<[f32; 4]> = grid
            .map(VolumeGrid::positions)
            .unwrap_or_default()
            .iter()
            .map(|p: &Vec3| p.extend(1.0).to_array())
            .collect();
        let positions = Buffer::new(device, memory.positions.buffer_desc())?;
        submitter.upload(&positions, bytemuck::cast_slice(&probes))?;
        Ok(ProbeGather {
            pipeline: ComputePipeline::specialized(
                device,
                layout,
                shaders::PROBE_COMP,
                shaders::PROBE_COMP.name,
                &[node_reads],
            )?,
            accumulators: Buffer::new(device, memory.accumulators.buffer_desc())?,
            positions,
            grid: grid.cloned(),
        })
    }

    pub fn probes(&self) -> u32 {
        self.grid.as_ref().map_or(0, |g| g.probe_count() as u32)
    }

    /// Zeroes the accumulators before the pass that gathers probes.
    pub fn clear(&self, recorder: &mut CommandRecorder<'_>) {
        recorder.fill(&self.accumulators, 0);
    }

    /// The resolve step: the volume from sums over `directions` bundles.
    /// The probes' accumulators so far, into `state`.
    pub fn save(&self, submitter: &mut Submitter, state: &mut PassState) -> Result<()> {
        state.buffers.push((PROBE_ACCUMULATORS.into(), submitter.download(&self.accumulators)?));
        Ok(())
    }

    /// The accumulators `state` saved, back on the device.
    pub fn restore(&self, submitter: &mut Submitter, state: &PassState) -> Result<()> {
        submitter.upload(&self.accumulators, state.buffer(PROBE_ACCUMULATORS)?)
    }

    pub fn volume(&self, submitter: &mut Submitter, directions: u32) -> Result<Option<IrradianceVolume>> {
        let Some(grid) = &self.grid else {
            return Ok(None);
        };
        let bytes = submitter.download(&self.accumulators)?;
        let sums: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        Ok(Some(IrradianceVolume::resolve(grid.clone(), sums, directions)))
    }
}

impl Gather for ProbeGather {
    fn bindings(&self) -> Vec<(u32, &Buffer)> {
        vec![
            (shared::BINDING_PROBE_POSITIONS, &self.positions),
            (shared::BINDING_PROBE_ACCUMULATORS, &self.accumulators),
        ]
    }

    fn pipeline(&self, _push: &BundlePush) -> &ComputePipeline {
        &self.pipeline
    }

    fn invocations(&self, push: &BundlePush) -> u32 {
        push.probe_count
    }
}
