//! The texel gather: the consumer of bundle passes that lights the
//! receivers (lightmap texels and the vertices of meshes without one).
//!
//! It owns `gather.comp`, the receivers' footprint samples and two
//! accumulators: one for the bundle light of the current pass (cleared
//! each pass, resolved by the driver, with the pass's cosine weights) and
//! one for direct light from the punctual lights (gathered once); for
//! directional lightmaps, two more of the radiance's moments, the same way.
//! Each pass dispatches one invocation per receiver,
//! `BundlePush::texel_count` of them, in workgroups of
//! `GATHER_WORKGROUP_SIZE` consecutive receivers, which are listed by
//! 8 × 8 blocks of their lightmap (`crate::bake::texels`), so that a
//! workgroup is a square of its chart.
//!
//! lavapipe (Mesa 22) runs both sides of every branch, masked, however
//! uniform its condition; only loops end early. So a pipeline that held
//! every kind of pass would pay, in every pass, for the code of the others.
//! `gather.comp` takes the bits of `BundlePush::mode` that a bake fixes
//! per kind of pass (`SPECIALIZED_MODE_BITS`) from a specialization
//! constant, and there is one pipeline per kind of pass the bake runs
//! (directions, suns, point-light faces), each compiled with only its own
//! code: on the Cornell box the direction passes' gather took 25% less
//! time, with the same lightmaps to the bit.
//!
//! For the same reason a receiver that leaves at once, being in another
//! tile, costs about as much as one that gathers. Where a direction is
//! split into tiles, a tile pass's receivers are mostly in other tiles; so
//! the host bounds each workgroup's samples by a box once, and for each
//! orthographic tile pass lists the workgroups whose box reaches within two
//! pixels of the tile; only those are dispatched
//! (`MODE_FLAG_LISTED_GROUPS`, the list in a host-visible buffer, one
//! region per pass of a submission). A workgroup left out holds no receiver
//! whose pixel lies within one pixel of the tile, the most the gather's
//! 3 × 3 search reaches, so the lightmaps are the same to the bit. In the
//! same way a point light's cube-face pass lists the workgroups whose box
//! reaches into its face: a receiver gathers only from the face its sample
//! lies in (on the Cornell box, whose emitter samples are point lights, the
//! faces run 24% of the light passes' workgroups; every face's box test is
//! exact but for float rounding, and the list holds every workgroup with a
//! sample in the face); where the face is tiled too, of those, the ones
//! whose box, projected from the light, reaches within two pixels of the
//! tile (a box with a corner behind the light, always).
//!
//! Being glossy is data, so a pass that writes the transfer atlas would run
//! its code, masked, for every receiver. In those passes the workgroups
//! without a glossy receiver are listed apart and dispatched with a
//! pipeline built without the transfer (on the Cornell box, 3 498 glossy
//! receivers of 79 473), the others with the transfer's: the same
//! lightmaps to the bit.
//!
//! The same again for junctions: a direction pass's workgroups none of
//! whose samples has a surface near (no edge clearance,
//! `crate::bake::edge_clearance`) are listed apart and dispatched with a
//! pipeline built without the junctions' code (`MODE_FLAG_NO_JUNCTIONS`:
//! the search for a clear crossing, and the limiting surface's light read
//! from a second list). On the indoor suite's hall, 28% of the workgroups
//! hold a junction; without the split, reading that light made its
//! direction gathers 25% slower, with it 9%.

use std::sync::Arc;

use glam::Vec3;

use crate::bake::bundle_tracer::Gather;
use crate::bake::memory::{BufferUse, MemoryEntry};
use crate::bake::resolve::{DirectLight, PassSums, RadianceMoments};
use crate::bake::screen::{ortho_screen_box, point_face_screen_box};
use crate::bake::texels::{TexelData, SAMPLES_PER_TEXEL};
use crate::bake::tracer::PassState;
use crate::error::Result;
use crate::gpu::interface::{BundlePush, GlossyReceiver, TexelSample};
use crate::gpu::{
    shaders, shared, Buffer, CommandRecorder, ComputePipeline, DescriptorSet, Device, PipelineLayout, Submitter,
    TexelView,
};
use crate::scene::bounds_of;

