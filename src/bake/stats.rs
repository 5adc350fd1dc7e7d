//! What a bake reports: events while it runs (the memory plan, progress),
//! and the facts of a finished bake that go into `bake.json`.

use serde::Serialize;

use crate::bake::bounces::BounceReport;
use crate::bake::emitters::EmitterRecord;
use crate::bake::memory::MemoryPlan;

/// What a bake reports while it runs.
#[derive(Debug, Clone, Copy)]
pub enum BakeEvent<'a> {
    /// The memory plan, once checked, before the first pass.
    Plan(&'a MemoryPlan),
    /// The scene is baked as these regions, one after another.
    Regions(&'a crate::bake::regions::RegionPlan),
    Progress(BakeProgress),
}

/// How far a bake has come.
#[derive(Debug, Clone, Copy)]
pub struct BakeProgress {
    /// Where `passes` is known, how many passes ran before this one;
    /// otherwise the bounce this pass gathers (converged bakes).
    pub pass: u32,
    /// The passes in all, where they are known in advance (`--bounces`).
    pub passes: Option<u32>,
    pub directions_done: u64,
    pub directions_total: u64,
}

/// Seconds per stage: wall clock on the host, and GPU time from timestamp
/// queries where the device has them.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageTimings {
    pub rasterize_texels: f64,
    /// Device, buffers and pipelines (Vulkan), or the BVH build (CPU).
    pub gpu_setup: f64,
    /// Wall time of tracing and gathering.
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

/// How the bundle raster's fragments reserve nodes of the pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FragmentAppend {
    /// One atomic on the pool's counter per fragment.
    PerFragment,
    /// One atomic per subgroup, for all its fragments.
    PerSubgroup,
}

/// How the gathers read the fragment pool's nodes (`glsl/lists.glsl`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FragmentReads {
    /// As texels of a uniform texel buffer: vector gathers on lavapipe.
    Texels,
    /// By the pool's device address: where the device's texel buffers
    /// cannot hold the whole pool, or `--node-texels off`.
    Address,
}

/// What the ray-bundle tracer did; zero for the CPU backend.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BundleStats {
    /// Rays on a side of one tile pass, and whether `auto` chose it.
    pub bundle_resolution: u32,
    pub bundle_resolution_auto: bool,
    /// The typical (10th-percentile) texel size `auto` aims at, metres.
    pub typical_texel: f32,
    /// Rays on a side of a sun's bundle and of a point or spot light's
    /// cube face.
    pub light_bundle_resolution: u32,
    /// Rays on a side of an emitter sample's cube face: the light
    /// bundles' or a direction's (`lights::fine_emitter_samples`); 0
    /// without emitter samples.
    pub emitter_bundle_resolution: u32,
    pub fragment_pool_mib: u64,
    pub fragment_pool_capacity: u64,
    /// How fragments reserve their pool nodes: one atomic per fragment, or
    /// one per subgroup (`glsl/bundle_fragment.glsl`).
    pub fragment_append: Option<FragmentAppend>,
    /// How the gathers read the pool's nodes.
    pub fragment_reads: Option<FragmentReads>,
    pub peak_fragments_per_direction: u64,
    pub mean_fragments_per_direction: f64,
    /// Most fragments one pass put in the pool, as a fraction of it.
    pub peak_pool_occupancy: f64,
    /// Tiles each direction's screen was split into for ray density.
    pub tiles_per_direction: u32,
    /// Whether each bundle's ray grid was turned and offset at random.
    pub jittered_grids: bool,
    /// Distance between neighbouring rays of a bundle, in metres.
    pub ray_spacing: f32,
    /// Texel-gather workgroups the passes ran, those of them that ran the
    /// transfer atlas's code, and how many running every workgroup in
    /// every pass would have been (tile passes run only those that may lie
    /// in their tile; transfer passes run the transfer only where a
    /// workgroup has a glossy receiver).
    pub gather_workgroups: crate::bake::texel_gather::GatherWorkgroups,
    /// Bundle passes run, overflowed (and so split and redone), and run
    /// again as smaller tiles.
    pub bundle_passes: u64,
    pub overflowed_passes: u64,
    pub retried_passes: u64,
    /// Predicted against actual fragments, and the tiles split ahead of
    /// time (`None` with the prediction off or on the CPU backend).
    pub prediction: Option<crate::bake::tile_queue::PredictionCounts>,
    /// Bundles traced for punctual lights.
    pub light_passes: u32,
    /// A split bake's coarser rays outside its region (`None` without).
    pub far_rays: Option<crate::bake::far_rays::FarRayStats>,
}

/// The tracer a bake ran on, and what it did.
#[derive(Debug, Clone)]
pub struct TracerReport {
    pub device: String,
    pub device_type: String,
    pub driver: String,
    pub bundles: BundleStats,
    pub memory: MemoryPlan,
    /// The largest distance between the device's tessellated surface and
    /// the host's, metres ([`crate::bake::tessellation_check`]).
    pub tessellation_difference: Option<f32>,
    /// What the user should know about the bake (lightmaps the bundles
    /// serve poorly, and such).
    pub warnings: Vec<String>,
    /// What the validation layer said, if anything.
    pub validation_messages: Vec<String>,
}

/// Facts about a finished bake.
#[derive(Debug, Clone, Serialize)]
pub struct BakeStats {
    pub device: String,
    pub device_type: String,
    pub driver: String,
    pub directions: u32,
    #[serde(flatten)]
    pub bounce: BounceReport,
    pub seed: u64,
    /// `sh1`: the lightmaps carry SH layers (docs/directional.md).
    pub directional: crate::bake::Directional,
    /// `--glossy`, the materials that may reflect through the transfer
    /// atlas (metallic, or smooth, by their factors; their textures decide
    /// per texel), and the receivers that do.
    pub glossy: crate::bake::glossy::GlossyMode,
    pub glossy_materials: Vec<String>,
    pub glossy_receivers: usize,
    #[serde(flatten)]
    pub bundles: BundleStats,
    /// Punctual lights baked as direct light.
    pub lights: Vec<String>,
    /// Every emissive surface, and whether it was sampled as light.
    pub emitters: Vec<EmitterRecord>,
    pub memory: MemoryPlan,
    pub receivers: usize,
    /// Texel samples found inside other geometry, and those moved out
    /// ([`crate::bake::buried_samples`]; `None` with the stage off).
    pub buried_samples: Option<crate::bake::buried_samples::BuriedSampleCounts>,
    /// The UV seams stitched ([`crate::bake::seams`]; `None` with the
    /// stage off).
    pub seams: Option<crate::bake::seams::SeamReport>,
    /// `--denoise` ([`crate::bake::denoise`]).
    pub denoise: Option<crate::bake::denoise::DenoiseReport>,
    pub vertex_receivers: usize,
    pub probes: usize,
    pub triangles: usize,
    /// The tessellated materials and their levels, when any tessellates.
    pub tessellation: Option<crate::bake::tessellation::TessellationReport>,
    pub warnings: Vec<String>,
    /// A split bake's region: what was baked, a proxy or frozen.
    pub region: Option<crate::bake::regions::RegionReport>,
    pub validation_messages: u64,
    pub timings: StageTimings,
}
