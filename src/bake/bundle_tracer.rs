//! The ray-bundle tracer: the Vulkan backend of the bake driver.
//!
//! A pass is a list of pass templates (one per global direction, light
//! sample or light cube face), each traced by the [`TileQueue`] as tile
//! passes: **trace a bundle** (the bundle raster of [`BundleResources`]
//! fills the per-pixel lists) then every [`Gather`] reads the lists. Tile
//! passes are recorded in batches, one submission each, with GPU
//! timestamps around the raster and the gathers.
//!
//! One descriptor set holds every binding of `glsl/shared.glsl`; each
//! owner of buffers lists its own `(binding, buffer)` pairs by the shared
//! constants, and construction refuses a set that leaves a binding out or
//! binds one twice.

use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;

use crate::bake::bounce_lights::reserved_samples;
use crate::bake::far_rays::FarRays;
use crate::bake::fragment_prediction::FragmentPredictor;
use crate::bake::glossy::GLOSSY_WARM_UP;
use crate::bake::lights::{emitter_bundle_resolution, fine_light_passes, light_cubes, light_params, light_templates};
use crate::bake::memory::{BufferUse, MemoryEntry, MemoryPlan};
use crate::bake::probe_gather::{ProbeGather, ProbeGatherMemory};
use crate::bake::resolve::{DirectLight, PassSums};
use crate::bake::resources::{BundleMemory, BundleResources};
use crate::bake::screen::{screen_half_size, BundleScreen};
use crate::bake::settings::{BakeSettings, Directional};
use crate::bake::stats::{BundleStats, StageTimings, TracerReport};
use crate::bake::tessellation_check::{TessellationCheck, TessellationCheckMemory};
use crate::bake::texel_gather::{TexelGather, TexelGatherMemory};
use crate::bake::texels::TexelData;
use crate::bake::tile_queue::{PassCounts, PassFragments, TileQueue};
use crate::bake::tracer::{PassCheckpoints, PassRequest, PassState, Tracer, CHECKPOINT_GRANULE};
use crate::bake::transfer_atlas::{TransferAtlas, TransferAtlasMemory};
use crate::directions::{bundle_directions, bundle_frames, fixed_frames, BundleFrame};
use crate::error::{BakeError, Result};
use crate::gpu::interface::{BundlePush, GlossyReceiver, LightParams};
use crate::gpu::{
    shared, BindingKind, Buffer, CommandRecorder, ComputePipeline, DescriptorSet, DescriptorSetLayout, Device,
    Instance, PipelineLayout, Submitter, TimestampQueries,
};
use crate::scene::PunctualLight;
use crate::volume::IrradianceVolume;

/// A consumer of bundle passes: a compute pass that reads each tile pass's
/// lists, with the buffers it binds.
pub trait Gather {
    fn bindings(&self) -> Vec<(u32, &Buffer)>;
    /// The pipeline that gathers from the tile pass `push` describes.
    fn pipeline(&self, push: &BundlePush) -> &ComputePipeline;
    /// How many invocations gather from the tile pass `push` describes.
    fn invocations(&self, push: &BundlePush) -> u32;

    /// Records the gather of the tile pass `push` describes, if anyone
    /// gathers from it.
    fn record(
        &self,
        recorder: &mut CommandRecorder<'_>,
        layout: &PipelineLayout,
        set: &DescriptorSet,
        push: &BundlePush,
    ) {
        let groups = self.invocations(push).div_ceil(shared::GATHER_WORKGROUP_SIZE);
        if groups > 0 {
            recorder.dispatch(self.pipeline(push), layout, set, bytemuck::bytes_of(push), groups);
        }
    }
}

/// What each binding of the bake's set holds: the receivers' samples, the
/// radiance cache, the pass's directions and the pool's nodes are read as
/// texels
/// (glsl/gather.comp and glsl/radiance_cache.glsl say why), the glossy
/// receivers' histories, which the gather also writes, as a storage texel
/// buffer, the rest as storage buffers.
fn bake_binding_kind(binding: u32) -> BindingKind {
    let texels = [
        shared::BINDING_TEXEL_SAMPLES,
        shared::BINDING_RADIANCE_CACHE,
        shared::BINDING_PASS_DIRECTIONS,
        shared::BINDING_FRAGMENT_NODES,
        shared::BINDING_LIGHTS,
    ];
    if texels.contains(&binding) {
        BindingKind::UniformTexelBuffer
    } else if binding == shared::BINDING_GLOSSY_HISTORY {
        BindingKind::StorageTexelBuffer
    } else {
        BindingKind::StorageBuffer
    }
}

