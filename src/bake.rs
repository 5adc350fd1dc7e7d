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

use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;
use serde::Serialize;

use crate::directions::{bundle_directions, screen_basis};
use crate::error::{BakeError, Result};
use crate::gpu::{
    shaders, shared, Buffer, BufferDesc, ComputePipeline, DescriptorSet, DescriptorSetLayout, Device,
    DeviceSelection, GraphicsPipeline, Instance, PipelineLayout, Submitter,
};
use crate::resolve::{lightmap_images, radiance_cache, resolve, Resolved};
use crate::scene::Scene;
use crate::texels::{rasterize_texels, LayoutSettings, TexelData};

const MIB: u64 = 1 << 20;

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
    /// Directions recorded into one submission.
    pub directions_per_submit: u32,
    /// Uniform sky radiance for escaped rays.
    pub sky: Vec3,
    pub layout: LayoutSettings,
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
            sky: Vec3::ZERO,
            layout: LayoutSettings::default(),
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
        if !self.sky.is_finite() || self.sky.min_element() < 0.0 {
            return invalid("--sky", "must be three finite, non-negative radiances");
        }
        let layout = &self.layout;
        if layout.fixed_resolution == Some(0) || layout.min_resolution == 0 || layout.min_resolution > layout.max_resolution {
            return invalid("--resolution/--min-resolution/--max-resolution", "resolutions must be positive and min ≤ max");
        }
        if !(layout.texels_per_meter.is_finite() && layout.texels_per_meter > 0.0) {
            return invalid("--texels-per-meter", "must be a positive number");
        }
        Ok(())
    }
}

/// How far a bake has come.
#[derive(Debug, Clone, Copy)]
pub struct BakeProgress {
    pub pass: u32,
    pub passes: u32,
    pub directions_done: u64,
    pub directions_total: u64,
}

/// Wall-clock seconds per stage.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageTimings {
    pub rasterize_texels: f64,
    pub gpu_setup: f64,
    pub trace_and_gather: f64,
    pub resolve: f64,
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
    pub receivers: usize,
    pub vertex_receivers: usize,
    pub triangles: usize,
    pub validation_messages: u64,
    pub timings: StageTimings,
}

/// A finished bake.
pub struct BakeOutput {
    pub texels: TexelData,
    /// The last pass's irradiance per receiver.
    pub resolved: Resolved,
    /// Irradiance per lightmap texel (row-major, dilated), per lightmap.
    pub lightmaps: Vec<Vec<Vec3>>,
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
    pub sky_radiance: [f32; 4],
    pub resolution: u32,
    pub node_capacity: u32,
    pub direction_index: u32,
    pub texel_count: u32,
}