/// The texel gather's buffers.
#[derive(Debug, Clone)]
pub struct TexelGatherMemory {
    pub samples: MemoryEntry,
    /// A word per sample (`TexelData::overhangs`).
    pub overhangs: MemoryEntry,
    pub accumulators: MemoryEntry,
    pub direct_accumulators: MemoryEntry,
    pub cosine_weights: MemoryEntry,
    /// Empty unless the bake is directional.
    pub directional_accumulators: MemoryEntry,
    /// Empty unless the bake is directional or reflects direct light
    /// through the transfer atlas.
    pub direct_directional_accumulators: MemoryEntry,
    pub accumulator_readback: MemoryEntry,
    /// The workgroups each tile pass of a submission runs.
    pub groups: MemoryEntry,
    /// Whether the bake is directional.
    pub directional: bool,
    /// Whether the light passes gather their moments.
    pub direct_moments: bool,
}

impl TexelGatherMemory {
    /// `directional`: SH lightmaps; `direct_moments`: the light passes'
    /// moments too (the transfer atlas reflects them).
    /// `passes_per_submit`: the most tile passes one submission records.
    pub fn new(texels: &TexelData, directional: bool, direct_moments: bool, passes_per_submit: u32) -> Self {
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
        let group_bytes = u64::from(workgroups(texels.receivers.len())) * u64::from(passes_per_submit.max(1)) * 4;
        TexelGatherMemory {
            samples: MemoryEntry::new("texel samples", "texel data", sample_bytes, BufferUse::StorageTexels),
            overhangs: MemoryEntry::new(
                "sample overhangs",
                "texel data",
                texels.receivers.samples.len() as u64 * 4,
                BufferUse::Storage,
            ),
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
            groups: MemoryEntry::new("gather workgroups", "texel data", group_bytes, BufferUse::HostStorage),
        }
    }

    /// The device-local entries, then the host-visible one.
    pub fn entries(&self) -> Vec<MemoryEntry> {
        vec![
            self.samples.clone(),
            self.overhangs.clone(),
            self.accumulators.clone(),
            self.direct_accumulators.clone(),
            self.cosine_weights.clone(),
            self.directional_accumulators.clone(),
            self.direct_directional_accumulators.clone(),
        ]
    }
}

/// Workgroups over `receivers`.
fn workgroups(receivers: usize) -> u32 {
    (receivers as u32).div_ceil(shared::GATHER_WORKGROUP_SIZE)
}

/// The box (min, max) around the samples of each workgroup's receivers.
/// A box, not a sphere: a workgroup is often a run of texels along one
/// line, and a box's shadow on a screen axis stays as thin.
fn workgroup_boxes(samples: &[TexelSample], receivers: usize) -> Vec<(Vec3, Vec3)> {
    let per_group = (shared::GATHER_WORKGROUP_SIZE * shared::SAMPLES_PER_TEXEL) as usize;
    samples[..receivers * shared::SAMPLES_PER_TEXEL as usize]
        .chunks(per_group)
        .map(|group| bounds_of(group.iter().map(|s| Vec3::from_slice(&s.position[..3]))))
        .collect()
}

/// Per workgroup, whether any of its receivers reflects through the
/// transfer atlas.
fn glossy_workgroups(texels: &TexelData) -> Vec<bool> {
    let Some(lobes) = texels.glossy_lobes.as_deref() else {
        return vec![false; workgroups(texels.receivers.len()) as usize];
    };
    let glossy = |group: &[GlossyReceiver]| group.iter().any(|g| g.model != shared::GLOSSY_NONE);
    lobes[..texels.receivers.len()].chunks(shared::GATHER_WORKGROUP_SIZE as usize).map(glossy).collect()
}

/// Whether some workgroups are of a kind and some are not: only then do
/// its passes list the two apart.
fn mixed(kinds: &[bool]) -> bool {
    kinds.contains(&false) && kinds.contains(&true)
}

/// Per workgroup, whether any of its receivers' samples has a surface
/// near (an edge clearance, `TexelSample::edge`).
fn junction_workgroups(texels: &TexelData) -> Vec<bool> {
    let samples = &texels.receivers.samples[..texels.receivers.len() * SAMPLES_PER_TEXEL];
    let near = |group: &[TexelSample]| group.iter().any(|s| s.edge[3] > 0.0);
    samples.chunks(shared::GATHER_WORKGROUP_SIZE as usize * SAMPLES_PER_TEXEL).map(near).collect()
}