/// The pass number the sun bundles' frames are drawn for: none of the
/// bounce passes'.
const SUN_FRAMES_PASS: u32 = u32::MAX;

/// `push` looking along `d` through `frame`: its screen axes turned, its
/// centre moved by the grid offset, and its half-size grown by two ray
/// spacings so that the moved screen still covers the bounding sphere.
fn framed(d: Vec3, frame: &BundleFrame, push: BundlePush) -> BundlePush {
    let [x, y, z, radius] = push.center_radius;
    let grown = screen_half_size(radius, push.virtual_resolution);
    let spacing = 2.0 * grown / push.virtual_resolution as f32;
    let centre = Vec3::new(x, y, z) + (frame.u * frame.offset[0] + frame.v * frame.offset[1]) * spacing;
    BundlePush {
        axis_u: frame.u.extend(0.0).to_array(),
        axis_v: frame.v.extend(0.0).to_array(),
        axis_d: d.extend(0.0).to_array(),
        center_radius: centre.extend(grown).to_array(),
        ..push
    }
}

/// The ray grids of `directions` in pass `pass`: drawn from the seed, or
/// fixed where the settings turn the jitter off.
fn grid_frames(directions: &[Vec3], settings: &BakeSettings, pass: u32) -> Vec<BundleFrame> {
    if settings.jittered_grids {
        bundle_frames(directions, settings.seed, pass)
    } else {
        fixed_frames(directions)
    }
}

/// The memory a bundle bake plans: the raster's and each gather's.
struct BundleBakeMemory {
    bundles: BundleMemory,
    texels: TexelGatherMemory,
    probes: ProbeGatherMemory,
    tessellation_check: TessellationCheckMemory,
    atlas: TransferAtlasMemory,
}

impl BundleBakeMemory {
    fn new(
        texels: &TexelData,
        point_lights: usize,
        fine_light_passes: bool,
        screen: &BundleScreen,
        settings: &BakeSettings,
        lobes: Option<&[GlossyReceiver]>,
    ) -> Self {
        let probes = settings.volume.as_ref().map_or(0, |g| g.probe_count());
        BundleBakeMemory {
            bundles: BundleMemory::new(texels, point_lights, fine_light_passes, screen, settings),
            texels: TexelGatherMemory::new(
                texels,
                settings.directional == Directional::Sh1,
                lobes.is_some(),
                settings.directions_per_submit,
            ),
            atlas: TransferAtlasMemory::new(texels, lobes, settings),
            probes: ProbeGatherMemory::new(probes),
            tessellation_check: TessellationCheckMemory::new(texels),
        }
    }

    /// Every entry, device-local first; uploads go through one staging
    /// buffer at a time, as large as the largest upload.
    fn plan(&self) -> MemoryPlan {
        let mut entries = self.bundles.entries();
        entries.extend(self.texels.entries());
        entries.extend(self.probes.entries());
        entries.extend(self.tessellation_check.entries());
        entries.extend(self.atlas.entries());
        let uploads =
            [&self.bundles.vertices, &self.bundles.indices, &self.texels.samples, &self.bundles.radiance_cache];
        let largest_upload = uploads.iter().map(|e| e.bytes).max().unwrap_or(0);
        entries.push(MemoryEntry::new("largest staging upload", "staging", largest_upload, BufferUse::Staging));
        entries.push(self.texels.accumulator_readback.clone());
        entries.push(self.texels.groups.clone());
        entries.push(self.bundles.fragment_counts.clone());
        MemoryPlan::new(entries, self.bundles.pool.bytes)
    }
}

/// Everything on the device, in drop order.
struct BundleGpu {
    /// Dropped before the submitter's device work could use it again.
    timestamps: Option<TimestampQueries>,
    /// GPU seconds in bundle raster and in the gathers.
    gpu_seconds: (f64, f64),
    submitter: Submitter,
    texel_gather: TexelGather,
    probe_gather: ProbeGather,
    tessellation_check: TessellationCheck,
    transfer_atlas: TransferAtlas,
    resources: BundleResources,
    descriptor_set: DescriptorSet,
    pipeline_layout: PipelineLayout,
    _set_layout: DescriptorSetLayout,
}

