//! The texel gather: the consumer of bundle passes that lights the
//! receivers (lightmap texels and the vertices of meshes without one).
//!
//! It owns `gather.comp`, the receivers' footprint samples and two
//! accumulators: one for the bundle light of the current pass (cleared
//! each pass, resolved by the driver, with the pass's cosine weights) and
//! one for direct light from the punctual lights (gathered once); for
//! directional lightmaps, two more of the radiance's moments, the same way.
//! Each pass dispatches one invocation per receiver,
//! `BundlePush::texel_count` of them.

use std::sync::Arc;

use glam::Vec3;

use crate::bake::bundle_tracer::Gather;
use crate::bake::memory::{BufferUse, MemoryEntry};
use crate::bake::resolve::{DirectLight, PassSums, RadianceMoments};
use crate::bake::texels::TexelData;
use crate::bake::tracer::PassState;
use crate::error::Result;
use crate::gpu::interface::BundlePush;
use crate::gpu::{shaders, shared, Buffer, CommandRecorder, ComputePipeline, Device, PipelineLayout, Submitter};

/// The texel gather's buffers.
#[derive(Debug, Clone)]
pub struct TexelGatherMemory {
    pub samples: MemoryEntry,
    pub accumulators: MemoryEntry,
    pub direct_accumulators: MemoryEntry,
    pub cosine_weights: MemoryEntry,
    /// Empty unless the bake is directional.
    pub directional_accumulators: MemoryEntry,
    /// Empty unless the bake is directional or reflects direct light
    /// through the transfer atlas.
    pub direct_directional_accumulators: MemoryEntry,
    pub accumulator_readback: MemoryEntry,
    /// Whether the bake is directional.
    pub directional: bool,
    /// Whether the light passes gather their moments.
    pub direct_moments: bool,
}

impl TexelGatherMemory {
    /// `directional`: SH lightmaps; `direct_moments`: the light passes'
    /// moments too (the transfer atlas reflects them).
    pub fn new(texels: &TexelData, directional: bool, direct_moments: bool) -> Self {
        let accumulator_bytes = texels.receivers.len() as u64 * u64::from(shared::ACCUMULATOR_BYTES);
        let moment_bytes = |on: bool| {
            if on {
                texels.receivers.len() as u64 * u64::from(shared::DIRECTIONAL_ACCUMULATOR_BYTES)
            } else {
                0
            }
        };
        let accumulators =
            |name, on: bool| MemoryEntry::new(name, "accumulators", moment_bytes(on), BufferUse::Storage);
        let sample_bytes = texels.receivers.samples.len() as u64 * u64::from(shared::TEXEL_SAMPLE_BYTES);
        TexelGatherMemory {
            samples: MemoryEntry::new("texel samples", "texel data", sample_bytes, BufferUse::Storage),
            accumulators: MemoryEntry::new("accumulators", "accumulators", accumulator_bytes, BufferUse::Storage),
            direct_accumulators: MemoryEntry::new(
                "direct accumulators",
                "accumulators",
                accumulator_bytes,
                BufferUse::Storage,
            ),
            cosine_weights: MemoryEntry::new(
                "cosine weights",
                "accumulators",
                texels.receivers.len() as u64 * u64::from(shared::COSINE_WEIGHT_BYTES),
                BufferUse::Storage,
            ),
            directional,
            direct_moments: directional || direct_moments,
            directional_accumulators: accumulators("moment accumulators", directional),
            direct_directional_accumulators: accumulators("direct moments", directional || direct_moments),
            accumulator_readback: MemoryEntry::new(
                "accumulator readback",
                "readback",
                accumulator_bytes,
                BufferUse::Readback,
            ),
        }
    }

    /// The device-local entries, then the host-visible one.
    pub fn entries(&self) -> Vec<MemoryEntry> {
        vec![
            self.samples.clone(),
            self.accumulators.clone(),
            self.direct_accumulators.clone(),
            self.cosine_weights.clone(),
            self.directional_accumulators.clone(),
            self.direct_directional_accumulators.clone(),
        ]
    }
}

/// `gather.comp` and its buffers.
pub struct TexelGather {
    pipeline: ComputePipeline,
    accumulators: Buffer,
    direct_accumulators: Buffer,
    cosine_weights: Buffer,
    directional_accumulators: Buffer,
    direct_directional_accumulators: Buffer,
    samples: Buffer,
    receivers: usize,
    directional: bool,
    direct_moments: bool,
}