/// The GPU side of a bake: buffers, descriptors and pipelines.
struct BundleTracer {
    submitter: Submitter,
    gather: ComputePipeline,
    raster: GraphicsPipeline,
    pipeline_layout: PipelineLayout,
    descriptor_set: DescriptorSet,
    _set_layout: DescriptorSetLayout,
    radiance_cache: Buffer,
    accumulators: Buffer,
    heads: Buffer,
    _nodes: Buffer,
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
    fn new(device: &Arc<Device>, texels: &TexelData, settings: &BakeSettings) -> Result<Self> {
        let max_range = device.info.max_storage_buffer_range;
        let pool_bytes = settings.fragment_pool_mib * MIB;
        if pool_bytes > max_range {
            return Err(BakeError::InvalidSetting {
                setting: "--fragment-pool-mib",
                problem: format!(
                    "{} MiB exceeds the largest storage buffer {} can bind ({} MiB); choose at most {}",
                    settings.fragment_pool_mib,
                    device.info.name,
                    max_range / MIB,
                    max_range / MIB
                ),
            });
        }
        let resolution = settings.bundle_resolution;
        let head_bytes = u64::from(resolution) * u64::from(resolution) * 4;
        if resolution > device.info.max_viewport_dimensions[0].min(device.info.max_viewport_dimensions[1])
            || head_bytes > max_range
        {
            return Err(BakeError::InvalidSetting {
                setting: "--bundle-resolution",
                problem: format!("{resolution} is beyond what {} can render in one pass", device.info.name),
            });
        }
        let node_capacity = pool_bytes / u64::from(shared::FRAGMENT_NODE_BYTES);

        let mut submitter = Submitter::new(device, "bake")?;
        let vertices = storage_with(device, &mut submitter, "bundle vertices", bytemuck::cast_slice(&texels.vertices))?;
        let mut index_desc = BufferDesc::storage("bundle indices", (texels.indices.len() * 4) as u64);
        index_desc.usage |= ash::vk::BufferUsageFlags::INDEX_BUFFER;
        let indices = Buffer::new(device, index_desc)?;
        submitter.upload(&indices, bytemuck::cast_slice(&texels.indices))?;
        let lightmap_infos = storage_with(device, &mut submitter, "lightmap infos", bytemuck::cast_slice(&texels.lightmap_infos()))?;
        let samples = storage_with(device, &mut submitter, "texel samples", bytemuck::cast_slice(&texels.receivers.samples))?;
        let radiance_cache = Buffer::new(
            device,
            BufferDesc::storage("radiance cache", u64::from(texels.cache_len.max(1)) * u64::from(shared::RADIANCE_ENTRY_BYTES)),
        )?;
        let accumulators = Buffer::new(
            device,
            BufferDesc::storage("accumulators", (texels.receivers.len().max(1) as u64) * u64::from(shared::ACCUMULATOR_BYTES)),
        )?;
        let heads = Buffer::new(device, BufferDesc::storage("list heads", head_bytes))?;
        let nodes = Buffer::new(device, BufferDesc::storage("fragment pool", pool_bytes))?;
        let fragment_counter = Buffer::new(device, BufferDesc::storage("fragment counter", 4))?;
        let counter_log = Buffer::new(
            device,
            BufferDesc::readback("fragment counts per direction", u64::from(settings.directions_per_submit) * 4),
        )?;

        let set_layout = DescriptorSetLayout::storage_buffers(
            device,
            "bake bindings",
            &[
                shared::BINDING_VERTICES,
                shared::BINDING_LIGHTMAPS,
                shared::BINDING_RADIANCE_CACHE,
                shared::BINDING_HEADS,
                shared::BINDING_NODES,
                shared::BINDING_FRAGMENT_COUNTER,
                shared::BINDING_TEXEL_SAMPLES,
                shared::BINDING_ACCUMULATORS,
            ],
        )?;
        let descriptor_set = DescriptorSet::new(device, "bake bindings", &set_layout)?;
        descriptor_set.write_buffers(&[
            (shared::BINDING_VERTICES, &vertices),
            (shared::BINDING_LIGHTMAPS, &lightmap_infos),
            (shared::BINDING_RADIANCE_CACHE, &radiance_cache),
            (shared::BINDING_HEADS, &heads),
            (shared::BINDING_NODES, &nodes),
            (shared::BINDING_FRAGMENT_COUNTER, &fragment_counter),
            (shared::BINDING_TEXEL_SAMPLES, &samples),
            (shared::BINDING_ACCUMULATORS, &accumulators),
        ]);
        let pipeline_layout = PipelineLayout::new(device, "bake pipeline layout", &set_layout, shared::BUNDLE_PUSH_BYTES)?;
        let raster = GraphicsPipeline::attachmentless(
            device,
            "trace bundle",
            &pipeline_layout,
            shaders::BUNDLE_VERT,
            shaders::BUNDLE_FRAG,
        )?;
        let gather = ComputePipeline::new(device, &pipeline_layout, shaders::GATHER_COMP)?;
        Ok(BundleTracer {
            submitter,
            gather,
            raster,
            pipeline_layout,
            descriptor_set,
            _set_layout: set_layout,
            radiance_cache,
            accumulators,
            heads,
            _nodes: nodes,
            fragment_counter,
            counter_log,
            indices,
            _vertices: vertices,
            _lightmap_infos: lightmap_infos,
            _samples: samples,
            node_capacity,
        })
    }

    /// Records "trace a bundle" and "gather" for each direction of a batch,
    /// submits, and returns each direction's fragment count.
    fn trace_batch(&mut self, pushes: &[BundlePush], receivers: u32) -> Result<Vec<u64>> {
        let groups = receivers.div_ceil(shared::GATHER_WORKGROUP_SIZE);
        let index_count = self.indices.size() as u32 / 4;
        let resolution = pushes.first().map_or(0, |p| p.resolution);
        let Self {
            submitter,
            gather,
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
            for (slot, push) in pushes.iter().enumerate() {
                let bytes = bytemuck::bytes_of(push);
                recorder.begin_label("trace bundle");
                recorder.fill(&*heads, shared::LIST_END);
                recorder.fill(&*fragment_counter, 0);
                recorder.barrier();
                recorder.draw_attachmentless(
                    &*raster,
                    &*pipeline_layout,
                    &*descriptor_set,
                    bytes,
                    &*indices,
                    index_count,
                    resolution,
                    resolution,
                );
                recorder.end_label();
                recorder.barrier();
                recorder.copy(&*fragment_counter, 0, &*counter_log, slot as u64 * 4, 4);
                recorder.begin_label("gather");
                recorder.dispatch(&*gather, &*pipeline_layout, &*descriptor_set, bytes, groups);
                recorder.end_label();
                recorder.barrier();
            }
            Ok(())
        })?;
        let counts: &[u32] = bytemuck::cast_slice(&counter_log.read()?[..pushes.len() * 4]);
        Ok(counts.iter().map(|&c| u64::from(c)).collect())
    }
}