impl BundleGpu {
    /// What a pass has accumulated after `directions_done` directions: the
    /// texel gather's buffers, the probes' when it gathers `probes`, and the
    /// transfer atlas's when it is active.
    fn save_pass(&mut self, directions_done: u32, probes: bool) -> Result<PassState> {
        let mut state = PassState { directions_done, buffers: Vec::new() };
        self.texel_gather.save(&mut self.submitter, &mut state)?;
        if probes {
            self.probe_gather.save(&mut self.submitter, &mut state)?;
        }
        if self.transfer_atlas.is_active() {
            self.transfer_atlas.save(&mut self.submitter, &mut state)?;
        }
        Ok(state)
    }

    /// The buffers [`BundleGpu::save_pass`] saved, back on the device.
    fn restore_pass(&mut self, state: &PassState, probes: bool) -> Result<()> {
        self.texel_gather.restore(&mut self.submitter, state)?;
        if probes {
            self.probe_gather.restore(&mut self.submitter, state)?;
        }
        if self.transfer_atlas.is_active() {
            self.transfer_atlas.restore(&mut self.submitter, state)?;
        }
        Ok(())
    }

    fn gathers(&self) -> [&dyn Gather; 2] {
        [&self.texel_gather, &self.probe_gather]
    }

    /// Records "trace a bundle" and every gather for each tile pass of a
    /// batch, submits, and returns what each pass appended (more than the
    /// pool's capacity: the pass overflowed and gathered nothing).
    fn trace_batch(&mut self, pushes: &[BundlePush]) -> Result<Vec<PassFragments>> {
        let Self {
            timestamps,
            gpu_seconds,
            submitter,
            texel_gather,
            probe_gather,
            resources,
            descriptor_set,
            pipeline_layout,
            ..
        } = self;
        let listed = texel_gather.list_workgroups(pushes)?;
        let (layout, set, resources) = (&*pipeline_layout, &*descriptor_set, &*resources);
        submitter.submit("trace bundles", |recorder| {
            let stamp = |recorder: &mut CommandRecorder<'_>, index: usize| {
                if let Some(queries) = timestamps.as_ref() {
                    recorder.timestamp(queries, index as u32);
                }
            };
            if let Some(queries) = timestamps.as_ref() {
                recorder.reset_timestamps(queries);
            }
            for (slot, push) in pushes.iter().enumerate() {
                recorder.begin_label("trace bundle");
                resources.record_clear_lists(recorder, push);
                stamp(recorder, slot * 3);
                resources.record_raster(recorder, layout, set, push);
                recorder.end_label();
                recorder.barrier();
                stamp(recorder, slot * 3 + 1);
                resources.record_count(recorder, slot);
                recorder.begin_label("gather");
                texel_gather.record_listed(recorder, layout, set, push, &listed[slot]);
                probe_gather.record(recorder, layout, set, push);
                recorder.end_label();
                recorder.barrier();
                stamp(recorder, slot * 3 + 2);
            }
            Ok(())
        })?;
        if let Some(queries) = timestamps.as_ref() {
            let ticks = queries.read(pushes.len() as u32 * 3)?;
            let seconds = |from: u64, to: u64| to.saturating_sub(from) as f64 * queries.period_ns * 1e-9;
            for t in ticks.chunks_exact(3) {
                gpu_seconds.0 += seconds(t[0], t[1]);
                gpu_seconds.1 += seconds(t[1], t[2]);
            }
        }
        resources.fragment_counts(pushes.len())
    }
}

/// Fragments over the direction passes of a bake.
#[derive(Debug, Default, Clone, Copy)]
struct FragmentTally {
    peak: u64,
    sum: u64,
    directions: u64,
}

/// The Vulkan backend.
pub struct BundleTracer<'a> {
    gpu: BundleGpu,
    device: Arc<Device>,
    instance: Arc<Instance>,
    queue: TileQueue,
    /// What every direction pass starts from.
    template: BundlePush,
    /// What every light pass starts from.
    light_template: BundlePush,
    light_templates: Vec<BundlePush>,
    /// The point lights in the lights buffer, those added included.
    light_params: Vec<LightParams>,
    /// A split bake's fine and coarse passes per direction.
    far_rays: Option<FarRays>,
    memory: MemoryPlan,
    fragments: FragmentTally,
    /// What "check tessellation" measured, when something tessellates.
    tessellation_difference: Option<f32>,
    screen: BundleScreen,
    /// Rays on a side of the bake's emitter samples' faces (0 without).
    emitter_bundle_resolution: u32,
    settings: &'a BakeSettings,
}