/// The workgroups a tile pass's gather dispatches at once: a region of
/// the list (first entry, count), or all of them.
#[derive(Debug, Clone, Copy)]
pub struct GroupRun {
    pub region: Option<(u32, u32)>,
    /// Dispatched with the pipeline built without the transfer: none of
    /// its workgroups has a glossy receiver.
    pub plain: bool,
    /// Dispatched with the pipeline built without the junctions' code:
    /// none of its workgroups' samples has a surface near.
    pub no_junctions: bool,
}

/// Texel-gather workgroups the passes ran.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct GatherWorkgroups {
    /// Workgroups dispatched.
    pub run: u64,
    /// Of those, the ones that ran the transfer atlas's code.
    pub transfer: u64,
    /// Workgroups of every pass: what running all in every pass would be.
    pub of: u64,
}

/// Whether a box seen by the tile pass `push` (orthographic or a
/// point-light face) reaches within `margin` pixels of its tile.
fn box_near_tile(push: &BundlePush, (lo, hi): (Vec3, Vec3), margin: f32) -> bool {
    let screen_box = if push.mode & shared::MODE_MASK == shared::MODE_POINT_FACE {
        point_face_screen_box(push, lo, hi)
    } else {
        Some(ortho_screen_box(push, lo, hi))
    };
    let Some((first, last)) = screen_box else {
        return true;
    };
    let resolution = push.virtual_resolution as f32;
    (0..2).all(|k| {
        let (start, end) = (push.tile_origin[k] as f32, (push.tile_origin[k] + push.tile_extent[k]) as f32);
        last[k] * resolution + margin >= start && first[k] * resolution - margin <= end
    })
}

