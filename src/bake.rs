//! The bake: named stages over the GPU layer.
//!
//! 1. **rasterize texels** ([`crate::texels`]): lightmap layout, receivers
//!    and bundle geometry, on the CPU.
//! 2. For each bounce pass, for each direction of the pass:
//!    **trace a bundle** (rasterize the whole scene orthographically along
//!    the direction into per-pixel linked lists) then **gather** (every
//!    receiver walks its pixel's list and accumulates the radiance its ray
//!    meets). Directions are recorded in batches, one submission each.
//! 3. **resolve** ([`crate::resolve`]): accumulators to irradiance, and
//!    irradiance to the radiance cache of the next pass.
//!
//! Bounces are Jacobi iterations over whole passes: pass 0 rasterizes
//! emission only, pass k rasterizes `Le + ρ/π·E` from pass k−1, so
//! `bounces = b` gives exactly b indirect bounces, each pass with its own
//! direction set. The final pass's irradiance is the result.
//!
//! The fragment pool is fixed at the size the user chose. Each direction's
//! append counter is read back; a direction that needed more than the pool
//! holds stops the bake with an error that says what to change, since its
//! lists lost fragments.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;
use serde::Serialize;

use crate::directions::{bundle_directions, cone_directions, screen_basis};
use crate::error::{BakeError, Result};
use crate::gpu::{
    shaders, shared, Buffer, BufferDesc, ComputePipeline, DescriptorSet, DescriptorSetLayout, Device, DeviceSelection,
    GraphicsPipeline, IndexedDraw, Instance, PipelineLayout, Submitter, TimestampQueries,
};
use crate::memory::{MemoryPlan, MIB};
use crate::resolve::{lightmap_images, radiance_cache, resolve, Resolved};
use crate::scene::{LightKind, PunctualLight, Scene};
use crate::sky::{EnvironmentMap, Sky};
use crate::texels::{bounding_sphere, rasterize_texels, LayoutSettings, TexelData};
use crate::volume::{IrradianceVolume, VolumeGrid};

/// Everything a bake can be told.
#[derive(Debug, Clone)]
pub struct BakeSettings {
    /// Global directions per bounce pass.
    pub directions: u32,
    /// Indirect bounces (0 = direct light from sky and emitters only).
    pub bounces: u32,
    pub seed: u64,
    /// The bundle screen is this many rays on a side.
    pub bundle_resolution: u32,
    /// Size of the fragment (linked-list node) pool.
    pub fragment_pool_mib: u64,
    /// Bundle passes (a direction, or one tile of it) per submission.
    pub directions_per_submit: u32,
    /// Refuse to start if the device memory the bake plans exceeds this.
    pub vram_budget_mib: Option<u64>,
    /// Split each direction's screen into T × T tiles, each rendered at the
    /// full bundle resolution (ray spacing shrinks by T).
    pub tiles: Option<u32>,
    /// Tile each direction so that its rays are at most this far apart.
    pub ray_spacing: Option<f32>,
    /// Tile each direction so that the smallest lightmap texel gets at
    /// least this many rays across.
    pub rays_per_texel: Option<f32>,
    /// Uniform sky radiance for escaped rays (when there is no sky map).
    pub sky: Vec3,
    /// An equirectangular environment for escaped rays instead.
    pub sky_map: Option<EnvironmentMap>,
    /// Directional lights added to the scene's own (`--sun`).
    pub suns: Vec<PunctualLight>,
    /// Angular diameter of directional lights, degrees (0: sharp shadows).
    pub sun_angle: f32,
    /// Bundles inside the disc of a directional light with an angle.
    pub sun_samples: u32,
    /// Also keep direct (punctual-light) and bundle-gathered light apart.
    pub split_direct: bool,
    pub layout: LayoutSettings,
    /// An irradiance volume to bake with the same bundles.
    pub volume: Option<VolumeGrid>,
    pub device: DeviceSelection,
    pub validate: bool,
}

impl Default for BakeSettings {
    fn default() -> Self {
        BakeSettings {
            directions: 512,
            bounces: 3,
            seed: 1,
            bundle_resolution: 512,
            fragment_pool_mib: 64,
            directions_per_submit: 16,
            vram_budget_mib: None,
            tiles: None,
            ray_spacing: None,
            rays_per_texel: None,
            sky: Vec3::ZERO,
            sky_map: None,
            suns: Vec::new(),
            sun_angle: 0.0,
            sun_samples: 16,
            split_direct: false,
            layout: LayoutSettings::default(),
            volume: None,
            device: DeviceSelection::Auto,
            validate: false,
        }
    }
}