/// The point-light cubes the lights buffer has room for: the bake's
/// lights', and those of the samples of lit surfaces it may add
/// (`bounce_lights.rs`, one cube each).
fn light_room(texels: &TexelData, lights: &[PunctualLight], settings: &BakeSettings) -> usize {
    light_cubes(lights, settings, 0).len() + reserved_samples(settings, lights, texels) as usize
}

/// The lights buffer's words for the cubes of `lights`, the first of them
/// its `first`-th light.
fn lights_buffer_params(lights: &[PunctualLight], settings: &BakeSettings, first: usize) -> Vec<LightParams> {
    light_cubes(lights, settings, first).iter().map(|(light, cube)| light_params(light, cube)).collect()
}

/// The memory plan of a bundle bake of `texels`, without touching a device.
pub fn memory_plan(
    texels: &TexelData,
    lights: &[PunctualLight],
    screen: &BundleScreen,
    settings: &BakeSettings,
) -> MemoryPlan {
    let room = light_room(texels, lights, settings);
    let fine = fine_light_passes(lights, settings);
    BundleBakeMemory::new(texels, room, fine, screen, settings, texels.glossy_lobes.as_deref()).plan()
}

impl<'a> BundleTracer<'a> {
    /// Checks the memory plan (before touching the GPU, then against the
    /// device), and builds every buffer and pipeline of the bake.
    pub fn new(
        texels: &TexelData,
        lights: &[PunctualLight],
        mut screen: BundleScreen,
        settings: &'a BakeSettings,
    ) -> Result<Self> {
        let light_params = lights_buffer_params(lights, settings, 0);
        let lobes = texels.glossy_lobes.as_deref();
        let room = light_room(texels, lights, settings);
        let fine = fine_light_passes(lights, settings);
        let memory = BundleBakeMemory::new(texels, room, fine, &screen, settings, lobes);
        // The light passes' tiles are cut to the list heads planned here.
        let heads_side = screen.heads_side(fine);
        let plan = memory.plan();
        plan.check(settings.vram_budget_mib, None)?;
        let instance = Instance::new(settings.validate)?;
        let device = Device::new(instance.clone(), &settings.device)?;
        plan.check(settings.vram_budget_mib, Some(&device.info))?;
        // Light bundles as fine as the device rasterizes, and no coarser
        // than a direction's; as a direction's without a light to use them.
        screen.light_virtual_resolution = if fine {
            screen.light_virtual_resolution.min(device.info.max_screen()).max(screen.virtual_resolution())
        } else {
            screen.virtual_resolution()
        };

        let binding_numbers: Vec<u32> = (0..shared::BINDING_COUNT).collect();
        let binding_kinds: Vec<(u32, BindingKind)> =
            binding_numbers.iter().map(|&b| (b, bake_binding_kind(b))).collect();
        let set_layout = DescriptorSetLayout::new(&device, "bake bindings", &binding_kinds)?;
        let descriptor_set = DescriptorSet::new(&device, "bake bindings", &set_layout)?;
        let pipeline_layout =
            PipelineLayout::new(&device, "bake pipeline layout", &set_layout, shared::BUNDLE_PUSH_BYTES)?;
        let mut submitter = Submitter::new(&device, "bake")?;
        let virtual_resolution = screen.virtual_resolution();
        let resources = BundleResources::new(
            &device,
            &mut submitter,
            &pipeline_layout,
            &memory.bundles,
            texels,
            &light_params,
            virtual_resolution,
            settings.subgroup_append,
            settings.node_texels,
            !lights.is_empty(),
        )?;
        let transfer_atlas = TransferAtlas::new(&device, &mut submitter, &memory.atlas, lobes)?;
        let sample_mode = shared::MODE_SAMPLE
            | if settings.directional == Directional::Sh1 { shared::MODE_FLAG_DIRECTIONAL } else { 0 }
            | if transfer_atlas.is_active() { shared::MODE_FLAG_GLOSSY } else { 0 };
        // Light passes gather their moments for SH lightmaps and for the
        // atlas, which reflects them.
        let light_moments = settings.directional == Directional::Sh1 || transfer_atlas.is_active();
        let light_flags = if light_moments { shared::MODE_FLAG_DIRECTIONAL } else { 0 };
        let texel_gather = TexelGather::new(&device, &mut submitter, &memory.texels, texels, settings.list_workgroups)?;
        let probe_gather = ProbeGather::new(
            &device,
            &mut submitter,
            &pipeline_layout,
            &memory.probes,
            settings.volume.as_ref(),
            resources.node_reads_constant(),
        )?;
        let tessellation_check =
            TessellationCheck::new(&device, &mut submitter, &pipeline_layout, &memory.tessellation_check, texels)?;
        let mut gpu = BundleGpu {
            timestamps: TimestampQueries::new(&device, "stage timestamps", settings.directions_per_submit * 3)?,
            gpu_seconds: (0.0, 0.0),
            submitter,
            texel_gather,
            probe_gather,
            tessellation_check,
            transfer_atlas,
            resources,
            descriptor_set,
            pipeline_layout,
            _set_layout: set_layout,
        };
        let mut bindings = gpu.resources.bindings();
        bindings.extend(gpu.gathers().iter().flat_map(|g| g.bindings()));
        bindings.extend(gpu.tessellation_check.bindings());
        bindings.extend(gpu.transfer_atlas.bindings());
        let mut views = gpu.resources.texel_views();
        views.extend(gpu.texel_gather.texel_views());
        views.extend(gpu.transfer_atlas.texel_views());
        let mut bound: Vec<(u32, BindingKind)> = bindings
            .iter()
            .map(|b| (b.0, BindingKind::StorageBuffer))
            .chain(views.iter().map(|v| (v.0, v.1.kind)))
            .collect();
        bound.sort_unstable_by_key(|b| b.0);
        if bound != binding_kinds {
            return Err(BakeError::Gpu {
                resource: "bake bindings".into(),
                problem: format!(
                    "bound {bound:?}, but the layout has {binding_kinds:?} for the 0..{} of glsl/shared.glsl",
                    shared::BINDING_COUNT
                ),
            });
        }
        gpu.descriptor_set.write(&bindings, &views);

        let template = BundlePush {
            axis_u: [0.0; 4],
            axis_v: [0.0; 4],
            axis_d: [0.0; 4],
            center_radius: texels.center.extend(texels.radius).to_array(),
            light: [0.0; 4],
            virtual_resolution,
            node_capacity: memory.bundles.node_capacity() as u32,
            direction_index: 0,
            texel_count: gpu.texel_gather.receivers(),
            pool_address: gpu.resources.pool_address(),
            tile_origin: [0; 2],
            tile_extent: [virtual_resolution; 2],
            probe_count: 0,
            mode: sample_mode,
        };
        let light_template = BundlePush { mode: light_flags, ..template };
        let tessellation_difference = gpu.tessellation_check.run(
            &mut gpu.submitter,
            &gpu.pipeline_layout,
            &gpu.descriptor_set,
            &template,
            texels,
            &device.info.name,
        )?;
        let mut far_rays = texels.fine_bounds.filter(|_| settings.coarse_far_rays).map(|(lo, hi)| {
            // Probes gather from the fine passes.
            let bounds = match &settings.volume {
                Some(volume) => (lo.min(Vec3::from(volume.min)), hi.max(Vec3::from(volume.max))),
                None => (lo, hi),
            };
            FarRays::new(bounds, virtual_resolution, settings.proxy_scale)
        });
        // Every sun bundle gets its own turn and sub-ray offset of the ray
        // grid (lights.rs), drawn apart from the passes' frames.
        let light_templates =
            light_templates(lights, texels, settings, light_template, screen.light_virtual_resolution, 0);
        let sun_axes: Vec<Vec3> = light_templates
            .iter()
            .filter(|t| t.mode & shared::MODE_MASK == shared::MODE_DIRECTIONAL)
            .map(|t| Vec3::from_slice(&t.axis_d[..3]))
            .collect();
        let mut sun_frames = grid_frames(&sun_axes, settings, SUN_FRAMES_PASS).into_iter().zip(sun_axes);
        let light_templates = light_templates
            .into_iter()
            .flat_map(|t| {
                let sun = (t.mode & shared::MODE_MASK == shared::MODE_DIRECTIONAL).then(|| sun_frames.next()).flatten();
                let frame = |p: BundlePush| sun.as_ref().map_or(p, |(frame, d)| framed(*d, frame, p));
                match &mut far_rays {
                    Some(far) => far.split(t, frame),
                    None => vec![frame(t)],
                }
            })
            .collect::<Vec<BundlePush>>();
        let pass_modes = std::iter::once(template.mode).chain(light_templates.iter().map(|t| t.mode));
        let node_reads = gpu.resources.node_reads_constant();
        gpu.texel_gather.build_pipelines(&device, &gpu.pipeline_layout, pass_modes, node_reads)?;
        let queue = TileQueue {
            side: screen.resolution,
            light_side: heads_side,
            passes_per_submit: settings.directions_per_submit,
            capacity: memory.bundles.node_capacity(),
            pool_mib: settings.fragment_pool_mib,
            counts: PassCounts::default(),
            predictor: settings.predict_fragments.then(|| FragmentPredictor::new(&texels.vertices, &texels.indices)),
        };
        let emitter_bundle_resolution =
            emitter_bundle_resolution(lights, settings, screen.virtual_resolution(), screen.light_virtual_resolution);
        Ok(BundleTracer {
            gpu,
            device,
            instance,
            queue,
            template,
            light_template,
            light_templates,
            light_params,
            far_rays,
            memory: plan,
            fragments: FragmentTally::default(),
            tessellation_difference,
            emitter_bundle_resolution,
            screen,
            settings,
        })
    }