/// Runs a whole bake of `scene`.
pub fn bake(scene: &Scene, settings: &BakeSettings, progress: &mut dyn FnMut(&BakeProgress)) -> Result<BakeOutput> {
    settings.check()?;
    let start = Instant::now();
    let mut timings = StageTimings::default();

    let texels = rasterize_texels(scene, &settings.layout);
    timings.rasterize_texels = start.elapsed().as_secs_f64();
    if texels.lightmaps.is_empty() {
        return Err(BakeError::InvalidScene {
            path: scene.path.clone(),
            problem: "no mesh has the lightmap UV set, so there is nothing to bake (see --uv-set)".into(),
        });
    }

    let setup_start = Instant::now();
    let instance = Instance::new(settings.validate)?;
    let device = Device::new(instance.clone(), &settings.device)?;
    let mut tracer = BundleTracer::new(&device, &texels, settings)?;
    timings.gpu_setup = setup_start.elapsed().as_secs_f64();

    let passes = settings.bounces + 1;
    let directions_total = u64::from(passes) * u64::from(settings.directions);
    let receivers = texels.receivers.len() as u32;
    let mut directions_done = 0u64;
    let mut peak_fragments = 0u64;
    let mut fragments_sum = 0u64;
    let mut resolved: Option<Resolved> = None;

    for pass in 0..passes {
        let resolve_start = Instant::now();
        let cache = radiance_cache(&texels, resolved.as_ref());
        tracer.submitter.upload(&tracer.radiance_cache, bytemuck::cast_slice(&cache))?;
        let accumulators = &tracer.accumulators;
        tracer.submitter.submit("clear accumulators", |recorder| {
            recorder.fill(accumulators, 0);
            recorder.barrier();
            Ok(())
        })?;
        timings.resolve += resolve_start.elapsed().as_secs_f64();

        let trace_start = Instant::now();
        let directions = bundle_directions(settings.directions, settings.seed, pass);
        let pushes: Vec<BundlePush> = directions
            .iter()
            .enumerate()
            .map(|(k, &d)| {
                let (u, v) = screen_basis(d);
                BundlePush {
                    axis_u: u.extend(0.0).to_array(),
                    axis_v: v.extend(0.0).to_array(),
                    axis_d: d.extend(0.0).to_array(),
                    center_radius: texels.center.extend(texels.radius).to_array(),
                    sky_radiance: settings.sky.extend(0.0).to_array(),
                    resolution: settings.bundle_resolution,
                    node_capacity: tracer.node_capacity.min(u64::from(u32::MAX)) as u32,
                    direction_index: k as u32,
                    texel_count: receivers,
                }
            })
            .collect();
        for (batch_index, batch) in pushes.chunks(settings.directions_per_submit as usize).enumerate() {
            let counts = tracer.trace_batch(batch, receivers)?;
            for (slot, &count) in counts.iter().enumerate() {
                if count > tracer.node_capacity {
                    let needed_mib = (count * u64::from(shared::FRAGMENT_NODE_BYTES)).div_ceil(MIB);
                    return Err(BakeError::FragmentPoolOverflow {
                        direction: (batch_index * settings.directions_per_submit as usize + slot) as u32,
                        needed: count,
                        capacity: tracer.node_capacity,
                        pool_mib: settings.fragment_pool_mib,
                        suggested_mib: needed_mib + needed_mib / 4 + 1,
                    });
                }
                peak_fragments = peak_fragments.max(count);
                fragments_sum += count;
            }
            directions_done += batch.len() as u64;
            progress(&BakeProgress { pass, passes, directions_done, directions_total });
        }
        timings.trace_and_gather += trace_start.elapsed().as_secs_f64();

        let resolve_start = Instant::now();
        let bytes = tracer.submitter.download(&tracer.accumulators)?;
        let sums: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        resolved = Some(resolve(&sums[..receivers as usize], settings.directions));
        timings.resolve += resolve_start.elapsed().as_secs_f64();
    }

    let resolved = resolved.unwrap_or_else(|| resolve(&[], settings.directions));
    let lightmaps = lightmap_images(&texels, &resolved);
    device.wait_idle()?;
    drop(tracer);
    timings.total = start.elapsed().as_secs_f64();
    let info = &device.info;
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
        fragment_pool_capacity: settings.fragment_pool_mib * MIB / u64::from(shared::FRAGMENT_NODE_BYTES),
        peak_fragments_per_direction: peak_fragments,
        mean_fragments_per_direction: fragments_sum as f64 / directions_total.max(1) as f64,
        receivers: texels.receivers.len(),
        vertex_receivers: texels
            .receivers
            .kinds
            .iter()
            .filter(|k| matches!(k, crate::texels::ReceiverKind::Vertex { .. }))
            .count(),
        triangles: texels.indices.len() / 3,
        validation_messages: instance.validation_log().count(),
        timings,
    };
    let validation_messages = instance.validation_log().messages();
    Ok(BakeOutput { texels, resolved, lightmaps, stats, validation_messages })
}