impl TexelGather {
    /// Allocates the buffers of `memory`, uploads the receivers' samples
    /// and builds the pipeline on `layout`.
    pub fn new(
        device: &Arc<Device>,
        submitter: &mut Submitter,
        layout: &PipelineLayout,
        memory: &TexelGatherMemory,
        texels: &TexelData,
    ) -> Result<Self> {
        let samples = Buffer::new(device, memory.samples.buffer_desc())?;
        submitter.upload(&samples, bytemuck::cast_slice(&texels.receivers.samples))?;
        Ok(TexelGather {
            pipeline: ComputePipeline::new(device, layout, shaders::GATHER_COMP)?,
            accumulators: Buffer::new(device, memory.accumulators.buffer_desc())?,
            direct_accumulators: Buffer::new(device, memory.direct_accumulators.buffer_desc())?,
            cosine_weights: Buffer::new(device, memory.cosine_weights.buffer_desc())?,
            directional_accumulators: Buffer::new(device, memory.directional_accumulators.buffer_desc())?,
            direct_directional_accumulators: Buffer::new(device, memory.direct_directional_accumulators.buffer_desc())?,
            samples,
            receivers: texels.receivers.len(),
            directional: memory.directional,
            direct_moments: memory.direct_moments,
        })
    }

    pub fn receivers(&self) -> u32 {
        self.receivers as u32
    }

    /// Zeroes the bundle-light accumulators before a pass.
    pub fn clear(&self, recorder: &mut CommandRecorder<'_>) {
        recorder.fill(&self.accumulators, 0);
        recorder.fill(&self.cosine_weights, 0);
        if self.directional {
            recorder.fill(&self.directional_accumulators, 0);
        }
    }

    /// The bundle-light accumulators of a pass so far, into `state`.
    pub fn save(&self, submitter: &mut Submitter, state: &mut PassState) -> Result<()> {
        for (name, buffer) in self.pass_buffers() {
            state.buffers.push((name.into(), submitter.download(buffer)?));
        }
        Ok(())
    }

    /// The accumulators `state` saved, back on the device.
    pub fn restore(&self, submitter: &mut Submitter, state: &PassState) -> Result<()> {
        for (name, buffer) in self.pass_buffers() {
            submitter.upload(buffer, state.buffer(name)?)?;
        }
        Ok(())
    }

    /// The buffers a pass accumulates into, by checkpoint name.
    fn pass_buffers(&self) -> Vec<(&'static str, &Buffer)> {
        let mut buffers = vec![("accumulators", &self.accumulators), ("cosine weights", &self.cosine_weights)];
        if self.directional {
            buffers.push(("directional accumulators", &self.directional_accumulators));
        }
        buffers
    }

    /// Zeroes the direct-light accumulators before the light passes.
    pub fn clear_direct(&self, recorder: &mut CommandRecorder<'_>) {
        recorder.fill(&self.direct_accumulators, 0);
        if self.direct_moments {
            recorder.fill(&self.direct_directional_accumulators, 0);
        }
    }

    /// The moments of a directional accumulator buffer, or `None` when the
    /// bake is not directional.
    fn moments(&self, submitter: &mut Submitter, buffer: &Buffer) -> Result<Option<Vec<RadianceMoments>>> {
        if !self.directional {
            return Ok(None);
        }
        let bytes = submitter.download(buffer)?;
        let sums: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        Ok(Some(sums.chunks_exact(4).take(self.receivers).map(RadianceMoments::from_accumulators).collect()))
    }

    /// The resolve step: a pass's sums over `directions` bundles, each a
    /// hemisphere sample weighted by its cosine, with the cosine weights
    /// that normalize them.
    pub fn pass_sums(&self, submitter: &mut Submitter, directions: u32) -> Result<PassSums> {
        let bytes = submitter.download(&self.accumulators)?;
        let sums: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        let bytes = submitter.download(&self.cosine_weights)?;
        let cosine_weights: &[f32] = bytemuck::cast_slice(&bytes);
        Ok(PassSums {
            sums: sums[..self.receivers].to_vec(),
            weight: std::f32::consts::TAU / directions.max(1) as f32,
            cosine_weights: Some(cosine_weights[..self.receivers].to_vec()),
            samples: directions,
            moments: self.moments(submitter, &self.directional_accumulators)?,
        })
    }

    /// The direct light gathered by the light passes.
    pub fn direct_light(&self, submitter: &mut Submitter) -> Result<DirectLight> {
        let bytes = submitter.download(&self.direct_accumulators)?;
        let sums: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        Ok(DirectLight {
            irradiance: sums[..self.receivers].iter().map(|a| Vec3::new(a[0], a[1], a[2])).collect(),
            moments: self.moments(submitter, &self.direct_directional_accumulators)?,
        })
    }
}

impl Gather for TexelGather {
    fn bindings(&self) -> Vec<(u32, &Buffer)> {
        vec![
            (shared::BINDING_TEXEL_SAMPLES, &self.samples),
            (shared::BINDING_ACCUMULATORS, &self.accumulators),
            (shared::BINDING_DIRECT_ACCUMULATORS, &self.direct_accumulators),
            (shared::BINDING_COSINE_WEIGHTS, &self.cosine_weights),
            (shared::BINDING_DIRECTIONAL_ACCUMULATORS, &self.directional_accumulators),
            (shared::BINDING_DIRECT_DIRECTIONAL_ACCUMULATORS, &self.direct_directional_accumulators),
        ]
    }

    fn pipeline(&self) -> &ComputePipeline {
        &self.pipeline
    }

    fn invocations(&self, push: &BundlePush) -> u32 {
        push.texel_count
    }
}