    /// The memory plan the bake was checked against.
    pub fn memory_plan(&self) -> &MemoryPlan {
        &self.memory
    }

    /// The light passes, gathered by `texel_count` receivers and
    /// `probe_count` probes.
    fn trace_lights(&mut self, texel_count: u32, probe_count: u32) -> Result<()> {
        let all = std::mem::take(&mut self.light_templates);
        let traced = self.trace_light_templates(&all, texel_count, probe_count);
        self.light_templates = all;
        traced
    }

    /// The light passes of `light_templates`, as [`Self::trace_lights`].
    fn trace_light_templates(
        &mut self,
        light_templates: &[BundlePush],
        texel_count: u32,
        probe_count: u32,
    ) -> Result<()> {
        // Coarse passes serve texels only.
        let coarse = |t: &BundlePush| t.mode & shared::MODE_FLAG_COARSE_RAYS != 0;
        let templates: Vec<BundlePush> = light_templates
            .iter()
            .filter(|t| texel_count > 0 || !coarse(t))
            .map(|t| BundlePush { texel_count, probe_count: if coarse(t) { 0 } else { probe_count }, ..*t })
            .collect();
        let gpu = &mut self.gpu;
        self.queue.run(&templates, &mut |pushes| gpu.trace_batch(pushes), &mut |_, _| {})
    }
}