impl BakeSettings {
    fn check(&self) -> Result<()> {
        let invalid = |setting, problem: &str| Err(BakeError::InvalidSetting { setting, problem: problem.into() });
        if self.directions == 0 {
            return invalid("--directions", "must be at least 1");
        }
        if self.bundle_resolution < 16 {
            return invalid("--bundle-resolution", "must be at least 16");
        }
        if self.fragment_pool_mib == 0 {
            return invalid("--fragment-pool-mib", "must be at least 1");
        }
        if self.directions_per_submit == 0 {
            return invalid("--directions-per-submit", "must be at least 1");
        }
        if self.ray_spacing.is_some_and(|s| !(s.is_finite() && s > 0.0)) {
            return invalid("--ray-spacing", "must be a positive length in metres");
        }
        if self.rays_per_texel.is_some_and(|r| !(r.is_finite() && r > 0.0)) {
            return invalid("--rays-per-texel", "must be a positive number");
        }
        let density_options = [self.tiles.is_some(), self.ray_spacing.is_some(), self.rays_per_texel.is_some()];
        if density_options.iter().filter(|&&given| given).count() > 1 {
            return invalid("--tiles", "give one of --tiles, --ray-spacing and --rays-per-texel");
        }
        if self.tiles == Some(0) {
            return invalid("--tiles", "must be at least 1");
        }
        if !(self.sun_angle.is_finite() && (0.0..90.0).contains(&self.sun_angle)) {
            return invalid("--sun-angle", "must be an angle in degrees in [0, 90)");
        }
        if self.sun_samples == 0 {
            return invalid("--sun-samples", "must be at least 1");
        }
        if self
            .suns
            .iter()
            .any(|s| !s.intensity.is_finite() || s.intensity.min_element() < 0.0 || !s.direction.is_finite())
        {
            return invalid("--sun", "needs a finite direction and a non-negative illuminance");
        }
        if !self.sky.is_finite() || self.sky.min_element() < 0.0 {
            return invalid("--sky", "must be three finite, non-negative radiances");
        }
        let layout = &self.layout;
        if layout.fixed_resolution == Some(0)
            || layout.min_resolution == 0
            || layout.min_resolution > layout.max_resolution
        {
            return invalid(
                "--resolution/--min-resolution/--max-resolution",
                "resolutions must be positive and min ≤ max",
            );
        }
        if !(layout.texels_per_meter.is_finite() && layout.texels_per_meter > 0.0) {
            return invalid("--texels-per-meter", "must be a positive number");
        }
        Ok(())
    }
}

/// What a bake reports while it runs.
#[derive(Debug, Clone, Copy)]
pub enum BakeEvent<'a> {
    /// The memory plan, once checked, before any GPU work.
    Plan(&'a MemoryPlan),
    Progress(BakeProgress),
}

/// How far a bake has come.
#[derive(Debug, Clone, Copy)]
pub struct BakeProgress {
    pub pass: u32,
    pub passes: u32,
    pub directions_done: u64,
    pub directions_total: u64,
}

/// Seconds per stage: wall clock on the host, and GPU time from timestamp
/// queries where the device has them.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageTimings {
    pub rasterize_texels: f64,
    pub gpu_setup: f64,
    /// Wall time of the submissions that trace bundles and gather.
    pub trace_and_gather: f64,
    /// Radiance cache and sky values computed and uploaded.
    pub cache_update: f64,
    /// Accumulators read back and resolved to irradiance.
    pub readback: f64,
    /// GPU time rasterizing bundles into linked lists.
    pub gpu_bundle_raster: Option<f64>,
    /// GPU time of the gathers (texels and probes).
    pub gpu_gather: Option<f64>,
    pub total: f64,
}

/// Facts about a finished bake.
#[derive(Debug, Clone, Serialize)]
pub struct BakeStats {
    pub device: String,
    pub device_type: String,
    pub driver: String,
    pub directions: u32,
    pub bounces: u32,
    pub passes: u32,
    pub seed: u64,
    pub bundle_resolution: u32,
    pub fragment_pool_mib: u64,
    pub fragment_pool_capacity: u64,
    pub peak_fragments_per_direction: u64,
    pub mean_fragments_per_direction: f64,
    /// Most fragments one pass put in the pool, as a fraction of it.
    pub peak_pool_occupancy: f64,
    /// Tiles each direction's screen was split into for ray density.
    pub tiles_per_direction: u32,
    /// Distance between neighbouring rays of a bundle, in metres.
    pub ray_spacing: f32,
    /// Bundle passes run, overflowed (and so split and redone), and run
    /// again as smaller tiles.
    pub bundle_passes: u64,
    pub overflowed_passes: u64,
    pub retried_passes: u64,
    /// Punctual lights baked as direct light, and the bundles they took.
    pub lights: Vec<String>,
    pub light_passes: u32,
    pub memory: MemoryPlan,
    pub receivers: usize,
    pub vertex_receivers: usize,
    pub probes: usize,
    pub triangles: usize,
    pub validation_messages: u64,
    pub timings: StageTimings,
}

/// Irradiance per texel of one lightmap, row-major, row 0 at v = 0.
pub type LightmapImage = Vec<Vec3>;