/// Whether some point of a box may lie in the cube face of point-light
/// pass `push` (`light_cube_face` in glsl/lights.glsl: the points whose
/// coordinate along the face's view axis is the largest in magnitude of
/// the cube's three, and positive). The box is taken in the face's frame
/// as the bounds of its corners there: exact for a cube square to the
/// box's axes, where the coordinates vary independently, and larger than
/// the box where the cube is turned, never smaller; but for a margin of
/// float rounding at the face's edges.
fn box_in_cube_face(push: &BundlePush, (lo, hi): (Vec3, Vec3)) -> bool {
    let light = Vec3::from_slice(&push.center_radius[..3]);
    let axes = [push.axis_u, push.axis_v, push.axis_d].map(|a| Vec3::from_slice(&a[..3]));
    let (mut face_lo, mut face_hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for corner in 0..8 {
        let p = Vec3::select(glam::BVec3::new(corner & 1 != 0, corner & 2 != 0, corner & 4 != 0), hi, lo) - light;
        let q = Vec3::new(p.dot(axes[0]), p.dot(axes[1]), p.dot(axes[2]));
        (face_lo, face_hi) = (face_lo.min(q), face_hi.max(q));
    }
    let margin = 1e-4 * face_lo.abs().max(face_hi.abs()).max_element();
    let nearest =
        |k: usize| if face_lo[k] <= 0.0 && face_hi[k] >= 0.0 { 0.0 } else { face_lo[k].abs().min(face_hi[k].abs()) };
    (0..2).all(|k| face_hi.z + margin >= nearest(k))
}

/// The name of the gather pipeline specialized for the mode bits `bits`.
fn pipeline_name(bits: u32) -> String {
    let mode = match bits & shared::MODE_MASK {
        shared::MODE_SAMPLE => "directions",
        shared::MODE_DIRECTIONAL => "suns",
        _ => "point-light faces",
    };
    let flags = [(shared::MODE_FLAG_DIRECTIONAL, ", moments"), (shared::MODE_FLAG_GLOSSY, ", transfer atlas")];
    let flags: String = flags.iter().filter(|f| bits & f.0 != 0).map(|f| f.1).collect();
    format!("gather.comp ({mode}{flags})")
}

/// `gather.comp` and its buffers.
pub struct TexelGather {
    /// One pipeline per kind of pass, by its mode's specialized bits.
    pipelines: Vec<(u32, ComputePipeline)>,
    accumulators: Buffer,
    direct_accumulators: Buffer,
    cosine_weights: Buffer,
    directional_accumulators: Buffer,
    direct_directional_accumulators: Buffer,
    /// The samples as vec4 texels, the gather's view of them.
    sample_texels: TexelView,
    /// The receivers' samples, read only through `sample_texels`.
    _samples: Buffer,
    /// A word per sample: the directions over it where something stands
    /// near, which the light passes' lit-neighbour rule does not serve.
    overhangs: Buffer,
    /// The workgroups of each pass of a submission, one region per pass.
    groups: Buffer,
    boxes: Vec<(Vec3, Vec3)>,
    /// Per workgroup, whether any of its receivers has a glossy lobe.
    glossy_groups: Vec<bool>,
    /// Per workgroup, whether any of its receivers' samples has a surface
    /// near.
    junction_groups: Vec<bool>,
    list_workgroups: bool,
    workgroups_run: GatherWorkgroups,
    receivers: usize,
    directional: bool,
    direct_moments: bool,
}

impl TexelGather {
    /// Allocates the buffers of `memory` and uploads the receivers'
    /// samples; `list_workgroups`: passes run only the workgroups they need,
    /// the ones without a glossy receiver apart where the pass writes the
    /// transfer atlas (the module doc). The pipelines come from
    /// [`TexelGather::build_pipelines`].
    pub fn new(
        device: &Arc<Device>,
        submitter: &mut Submitter,
        memory: &TexelGatherMemory,
        texels: &TexelData,
        list_workgroups: bool,
    ) -> Result<Self> {
        let samples = Buffer::new(device, memory.samples.buffer_desc())?;
        submitter.upload(&samples, bytemuck::cast_slice(&texels.receivers.samples))?;
        let sample_texels = TexelView::vec4s(device, &samples)?;
        let overhangs = Buffer::new(device, memory.overhangs.buffer_desc())?;
        // The bake measures the edge clearance, overhangs included, before
        // it builds the bundles' tracer (`run` in src/bake/mod.rs).
        assert_eq!(texels.overhangs.len(), texels.receivers.samples.len(), "overhangs measured for every sample");
        submitter.upload(&overhangs, bytemuck::cast_slice(&texels.overhangs))?;
        Ok(TexelGather {
            pipelines: Vec::new(),
            accumulators: Buffer::new(device, memory.accumulators.buffer_desc())?,
            direct_accumulators: Buffer::new(device, memory.direct_accumulators.buffer_desc())?,
            cosine_weights: Buffer::new(device, memory.cosine_weights.buffer_desc())?,
            directional_accumulators: Buffer::new(device, memory.directional_accumulators.buffer_desc())?,
            direct_directional_accumulators: Buffer::new(device, memory.direct_directional_accumulators.buffer_desc())?,
            sample_texels,
            _samples: samples,
            overhangs,
            groups: Buffer::new(device, memory.groups.buffer_desc())?,
            boxes: workgroup_boxes(&texels.receivers.samples, texels.receivers.len()),
            glossy_groups: glossy_workgroups(texels),
            junction_groups: junction_workgroups(texels),
            list_workgroups,
            workgroups_run: GatherWorkgroups::default(),
            receivers: texels.receivers.len(),
            directional: memory.directional,
            direct_moments: memory.direct_moments,
        })
    }

    pub fn receivers(&self) -> u32 {
        self.receivers as u32
    }

    /// Builds on `layout` a pipeline for each kind of pass among
    /// `pass_modes`, the `BundlePush::mode` of every pass the bake runs,
    /// specialized for its `SPECIALIZED_MODE_BITS`; and where transfer
    /// passes run the workgroups without a glossy receiver apart, one
    /// without the transfer for those; each reading the lists' nodes as
    /// `node_reads` (`BundleResources::node_reads_constant`) says.
    pub fn build_pipelines(
        &mut self,
        device: &Arc<Device>,
        layout: &PipelineLayout,
        pass_modes: impl Iterator<Item = u32>,
        node_reads: (u32, u32),
    ) -> Result<()> {
        let splits = self.splits_transfer();
        let splits_junctions = self.splits_junctions();
        let plain = |bits: u32| bits & !shared::MODE_FLAG_GLOSSY;
        let kinds = pass_modes.map(|mode| mode & shared::SPECIALIZED_MODE_BITS);
        let kinds = kinds.flat_map(|bits| if splits { vec![bits, plain(bits)] } else { vec![bits] });
        let kinds: Vec<u32> = kinds
            .flat_map(|bits| {
                if splits_junctions && bits & shared::MODE_MASK == shared::MODE_SAMPLE {
                    vec![bits, bits | shared::MODE_FLAG_NO_JUNCTIONS]
                } else {
                    vec![bits]
                }
            })
            .collect();
        for bits in kinds {
            if self.pipelines.iter().all(|p| p.0 != bits) {
                let constants = [(shared::SPECIALIZATION_BUNDLE_MODE, bits), node_reads];
                let pipeline = ComputePipeline::specialized(
                    device,
                    layout,
                    shaders::GATHER_COMP,
                    &pipeline_name(bits),
                    &constants,
                )?;
                self.pipelines.push((bits, pipeline));
            }
        }
        Ok(())
    }

    /// The texel views the gather binds, by binding number.
    pub fn texel_views(&self) -> Vec<(u32, &TexelView)> {
        vec![(shared::BINDING_TEXEL_SAMPLES, &self.sample_texels)]
    }

    /// Lists, for each of a submission's tile passes, the runs of
    /// workgroups its gather dispatches: in a tile pass of an orthographic
    /// screen, those that may gather from its tile; in a point light's
    /// cube-face pass, those whose box reaches into the face (and, tiled,
    /// may gather from its tile); in a pass
    /// that writes the transfer atlas, those without a glossy receiver
    /// apart, with the pipeline built without the transfer.
    pub fn list_workgroups(&mut self, pushes: &[BundlePush]) -> Result<Vec<Vec<GroupRun>>> {
        let all = self.boxes.len() as u32;
        let capacity = (self.groups.size() / 4) as u32;
        let mut list = Vec::new();
        let mut runs = Vec::with_capacity(pushes.len());
        let splits_transfer = self.splits_transfer();
        let splits_junctions = self.splits_junctions();
        for (slot, push) in pushes.iter().enumerate() {
            let mode = push.mode & shared::MODE_MASK;
            let tiled = push.tile_extent.iter().any(|&e| e < push.virtual_resolution);
            let by_tile = self.list_workgroups && tiled;
            let by_face = self.list_workgroups && mode == shared::MODE_POINT_FACE;
            let transfer = mode == shared::MODE_SAMPLE && push.mode & shared::MODE_FLAG_GLOSSY != 0;
            let by_lobe = splits_transfer && transfer;
            let by_junction = splits_junctions && mode == shared::MODE_SAMPLE;
            let first = slot as u32 * all;
            let pass_runs = if !(by_tile || by_face || by_lobe || by_junction) || first + all > capacity {
                vec![GroupRun { region: None, plain: false, no_junctions: false }]
            } else {
                list.resize(first as usize, 0);
                // Two pixels: the search's one, and one for rounding.
                let near = |g: u32| {
                    let group_box = self.boxes[g as usize];
                    (!by_tile || box_near_tile(push, group_box, 2.0)) && (!by_face || box_in_cube_face(push, group_box))
                };
                let lobes: &[bool] = if by_lobe { &[true, false] } else { &[false] };
                let junctions: &[bool] = if by_junction { &[true, false] } else { &[false] };
                let kinds =
                    lobes.iter().flat_map(|&plain| junctions.iter().map(move |&no_junctions| (plain, no_junctions)));
                kinds
                    .map(|(plain, no_junctions)| {
                        let start = list.len() as u32;
                        let kind = |g: u32| {
                            (!by_lobe || self.glossy_groups[g as usize] != plain)
                                && (!by_junction || self.junction_groups[g as usize] != no_junctions)
                        };
                        list.extend((0..all).filter(|&g| near(g) && kind(g)));
                        GroupRun { region: Some((start, list.len() as u32 - start)), plain, no_junctions }
                    })
                    .collect()
            };
            for run in &pass_runs {
                let count = u64::from(run.region.map_or(all, |(_, count)| count));
                self.workgroups_run.run += count;
                if transfer && !run.plain {
                    self.workgroups_run.transfer += count;
                }
            }
            self.workgroups_run.of += u64::from(all);
            runs.push(pass_runs);
        }
        if !list.is_empty() {
            self.groups.write(bytemuck::cast_slice(&list))?;
        }
        Ok(runs)
    }

    /// Whether transfer passes run the workgroups without a glossy
    /// receiver apart, with the pipeline built without the transfer.
    fn splits_transfer(&self) -> bool {
        self.list_workgroups && mixed(&self.glossy_groups)
    }

    /// Whether direction passes run the workgroups without a sample that
    /// has a surface near apart, with the pipeline built without the
    /// junctions' code.
    fn splits_junctions(&self) -> bool {
        self.list_workgroups && mixed(&self.junction_groups)
    }

    /// Workgroups the passes so far ran.
    pub fn workgroups_run(&self) -> GatherWorkgroups {
        self.workgroups_run
    }

    /// Records the gather of tile pass `push`, over the runs of workgroups
    /// [`TexelGather::list_workgroups`] made for it.
    pub fn record_listed(
        &self,
        recorder: &mut CommandRecorder<'_>,
        layout: &PipelineLayout,
        set: &DescriptorSet,
        push: &BundlePush,
        runs: &[GroupRun],
    ) {
        for run in runs {
            let mode = if run.plain { push.mode & !shared::MODE_FLAG_GLOSSY } else { push.mode };
            let mode = if run.no_junctions { mode | shared::MODE_FLAG_NO_JUNCTIONS } else { mode };
            match run.region {
                Some((_, 0)) => {}
                Some((first, count)) => {
                    let push = BundlePush { mode: mode | shared::MODE_FLAG_LISTED_GROUPS, ..*push };
                    recorder.dispatch_from(self.pipeline(&push), layout, set, bytemuck::bytes_of(&push), first, count);
                }
                None => self.record(recorder, layout, set, &BundlePush { mode, ..*push }),
            }
        }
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
            (shared::BINDING_ACCUMULATORS, &self.accumulators),
            (shared::BINDING_DIRECT_ACCUMULATORS, &self.direct_accumulators),
            (shared::BINDING_COSINE_WEIGHTS, &self.cosine_weights),
            (shared::BINDING_DIRECTIONAL_ACCUMULATORS, &self.directional_accumulators),
            (shared::BINDING_DIRECT_DIRECTIONAL_ACCUMULATORS, &self.direct_directional_accumulators),
            (shared::BINDING_GATHER_GROUPS, &self.groups),
            (shared::BINDING_OVERHANGS, &self.overhangs),
        ]
    }

    fn pipeline(&self, push: &BundlePush) -> &ComputePipeline {
        let bits = push.mode & shared::SPECIALIZED_MODE_BITS;
        let pipeline = self.pipelines.iter().find(|p| p.0 == bits);
        &pipeline.expect("TexelGather::build_pipelines had every pass the bake runs").1
    }

    fn invocations(&self, push: &BundlePush) -> u32 {
        push.texel_count
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bake::lights::LightCube;
    use crate::directions::light_cube_rotations;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    #[test]
    fn a_box_with_a_point_in_a_turned_cube_face_is_listed_for_that_face() {
        let light = Vec3::new(0.3, 1.2, -0.4);
        let mut rng = Pcg64::seed_from_u64(11);
        let (mut listed, mut skipped) = (0, 0);
        for cube in light_cube_rotations(6, 2, 0, None).into_iter().map(|r| LightCube::turned(r, 1.0)) {
            for face in 0..6 {
                let [u, v, d] = cube.face_axes(face);
                let push = BundlePush {
                    axis_u: u.extend(0.0).to_array(),
                    axis_v: v.extend(0.0).to_array(),
                    axis_d: d.extend(0.0).to_array(),
                    center_radius: light.extend(10.0).to_array(),
                    direction_index: face as u32,
                    mode: shared::MODE_POINT_FACE,
                    ..bytemuck::Zeroable::zeroed()
                };
                for _ in 0..200 {
                    let lo = Vec3::new(rng.random(), rng.random(), rng.random()) * 4.0 - 2.0;
                    let hi = lo + Vec3::new(rng.random(), rng.random(), rng.random()) * 0.6;
                    let in_face = (0..64).any(|_| {
                        let t = Vec3::new(rng.random(), rng.random(), rng.random());
                        cube.face_of(lo + (hi - lo) * t - light) == face
                    });
                    let kept = box_in_cube_face(&push, (lo, hi));
                    assert!(kept || !in_face, "face {face}: a box with a point in it was skipped");
                    (listed, skipped) = if kept { (listed + 1, skipped) } else { (listed, skipped + 1) };
                }
            }
        }
        // The turned faces still skip most boxes outside them.
        assert!(skipped > listed, "{listed} listed, {skipped} skipped");
    }
}