impl Tracer for BundleTracer<'_> {
    fn direct_light(&mut self, timings: &mut StageTimings) -> Result<DirectLight> {
        let receivers = self.gpu.texel_gather.receivers();
        let start = Instant::now();
        let gpu = &mut self.gpu;
        let texel_gather = &gpu.texel_gather;
        // Cleared even without lights: the transfer atlas reads the direct
        // moments in every pass.
        gpu.submitter.submit("clear direct accumulators", |recorder| {
            texel_gather.clear_direct(recorder);
            recorder.barrier();
            Ok(())
        })?;
        if self.light_templates.is_empty() || receivers == 0 {
            return Ok(DirectLight::dark(receivers as usize, self.settings.directional));
        }
        self.trace_lights(receivers, 0)?;
        let direct = self.gpu.texel_gather.direct_light(&mut self.gpu.submitter)?;
        timings.trace_and_gather += start.elapsed().as_secs_f64();
        Ok(direct)
    }

    fn add_lights(
        &mut self,
        texels: &TexelData,
        lights: &[PunctualLight],
        timings: &mut StageTimings,
    ) -> Result<DirectLight> {
        let receivers = self.gpu.texel_gather.receivers();
        let start = Instant::now();
        let before = self.gpu.texel_gather.direct_light(&mut self.gpu.submitter)?;
        // Point-light faces name their light by index: these follow the
        // bake's own.
        let first = self.light_params.len();
        self.light_params.extend(lights_buffer_params(lights, self.settings, first));
        self.gpu.resources.upload_lights(&mut self.gpu.submitter, &self.light_params)?;
        let added = light_templates(
            lights,
            texels,
            self.settings,
            self.light_template,
            self.screen.light_virtual_resolution,
            first,
        );
        let node_reads = self.gpu.resources.node_reads_constant();
        self.gpu.texel_gather.build_pipelines(
            &self.device,
            &self.gpu.pipeline_layout,
            added.iter().map(|t| t.mode),
            node_reads,
        )?;
        if receivers > 0 {
            self.trace_light_templates(&added, receivers, 0)?;
        }
        self.light_templates.extend(added);
        let after = self.gpu.texel_gather.direct_light(&mut self.gpu.submitter)?;
        timings.trace_and_gather += start.elapsed().as_secs_f64();
        Ok(after.since(&before))
    }

    fn trace_pass(
        &mut self,
        request: &PassRequest<'_>,
        timings: &mut StageTimings,
        checkpoints: &mut dyn PassCheckpoints,
        progress: &mut dyn FnMut(u64),
    ) -> Result<PassSums> {
        let settings = self.settings;
        let start = Instant::now();
        let resumed = checkpoints.resume()?;
        let probe_count = if request.probes { self.gpu.probe_gather.probes() } else { 0 };
        let gpu = &mut self.gpu;
        gpu.resources.upload_cache(&mut gpu.submitter, request.cache)?;
        let directions = bundle_directions(request.directions, settings.seed, request.pass);
        // With the transfer atlas, a long pass's first directions are
        // traced once more before it, untallied, so that its histories and
        // glossy chains start warm (see crate::bake::glossy); short passes
        // (fainter bounces) start cold.
        let long_pass = directions.len() >= 4 * GLOSSY_WARM_UP;
        let warm_up = if gpu.transfer_atlas.is_active() && long_pass { GLOSSY_WARM_UP } else { 0 };
        let sequence: Vec<Vec3> = directions[..warm_up].iter().chain(&directions).copied().collect();
        if gpu.transfer_atlas.is_active() {
            gpu.transfer_atlas.start_pass(&mut gpu.submitter, &sequence)?;
        }
        let glossy_direct = if request.whole_light { shared::MODE_FLAG_GLOSSY_DIRECT } else { 0 };
        let solid_angle = std::f32::consts::TAU / request.directions as f32;
        let sky_values: Vec<[f32; 4]> = sequence
            .iter()
            .flat_map(|&d| [request.sky.radiance(d, solid_angle), request.sky.radiance(-d, solid_angle)])
            .map(|l| l.extend(0.0).to_array())
            .collect();
        gpu.resources.upload_sky(&mut gpu.submitter, &sky_values)?;
        let frames = grid_frames(&directions, settings, request.pass);
        let frames: Vec<BundleFrame> = frames[..warm_up].iter().chain(&frames).copied().collect();
        // One template per direction, or a split bake's fine and coarse.
        let per_direction = if self.far_rays.is_some() { 2 } else { 1 };
        let mut templates = Vec::with_capacity(sequence.len() * per_direction);
        for (k, (&d, frame)) in sequence.iter().zip(&frames).enumerate() {
            let mode = self.template.mode | glossy_direct;
            let push = BundlePush { direction_index: k as u32, probe_count, mode, ..self.template };
            match &mut self.far_rays {
                Some(far) => templates.extend(far.split(push, |p| framed(d, frame, p))),
                None => templates.push(framed(d, frame, push)),
            }
        }
        let (warm_up_templates, templates) = templates.split_at(warm_up * per_direction);
        timings.cache_update += start.elapsed().as_secs_f64();

        // A resumed pass restores what its first directions (and the
        // warm-up before them) left on the device instead of tracing them.
        let start = Instant::now();
        let gpu = &mut self.gpu;
        let done = match &resumed {
            Some(state) => {
                gpu.restore_pass(state, probe_count > 0)?;
                state.directions_done.min(request.directions)
            }
            None => {
                self.queue.run(warm_up_templates, &mut |pushes| gpu.trace_batch(pushes), &mut |_, _| {})?;
                let (texel_gather, probe_gather) = (&gpu.texel_gather, &gpu.probe_gather);
                gpu.submitter.submit("clear accumulators", |recorder| {
                    texel_gather.clear(recorder);
                    if probe_count > 0 {
                        probe_gather.clear(recorder);
                    }
                    recorder.barrier();
                    Ok(())
                })?;
                // Probes take their direct light in the pass they gather
                // in, after their accumulators were cleared.
                if probe_count > 0 && !self.light_templates.is_empty() {
                    self.trace_lights(0, probe_count)?;
                }
                0
            }
        };
        timings.trace_and_gather += start.elapsed().as_secs_f64();

        let start = Instant::now();
        let (fragments, per_submit) = (&mut self.fragments, u64::from(settings.directions_per_submit));
        let mut done_in_pass = u64::from(done);
        progress(done_in_pass);
        let gpu = &mut self.gpu;
        let total = u64::from(request.directions);
        let mut first = done as usize;
        while first < request.directions as usize {
            let last = (first + CHECKPOINT_GRANULE as usize).min(request.directions as usize);
            // A direction is done when all of its templates are.
            let mut direction_fragments = vec![0u64; last - first];
            let mut pending = vec![per_direction; last - first];
            let slice = &templates[first * per_direction..last * per_direction];
            self.queue.run(slice, &mut |pushes| gpu.trace_batch(pushes), &mut |template, count| {
                let direction = template / per_direction;
                direction_fragments[direction] += count;
                pending[direction] -= 1;
                if pending[direction] > 0 {
                    return;
                }
                let count = direction_fragments[direction];
                fragments.peak = fragments.peak.max(count);
                fragments.sum += count;
                fragments.directions += 1;
                done_in_pass += 1;
                if done_in_pass % per_submit == 0 || done_in_pass == total {
                    progress(done_in_pass);
                }
            })?;
            first = last;
            if checkpoints.wants(last as u32) {
                checkpoints.save(gpu.save_pass(last as u32, probe_count > 0)?)?;
            }
        }
        timings.trace_and_gather += start.elapsed().as_secs_f64();

        let start = Instant::now();
        let sums = self.gpu.texel_gather.pass_sums(&mut self.gpu.submitter, request.directions)?;
        timings.readback += start.elapsed().as_secs_f64();
        Ok(sums)
    }

    fn volume(&mut self) -> Result<Option<IrradianceVolume>> {
        self.gpu.probe_gather.volume(&mut self.gpu.submitter, self.settings.directions)
    }

    fn finish(self: Box<Self>, timings: &mut StageTimings) -> Result<TracerReport> {
        let BundleTracer {
            gpu,
            device,
            instance,
            queue,
            light_templates,
            far_rays,
            memory,
            fragments,
            screen,
            settings,
            tessellation_difference,
            ..
        } = *self;
        device.wait_idle()?;
        if gpu.timestamps.is_some() {
            (timings.gpu_bundle_raster, timings.gpu_gather) = (Some(gpu.gpu_seconds.0), Some(gpu.gpu_seconds.1));
        }
        let fragment_append = gpu.resources.fragment_append();
        let fragment_reads = gpu.resources.fragment_reads();
        let gather_workgroups = gpu.texel_gather.workgroups_run();
        drop(gpu);
        let info = device.info.clone();
        drop(device);
        let capacity = queue.capacity;
        Ok(TracerReport {
            device: info.name,
            device_type: info.device_type.into(),
            driver: info.driver,
            tessellation_difference,
            bundles: BundleStats {
                bundle_resolution: screen.resolution,
                light_bundle_resolution: screen.light_virtual_resolution,
                emitter_bundle_resolution: self.emitter_bundle_resolution,
                bundle_resolution_auto: screen.auto,
                jittered_grids: settings.jittered_grids,
                typical_texel: screen.typical_texel,
                fragment_pool_mib: settings.fragment_pool_mib,
                fragment_pool_capacity: capacity,
                fragment_append: Some(fragment_append),
                fragment_reads: Some(fragment_reads),
                peak_fragments_per_direction: fragments.peak,
                mean_fragments_per_direction: fragments.sum as f64 / fragments.directions.max(1) as f64,
                peak_pool_occupancy: queue.counts.peak_pass_fragments as f64 / capacity as f64,
                tiles_per_direction: screen.tiles * screen.tiles,
                gather_workgroups,
                ray_spacing: screen.ray_spacing,
                bundle_passes: queue.counts.bundle_passes,
                overflowed_passes: queue.counts.overflowed_passes,
                retried_passes: queue.counts.retried_passes,
                prediction: settings.predict_fragments.then_some(queue.counts.prediction),
                light_passes: light_templates.len() as u32,
                far_rays: far_rays.map(|far| far.stats()),
            },
            memory,
            warnings: screen.warnings,
            validation_messages: instance.validation_log().messages(),
        })
    }
}