/// A finished bake.
pub struct BakeOutput {
    pub texels: TexelData,
    /// The last pass's irradiance per receiver.
    pub resolved: Resolved,
    /// Irradiance per lightmap texel (dilated), per lightmap.
    pub lightmaps: Vec<LightmapImage>,
    /// With `split_direct`: (direct, everything else) per lightmap.
    pub direct_lightmaps: Option<(Vec<LightmapImage>, Vec<LightmapImage>)>,
    pub volume: Option<IrradianceVolume>,
    pub stats: BakeStats,
    /// What the validation layer said, if anything.
    pub validation_messages: Vec<String>,
}

/// Push constants of the bundle and gather passes; mirrors `BundlePush` in
/// `glsl/shared.glsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BundlePush {
    pub axis_u: [f32; 4],
    pub axis_v: [f32; 4],
    pub axis_d: [f32; 4],
    pub center_radius: [f32; 4],
    pub light: [f32; 4],
    pub virtual_resolution: u32,
    pub node_capacity: u32,
    pub direction_index: u32,
    pub texel_count: u32,
    pub pool_address: [u32; 2],
    pub tile_origin: [u32; 2],
    pub tile_extent: [u32; 2],
    pub probe_count: u32,
    pub mode: u32,
}

/// A point or spot light as the shaders read it; mirrors `LightParams`.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LightParams {
    pub position_range: [f32; 4],
    pub direction_cos_outer: [f32; 4],
    pub intensity_cos_inner: [f32; 4],
}

impl LightParams {
    fn new(light: &PunctualLight) -> Self {
        let (cos_outer, cos_inner) = match light.kind {
            LightKind::Spot { inner_cone_angle, outer_cone_angle } => (outer_cone_angle.cos(), inner_cone_angle.cos()),
            _ => (-2.0, -2.0),
        };
        LightParams {
            position_range: light.position.extend(light.range.unwrap_or(0.0)).to_array(),
            direction_cos_outer: light.direction.extend(cos_outer).to_array(),
            intensity_cos_inner: light.intensity.extend(cos_inner).to_array(),
        }
    }
}

/// The GPU side of a bake: buffers, descriptors and pipelines.
struct BundleTracer {
    /// Dropped before the submitter's device work could use it again.
    timestamps: Option<TimestampQueries>,
    /// GPU seconds in bundle raster and in gather (both gathers).
    gpu_seconds: (f64, f64),
    submitter: Submitter,
    gather: ComputePipeline,
    probe_gather: ComputePipeline,
    raster: GraphicsPipeline,
    pipeline_layout: PipelineLayout,
    descriptor_set: DescriptorSet,
    _set_layout: DescriptorSetLayout,
    radiance_cache: Buffer,
    accumulators: Buffer,
    direct_accumulators: Buffer,
    sky_radiance: Buffer,
    _lights: Buffer,
    probe_accumulators: Buffer,
    _probe_positions: Buffer,
    heads: Buffer,
    pool: Buffer,
    fragment_counter: Buffer,
    counter_log: Buffer,
    indices: Buffer,
    _vertices: Buffer,
    _lightmap_infos: Buffer,
    _samples: Buffer,
    node_capacity: u64,
}

fn storage_with(device: &Arc<Device>, submitter: &mut Submitter, name: &str, bytes: &[u8]) -> Result<Buffer> {
    let buffer = Buffer::new(device, BufferDesc::storage(name, bytes.len().max(16) as u64))?;
    submitter.upload(&buffer, bytes)?;
    Ok(buffer)
}

impl BundleTracer {
    fn new(
        device: &Arc<Device>,
        texels: &TexelData,
        probes: &[Vec3],
        lights: &[LightParams],
        settings: &BakeSettings,
        virtual_resolution: u32,
    ) -> Result<Self> {
        let max_range = device.info.max_storage_buffer_range;
        let pool_bytes = settings.fragment_pool_mib * MIB;
        let resolution = settings.bundle_resolution;
        let head_bytes = u64::from(resolution) * u64::from(resolution) * 4;
        let info = &device.info;
        let max_screen =
            info.max_viewport_dimensions[0].min(info.max_viewport_dimensions[1]).min(info.max_framebuffer_size);
        if head_bytes > max_range {
            return Err(BakeError::InvalidSetting {
                setting: "--bundle-resolution",
                problem: format!("{resolution}² list heads exceed the largest storage buffer {} binds", info.name),
            });
        }
        if virtual_resolution > max_screen {
            return Err(BakeError::InvalidSetting {
                setting: "--bundle-resolution/--ray-spacing/--rays-per-texel",
                problem: format!(
                    "a bundle of {virtual_resolution}² rays (tiles included) is more than {} can rasterize ({max_screen}); ask for fewer rays",
                    info.name
                ),
            });
        }
        let node_capacity = pool_bytes / u64::from(shared::FRAGMENT_NODE_BYTES);
        if node_capacity >= 1 << 31 {
            return Err(BakeError::InvalidSetting {
                setting: "--fragment-pool-mib",
                problem: format!("node indices are 31-bit: at most {} MiB", ((1u64 << 31) - 1) * 12 / MIB),
            });
        }

        let mut submitter = Submitter::new(device, "bake")?;
        let vertices = storage_with(device, &mut submitter, "bundle vertices", bytemuck::cast_slice(&texels.vertices))?;
        let mut index_desc = BufferDesc::storage("bundle indices", (texels.indices.len() * 4) as u64);
        index_desc.usage |= ash::vk::BufferUsageFlags::INDEX_BUFFER;
        let indices = Buffer::new(device, index_desc)?;
        submitter.upload(&indices, bytemuck::cast_slice(&texels.indices))?;
        let lightmap_infos =
            storage_with(device, &mut submitter, "lightmap infos", bytemuck::cast_slice(&texels.lightmap_infos()))?;
        let samples =
            storage_with(device, &mut submitter, "texel samples", bytemuck::cast_slice(&texels.receivers.samples))?;
        let radiance_cache = Buffer::new(
            device,
            BufferDesc::storage(
                "radiance cache",
                u64::from(texels.cache_len.max(1)) * u64::from(shared::RADIANCE_ENTRY_BYTES),
            ),
        )?;
        let accumulators = Buffer::new(
            device,
            BufferDesc::storage(
                "accumulators",
                (texels.receivers.len().max(1) as u64) * u64::from(shared::ACCUMULATOR_BYTES),
            ),
        )?;
        let direct_accumulators = Buffer::new(
            device,
            BufferDesc::storage(
                "direct accumulators",
                (texels.receivers.len().max(1) as u64) * u64::from(shared::ACCUMULATOR_BYTES),
            ),
        )?;
        let sky_radiance = Buffer::new(
            device,
            BufferDesc::storage("sky radiance per direction", u64::from(settings.directions) * 2 * 16),
        )?;
        let lights = storage_with(device, &mut submitter, "point lights", bytemuck::cast_slice(lights))?;
        let probe_positions: Vec<[f32; 4]> = probes.iter().map(|p| p.extend(1.0).to_array()).collect();
        let probe_positions =
            storage_with(device, &mut submitter, "probe positions", bytemuck::cast_slice(&probe_positions))?;
        let probe_accumulators = Buffer::new(
            device,
            BufferDesc::storage(
                "probe accumulators",
                (probes.len().max(1) as u64) * u64::from(shared::PROBE_ACCUMULATOR_BYTES),
            ),
        )?;
        let heads = Buffer::new(device, BufferDesc::storage("list heads", head_bytes))?;
        let pool = Buffer::new(device, BufferDesc::addressable("fragment pool", pool_bytes))?;
        let fragment_counter = Buffer::new(device, BufferDesc::storage("fragment counter", 4))?;
        let counter_log = Buffer::new(
            device,
            BufferDesc::readback("fragment counts per direction", u64::from(settings.directions_per_submit) * 4),
        )?;

        let bindings = [
            (shared::BINDING_VERTICES, &vertices),
            (shared::BINDING_LIGHTMAPS, &lightmap_infos),
            (shared::BINDING_RADIANCE_CACHE, &radiance_cache),
            (shared::BINDING_HEADS, &heads),
            (shared::BINDING_FRAGMENT_COUNTER, &fragment_counter),
            (shared::BINDING_TEXEL_SAMPLES, &samples),
            (shared::BINDING_ACCUMULATORS, &accumulators),
            (shared::BINDING_PROBE_POSITIONS, &probe_positions),
            (shared::BINDING_PROBE_ACCUMULATORS, &probe_accumulators),
            (shared::BINDING_DIRECT_ACCUMULATORS, &direct_accumulators),
            (shared::BINDING_LIGHTS, &lights),
            (shared::BINDING_SKY_RADIANCE, &sky_radiance),
        ];
        let set_layout =
            DescriptorSetLayout::storage_buffers(device, "bake bindings", &bindings.map(|(binding, _)| binding))?;
        let descriptor_set = DescriptorSet::new(device, "bake bindings", &set_layout)?;
        descriptor_set.write_buffers(&bindings);
        let pipeline_layout =
            PipelineLayout::new(device, "bake pipeline layout", &set_layout, shared::BUNDLE_PUSH_BYTES)?;
        let raster = GraphicsPipeline::attachmentless(
            device,
            "trace bundle",
            &pipeline_layout,
            shaders::BUNDLE_VERT,
            shaders::BUNDLE_FRAG,
        )?;
        let gather = ComputePipeline::new(device, &pipeline_layout, shaders::GATHER_COMP)?;
        let probe_gather = ComputePipeline::new(device, &pipeline_layout, shaders::PROBE_COMP)?;
        Ok(BundleTracer {
            timestamps: TimestampQueries::new(device, "stage timestamps", settings.directions_per_submit * 3)?,
            gpu_seconds: (0.0, 0.0),
            submitter,
            gather,
            probe_gather,
            raster,
            pipeline_layout,
            descriptor_set,
            _set_layout: set_layout,
            radiance_cache,
            accumulators,
            direct_accumulators,
            sky_radiance,
            _lights: lights,
            probe_accumulators,
            _probe_positions: probe_positions,
            heads,
            pool,
            fragment_counter,
            counter_log,
            indices,
            _vertices: vertices,
            _lightmap_infos: lightmap_infos,
            _samples: samples,
            node_capacity,
        })
    }

    /// Records "trace a bundle" and "gather" for each pass of a batch,
    /// submits, and returns each pass's fragment count (more than the
    /// pool's capacity: the pass overflowed and gathered nothing).
    fn trace_batch(&mut self, pushes: &[BundlePush]) -> Result<Vec<u64>> {
        let index_count = self.indices.size() as u32 / 4;
        let Self {
            timestamps,
            gpu_seconds,
            submitter,
            gather,
            probe_gather,
            raster,
            pipeline_layout,
            descriptor_set,
            heads,
            fragment_counter,
            counter_log,
            indices,
            ..
        } = self;
        submitter.submit("trace bundles", |recorder| {
            if let Some(queries) = timestamps.as_ref() {
                recorder.reset_timestamps(queries);
            }
            let stamp = |recorder: &mut crate::gpu::CommandRecorder<'_>, index: usize| {
                if let Some(queries) = timestamps.as_ref() {
                    recorder.timestamp(queries, index as u32);
                }
            };
            for (slot, push) in pushes.iter().enumerate() {
                let bytes = bytemuck::bytes_of(push);
                let groups = push.texel_count.div_ceil(shared::GATHER_WORKGROUP_SIZE);
                let probe_groups = push.probe_count.div_ceil(shared::GATHER_WORKGROUP_SIZE);
                recorder.begin_label("trace bundle");
                recorder.fill(&*heads, shared::LIST_END);
                recorder.fill(&*fragment_counter, 0);
                recorder.barrier();
                stamp(recorder, slot * 3);
                let draw = IndexedDraw {
                    pipeline: &*raster,
                    layout: &*pipeline_layout,
                    set: &*descriptor_set,
                    push_constants: bytes,
                    indices: &*indices,
                    index_count,
                };
                recorder.draw_attachmentless(&draw, push.virtual_resolution, push.tile_origin, push.tile_extent);
                recorder.end_label();
                recorder.barrier();
                stamp(recorder, slot * 3 + 1);
                recorder.copy(&*fragment_counter, 0, &*counter_log, slot as u64 * 4, 4);
                recorder.begin_label("gather");
                if groups > 0 {
                    recorder.dispatch(&*gather, &*pipeline_layout, &*descriptor_set, bytes, groups);
                }
                if probe_groups > 0 {
                    recorder.dispatch(&*probe_gather, &*pipeline_layout, &*descriptor_set, bytes, probe_groups);
                }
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
        let counts: &[u32] = bytemuck::cast_slice(&counter_log.read()?[..pushes.len() * 4]);
        Ok(counts.iter().map(|&c| u64::from(c)).collect())
    }
}

/// One bundle pass: a tile of one pass template's virtual screen.
#[derive(Debug, Clone, Copy)]
struct TilePass {
    template: usize,
    origin: [u32; 2],
    extent: [u32; 2],
}

impl TilePass {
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

/// Counts over every bundle pass of a bake.
#[derive(Debug, Default)]
struct PassCounts {
    bundle_passes: u64,
    overflowed_passes: u64,
    retried_passes: u64,
    peak_pass_fragments: u64,
}

/// Runs every template (a direction, a light or a light's cube face) as
/// `tiles` × `tiles` tile passes, redoing overflowed tiles split smaller;
/// `done(template, fragments)` hears when all of a template's tiles have
/// gathered.
fn run_templates(
    tracer: &mut BundleTracer,
    templates: &[BundlePush],
    tiles: u32,
    settings: &BakeSettings,
    counts: &mut PassCounts,
    done: &mut dyn FnMut(usize, u64),
) -> Result<()> {
    let side = settings.bundle_resolution;
    let mut queue: VecDeque<TilePass> = (0..templates.len())
        .flat_map(|template| {
            (0..tiles * tiles).map(move |t| TilePass {
                template,
                origin: [(t % tiles) * side, (t / tiles) * side],
                extent: [side; 2],
            })
        })
        .collect();
    let mut pending = vec![tiles * tiles; templates.len()];
    let mut fragments = vec![0u64; templates.len()];
    let capacity = tracer.node_capacity;
    while !queue.is_empty() {
        let take = queue.len().min(settings.directions_per_submit as usize);
        let batch: Vec<TilePass> = queue.drain(..take).collect();
        let pushes: Vec<BundlePush> = batch
            .iter()
            .map(|tile| BundlePush { tile_origin: tile.origin, tile_extent: tile.extent, ..templates[tile.template] })
            .collect();
        let pass_counts = tracer.trace_batch(&pushes)?;
        counts.bundle_passes += batch.len() as u64;
        for (tile, &count) in batch.iter().zip(&pass_counts).rev() {
            if count > capacity {
                counts.overflowed_passes += 1;
                if tile.extent == [1, 1] {
                    return Err(BakeError::FragmentPoolOverflow {
                        direction: tile.template as u32,
                        needed: count,
                        capacity,
                        pool_mib: settings.fragment_pool_mib,
                    });
                }
                // Fragments spread unevenly over a tile: aim for half of
                // the pool per child, so one split is usually enough.
                let k = ((2.0 * count as f64 / capacity as f64).sqrt().ceil() as u32).max(2);
                let children = tile.split(k);
                counts.retried_passes += children.len() as u64;
                pending[tile.template] += children.len() as u32 - 1;
                for child in children.into_iter().rev() {
                    queue.push_front(child);
                }
                continue;
            }
            counts.peak_pass_fragments = counts.peak_pass_fragments.max(count);
            fragments[tile.template] += count;
            pending[tile.template] -= 1;
            if pending[tile.template] == 0 {
                done(tile.template, fragments[tile.template]);
            }
        }
    }
    Ok(())
}

/// How many tiles a side each direction needs for the requested ray
/// density, and the ray spacing that gives.
fn density_tiles(texels: &TexelData, settings: &BakeSettings) -> (u32, f32) {
    let diameter = 2.0 * texels.radius;
    let smallest_texel = texels
        .lightmaps
        .iter()
        .filter(|l| l.uv_area > 0.0)
        .map(|l| (l.world_area / l.uv_area).sqrt() / l.width as f32)
        .fold(f32::INFINITY, f32::min);
    let wanted = match (settings.ray_spacing, settings.rays_per_texel) {
        (Some(spacing), _) => Some(spacing),
        (None, Some(rays)) if smallest_texel.is_finite() => Some(smallest_texel / rays),
        _ => None,
    };
    let tiles = settings.tiles.unwrap_or_else(|| {
        wanted.map_or(1, |spacing| {
            ((diameter / (settings.bundle_resolution as f32 * spacing)).ceil() as u32).clamp(1, MAX_DENSITY_TILES)
        })
    });
    (tiles, diameter / (tiles * settings.bundle_resolution) as f32)
}

/// Tiles per side beyond which a density request is refused rather than
/// silently costing hours.
const MAX_DENSITY_TILES: u32 = 64;

/// The six cube faces of a point light, in the order the shaders number
/// them: +X, −X, +Y, −Y, +Z, −Z.
const CUBE_FACES: [Vec3; 6] = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z];

/// Runs a whole bake of `scene`.
pub fn bake(scene: &Scene, settings: &BakeSettings, events: &mut dyn FnMut(BakeEvent<'_>)) -> Result<BakeOutput> {
    settings.check()?;
    let start = Instant::now();
    let mut timings = StageTimings::default();

    let mut texels = rasterize_texels(scene, &settings.layout);
    let probes = settings.volume.as_ref().map(VolumeGrid::positions).unwrap_or_default();
    if let Some(grid) = &settings.volume {
        let (lo, hi) = texels
            .vertices
            .iter()
            .map(|v| Vec3::from(v.position))
            .fold((Vec3::from(grid.min), Vec3::from(grid.max)), |(lo, hi), p| (lo.min(p), hi.max(p)));
        (texels.center, texels.radius) = bounding_sphere(lo, hi);
    }
    timings.rasterize_texels = start.elapsed().as_secs_f64();
    if texels.lightmaps.is_empty() && probes.is_empty() {
        return Err(BakeError::InvalidScene {
            path: scene.path.clone(),
            problem: "no mesh has the lightmap UV set, so there is nothing to bake (see --uv-set)".into(),
        });
    }
    let (tiles, ray_spacing) = density_tiles(&texels, settings);
    if tiles >= MAX_DENSITY_TILES {
        return Err(BakeError::InvalidSetting {
            setting: "--ray-spacing/--rays-per-texel",
            problem: format!(
                "that density needs {MAX_DENSITY_TILES}² or more tiles per direction; raise --bundle-resolution or ask for fewer rays"
            ),
        });
    }
    let mut lights: Vec<PunctualLight> = scene.lights.clone();
    lights.extend(settings.suns.iter().cloned());
    let point_lights: Vec<&PunctualLight> = lights.iter().filter(|l| l.kind != LightKind::Directional).collect();
    let light_params: Vec<LightParams> = point_lights.iter().map(|l| LightParams::new(l)).collect();
    let memory = MemoryPlan::new(
        &texels,
        probes.len(),
        light_params.len(),
        settings.directions,
        settings.fragment_pool_mib,
        settings.bundle_resolution,
        settings.directions_per_submit,
    );
    memory.check(settings.vram_budget_mib, None)?;

    let setup_start = Instant::now();
    let instance = Instance::new(settings.validate)?;
    let device = Device::new(instance.clone(), &settings.device)?;
    memory.check(settings.vram_budget_mib, Some(&device.info))?;
    events(BakeEvent::Plan(&memory));
    let virtual_resolution = tiles * settings.bundle_resolution;
    let mut tracer = BundleTracer::new(&device, &texels, &probes, &light_params, settings, virtual_resolution)?;
    timings.gpu_setup = setup_start.elapsed().as_secs_f64();

    let passes = settings.bounces + 1;
    let directions_total = u64::from(passes) * u64::from(settings.directions);
    let receivers = texels.receivers.len() as u32;
    let pool_address = tracer.pool.device_address();
    let template = BundlePush {
        axis_u: [0.0; 4],
        axis_v: [0.0; 4],
        axis_d: [0.0; 4],
        center_radius: texels.center.extend(texels.radius).to_array(),
        light: [0.0; 4],
        virtual_resolution,
        node_capacity: tracer.node_capacity as u32,
        direction_index: 0,
        texel_count: receivers,
        pool_address: [pool_address as u32, (pool_address >> 32) as u32],
        tile_origin: [0; 2],
        tile_extent: [0; 2],
        probe_count: 0,
        mode: shared::MODE_SAMPLE,
    };
    let oriented = |d: Vec3, push: BundlePush| {
        let (u, v) = screen_basis(d);
        BundlePush {
            axis_u: u.extend(0.0).to_array(),
            axis_v: v.extend(0.0).to_array(),
            axis_d: d.extend(0.0).to_array(),
            ..push
        }
    };

    // Direct light: one bundle toward each directional light (or a few
    // inside its disc), six perspective faces for each point light.
    let probe_scale = settings.directions as f32 / std::f32::consts::TAU;
    let mut light_templates = Vec::new();
    for light in lights.iter().filter(|l| l.kind == LightKind::Directional) {
        let toward = -light.direction;
        let samples = if settings.sun_angle > 0.0 { settings.sun_samples } else { 1 };
        let cone = cone_directions(toward, 0.5 * settings.sun_angle.to_radians(), samples);
        let weight = 1.0 / cone.len() as f32;
        for d in cone {
            let light = (light.intensity * weight).extend(probe_scale).to_array();
            light_templates.push(oriented(d, BundlePush { light, mode: shared::MODE_DIRECTIONAL, ..template }));
        }
    }
    for (index, light) in point_lights.iter().enumerate() {
        let far = (light.position - texels.center).length() + texels.radius;
        for (face, &d) in CUBE_FACES.iter().enumerate() {
            light_templates.push(oriented(
                d,
                BundlePush {
                    center_radius: light.position.extend(far).to_array(),
                    light: [1.0, 1.0, 1.0, probe_scale],
                    direction_index: (index * 6 + face) as u32,
                    mode: shared::MODE_POINT_FACE,
                    ..template
                },
            ));
        }
    }

    let mut counts = PassCounts::default();
    let mut directions_done = 0u64;
    let mut peak_fragments = 0u64;
    let mut fragments_sum = 0u64;
    let mut resolved: Option<Resolved> = None;
    let mut direct = vec![Vec3::ZERO; receivers as usize];
    let sky = settings.sky_map.clone().map_or(Sky::Uniform(settings.sky), Sky::Map);

    for pass in 0..passes {
        let resolve_start = Instant::now();
        let last_pass = pass + 1 == passes;
        // Probes gather once, in the last pass, when the fragments carry
        // every bounce.
        let probe_count = if last_pass { probes.len() as u32 } else { 0 };
        let (accumulators, probe_accumulators, direct_accumulators) =
            (&tracer.accumulators, &tracer.probe_accumulators, &tracer.direct_accumulators);
        tracer.submitter.submit("clear accumulators", |recorder| {
            recorder.fill(accumulators, 0);
            recorder.fill(probe_accumulators, 0);
            if pass == 0 {
                recorder.fill(direct_accumulators, 0);
            }
            recorder.barrier();
            Ok(())
        })?;
        timings.cache_update += resolve_start.elapsed().as_secs_f64();

        // Texels need direct light from the start (it feeds the first
        // bounce); probes in the last pass, after their accumulators were
        // cleared.
        let light_texels = if pass == 0 { receivers } else { 0 };
        if !light_templates.is_empty() && (light_texels > 0 || probe_count > 0) {
            let trace_start = Instant::now();
            let templates: Vec<BundlePush> =
                light_templates.iter().map(|t| BundlePush { texel_count: light_texels, probe_count, ..*t }).collect();
            run_templates(&mut tracer, &templates, tiles, settings, &mut counts, &mut |_, _| {})?;
            if light_texels > 0 {
                let bytes = tracer.submitter.download(&tracer.direct_accumulators)?;
                let sums: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
                direct = sums[..receivers as usize].iter().map(|a| Vec3::new(a[0], a[1], a[2])).collect();
            }
            timings.trace_and_gather += trace_start.elapsed().as_secs_f64();
        }

        let resolve_start = Instant::now();
        // Pass k rasterizes the light of pass k−1, direct light included:
        // pass 0 carries emission only, so b bounce passes give exactly b
        // bounces of sky, emitter and sun light alike.
        let cache = match &resolved {
            Some(previous) => radiance_cache(&texels, Some(&with_direct(previous, &direct))),
            None => radiance_cache(&texels, None),
        };
        tracer.submitter.upload(&tracer.radiance_cache, bytemuck::cast_slice(&cache))?;
        let directions = bundle_directions(settings.directions, settings.seed, pass);
        let solid_angle = std::f32::consts::TAU / settings.directions as f32;
        let sky_values: Vec<[f32; 4]> = directions
            .iter()
            .flat_map(|&d| [sky.radiance(d, solid_angle), sky.radiance(-d, solid_angle)])
            .map(|l| l.extend(0.0).to_array())
            .collect();
        tracer.submitter.upload(&tracer.sky_radiance, bytemuck::cast_slice(&sky_values))?;
        timings.cache_update += resolve_start.elapsed().as_secs_f64();

        let trace_start = Instant::now();
        let templates: Vec<BundlePush> = directions
            .iter()
            .enumerate()
            .map(|(k, &d)| oriented(d, BundlePush { direction_index: k as u32, probe_count, ..template }))
            .collect();
        run_templates(&mut tracer, &templates, tiles, settings, &mut counts, &mut |_, fragments| {
            peak_fragments = peak_fragments.max(fragments);
            fragments_sum += fragments;
            directions_done += 1;
            if directions_done % u64::from(settings.directions_per_submit) == 0 || directions_done == directions_total {
                events(BakeEvent::Progress(BakeProgress { pass, passes, directions_done, directions_total }));
            }
        })?;
        timings.trace_and_gather += trace_start.elapsed().as_secs_f64();

        let resolve_start = Instant::now();
        let bytes = tracer.submitter.download(&tracer.accumulators)?;
        let sums: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        resolved = Some(resolve(&sums[..receivers as usize], settings.directions));
        timings.readback += resolve_start.elapsed().as_secs_f64();
    }

    let bundle_light = resolved.unwrap_or_else(|| resolve(&[], settings.directions));
    let resolved = with_direct(&bundle_light, &direct);
    let lightmaps = lightmap_images(&texels, &resolved);
    let direct_lightmaps = settings.split_direct.then(|| {
        let direct_only = Resolved { irradiance: direct.clone(), ..resolved.clone() };
        (lightmap_images(&texels, &direct_only), lightmap_images(&texels, &bundle_light))
    });
    let volume = match &settings.volume {
        Some(grid) => {
            let bytes = tracer.submitter.download(&tracer.probe_accumulators)?;
            let sums: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
            Some(IrradianceVolume::resolve(grid.clone(), sums, settings.directions))
        }
        None => None,
    };
    device.wait_idle()?;
    if tracer.timestamps.is_some() {
        (timings.gpu_bundle_raster, timings.gpu_gather) = (Some(tracer.gpu_seconds.0), Some(tracer.gpu_seconds.1));
    }
    drop(tracer);
    timings.total = start.elapsed().as_secs_f64();
    let info = &device.info;
    let capacity = settings.fragment_pool_mib * MIB / u64::from(shared::FRAGMENT_NODE_BYTES);
    let stats = BakeStats {
        device: info.name.clone(),
        device_type: info.device_type.into(),
        driver: info.driver.clone(),
        directions: settings.directions,
        bounces: settings.bounces,
        passes,
        seed: settings.seed,
        bundle_resolution: settings.bundle_resolution,
        fragment_pool_mib: settings.fragment_pool_mib,
        fragment_pool_capacity: capacity,
        peak_fragments_per_direction: peak_fragments,
        mean_fragments_per_direction: fragments_sum as f64 / directions_total.max(1) as f64,
        peak_pool_occupancy: counts.peak_pass_fragments as f64 / capacity as f64,
        tiles_per_direction: tiles * tiles,
        ray_spacing,
        bundle_passes: counts.bundle_passes,
        overflowed_passes: counts.overflowed_passes,
        retried_passes: counts.retried_passes,
        lights: lights.iter().map(|l| l.name.clone()).collect(),
        light_passes: light_templates.len() as u32,
        memory,
        receivers: texels.receivers.len(),
        vertex_receivers: texels
            .receivers
            .kinds
            .iter()
            .filter(|k| matches!(k, crate::texels::ReceiverKind::Vertex { .. }))
            .count(),
        probes: probes.len(),
        triangles: texels.indices.len() / 3,
        validation_messages: instance.validation_log().count(),
        timings,
    };
    let validation_messages = instance.validation_log().messages();
    Ok(BakeOutput { texels, resolved, lightmaps, direct_lightmaps, volume, stats, validation_messages })
}

/// Bundle-gathered irradiance plus the direct light of the punctual lights.
pub(crate) fn with_direct(bundle_light: &Resolved, direct: &[Vec3]) -> Resolved {
    let mut total = bundle_light.clone();
    for (e, d) in total.irradiance.iter_mut().zip(direct) {
        *e += *d;
    }
    total
}
