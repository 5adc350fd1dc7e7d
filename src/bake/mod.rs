//! The bake: a short driver over named stages, with two backends.
//!
//! 1. **lay out receivers** ([`texels`]): lightmap layout, receivers and
//!    bundle geometry, on the CPU, leaving out of the bundles' emission the
//!    small emitters that **sample emitters** ([`emitters`]) turns into
//!    lights.
//!    With a region ([`regions`]) the rest of the scene is laid out as
//!    proxies or frozen; for the bundles, **measure edge clearance**
//!    ([`edge_clearance`]) gives each sample its distance to junctions.
//! 2. **build the tracer** ([`tracer::Tracer`]): the ray-bundle tracer on
//!    a Vulkan device ([`bundle_tracer`]), with its screen chosen from the
//!    texels ([`screen`]) and its memory plan checked first, or the
//!    texel-major CPU tracer ([`cpu_tracer`]).
//! 3. **direct light** from the punctual lights and emitter samples
//!    ([`lights`]), once.
//! 4. **bounces** ([`bounces`]): for each bounce pass a **radiance
//!    cache** ([`resolve`]), then **trace a pass** (every receiver gathers
//!    what its rays meet), then **resolve** its sums to irradiance.
//! 5. **volume** and **assemble**: the probes' SH, the dilated lightmaps,
//!    the direct/indirect split and the stats ([`stats`]).
//!
//! The bounce scheme lives in [`bounces`]: exactly `--bounces b` Jacobi
//! passes, or by default a bounce-by-bounce sum that stops when the rest is
//! estimated below `--bounce-tolerance`. Its light plus the direct light is
//! the result.

pub mod bilinear;
pub mod bounce_lights;
pub mod bounces;
pub mod bundle_tracer;
pub mod buried_samples;
pub mod checkpoint;
pub mod cpu_tracer;
pub mod cut_outs;
pub mod denoise;
pub mod edge_clearance;
pub mod emitters;
pub mod facet_concavity;
pub mod far_rays;
pub mod fragment_prediction;
pub mod glossy;
pub mod lights;
pub mod memory;
pub mod probe_gather;
pub mod regions;
pub mod resolve;
pub mod resources;
pub mod scene_bvh;
pub mod screen;
pub mod seams;
pub mod settings;
pub mod stats;
pub mod tessellation;
pub mod tessellation_check;
pub mod texel_gather;
pub mod texels;
pub mod tile_queue;
pub mod tracer;
pub mod transfer_atlas;

use std::time::Instant;

use glam::Vec3;

pub use settings::{Backend, BakeSettings, Directional};
pub use stats::{BakeEvent, BakeProgress, BakeStats, BundleStats, StageTimings};

use crate::error::Result;
use crate::scene::{LightKind, Scene};
use crate::volume::IrradianceVolume;
use bundle_tracer::BundleTracer;
use cpu_tracer::CpuTracer;
use emitters::EmitterSelection;
use resolve::{lightmap_images, Resolved};
use texels::{ReceiverKind, TexelData};
use tracer::Tracer;

/// Irradiance per texel of one lightmap, row-major, row 0 at v = 0.
pub type LightmapImage = Vec<Vec3>;

/// A finished bake.
pub struct BakeOutput {
    pub texels: TexelData,
    /// The irradiance per receiver: the last pass plus direct light.
    pub resolved: Resolved,
    /// Irradiance per lightmap texel (dilated), per lightmap.
    pub lightmaps: Vec<LightmapImage>,
    /// With `split_direct`: (direct, everything else) per lightmap.
    pub direct_lightmaps: Option<(Vec<LightmapImage>, Vec<LightmapImage>)>,
    /// With `--directional sh1`: per lightmap, its SH layers
    /// ([`crate::directional::SH1_LAYERS`]).
    pub sh1_lightmaps: Option<Vec<[LightmapImage; 4]>>,
    pub volume: Option<IrradianceVolume>,
    pub stats: BakeStats,
    /// What the validation layer said, if anything.
    pub validation_messages: Vec<String>,
}

/// A bake's inputs laid out, before any device work.
struct Prepared<'s> {
    emitters: EmitterSelection,
    texels: TexelData,
    lights: Vec<crate::scene::PunctualLight>,
    /// The bundle screen, for the Vulkan backend.
    screen: Option<screen::BundleScreen>,
    settings: &'s BakeSettings,
}

impl<'s> Prepared<'s> {
    /// Stages "sample emitters" and "lay out receivers", and the screen.
    fn new(scene: &Scene, settings: &'s BakeSettings) -> Result<Self> {
        settings.check()?;
        let emitters = EmitterSelection::select(scene, settings);
        let mut texels = texels::layout_receivers(scene, settings, &emitters)?;
        glossy::route_through_atlas(&mut texels, settings.glossy);
        if settings.backend == Backend::Cpu && !texels.tessellator.is_empty() {
            return Err(crate::error::BakeError::InvalidSetting {
                setting: "--backend",
                problem: "the cpu backend traces base meshes only, and this scene tessellates; bake it with \
                          --backend vulkan, or with --tessellation off"
                    .into(),
            });
        }
        let lights = lights::bake_lights(scene, settings, emitters.lights(&texels, settings));
        let screen = match settings.backend {
            Backend::Vulkan => Some(screen::bundle_screen(scene, &texels, settings)?),
            Backend::Cpu => None,
        };
        Ok(Prepared { emitters, texels, lights, screen, settings })
    }

    /// The device memory the bake will allocate (none on the CPU).
    fn memory_plan(&self) -> memory::MemoryPlan {
        self.screen.as_ref().map_or_else(memory::MemoryPlan::empty, |screen| {
            bundle_tracer::memory_plan(&self.texels, &self.lights, screen, self.settings)
        })
    }
}

/// Runs a whole bake of `scene` on the backend `settings` names (with
/// `settings.region`, the region's part of a split bake).
pub fn bake(scene: &Scene, settings: &BakeSettings, events: &mut dyn FnMut(BakeEvent<'_>)) -> Result<BakeOutput> {
    let start = Instant::now();
    let prepared = Prepared::new(scene, settings)?;
    run(scene, prepared, start, events)
}

/// Bakes `scene` whole, or, when its memory plan exceeds
/// `--vram-budget-mib` (or, without one, the device's memory), as regions
/// one after another, each of which fits
/// ([`regions`]); one output per region, each holding its region's
/// lightmaps as [`LightmapRole::Baked`](regions::LightmapRole::Baked).
pub fn bake_split(
    scene: &Scene,
    settings: &BakeSettings,
    events: &mut dyn FnMut(BakeEvent<'_>),
) -> Result<Vec<BakeOutput>> {
    let start = Instant::now();
    let prepared = Prepared::new(scene, settings)?;
    if settings.region.is_some() || prepared.screen.is_none() {
        return Ok(vec![run(scene, prepared, start, events)?]);
    }
    let whole = prepared.memory_plan();
    let budget = match settings.vram_budget_mib {
        Some(budget) => budget,
        None => match device_memory_mib(settings)? {
            Some(device) if whole.device_local_bytes > device * memory::MIB => device,
            _ => return Ok(vec![run(scene, prepared, start, events)?]),
        },
    };
    if whole.check(Some(budget), None).is_ok() {
        return Ok(vec![run(scene, prepared, start, events)?]);
    }
    drop(prepared);
    let settings = &BakeSettings { vram_budget_mib: Some(budget), ..settings.clone() };
    let plan = plan_regions(scene, settings, None).map_err(|e| match e {
        crate::error::BakeError::InvalidSetting { setting: "--vram-budget-mib", problem } => {
            crate::error::BakeError::InvalidSetting {
                setting: "--vram-budget-mib",
                problem: format!(
                    "the whole scene needs {:.1} MiB and no split into regions fits: {problem}",
                    whole.device_local_bytes as f64 / memory::MIB as f64
                ),
            }
        }
        other => other,
    })?;
    events(BakeEvent::Regions(&plan));
    plan.regions
        .iter()
        .enumerate()
        .map(|(k, region)| {
            let region_settings = region.settings(settings, k);
            bake(scene, &region_settings, events)
        })
        .collect()
}

/// The device-local memory of the device the bake will run on, MiB
/// (`None` where the driver reports none).
fn device_memory_mib(settings: &BakeSettings) -> Result<Option<u64>> {
    let instance = crate::gpu::Instance::new(false)?;
    let infos = crate::gpu::device::enumerate(&instance)?;
    let info = crate::gpu::device::select(&infos, &settings.device)?;
    Ok((info.device_local_bytes > 0).then_some(info.device_local_bytes / memory::MIB))
}

/// The device memory a bake of `scene` under `settings` plans, without
/// touching a device (empty on the CPU backend).
pub fn memory_plan(scene: &Scene, settings: &BakeSettings) -> Result<memory::MemoryPlan> {
    Ok(Prepared::new(scene, settings)?.memory_plan())
}

/// Generates lightmap UVs for every instance of `scene` without them
/// ([`crate::scene::unwrap`]), the triangles buried in other geometry
/// split and packed at `settings.buried_scale`
/// ([`buried_samples::triangle_burial`], [`crate::scene::refine`]; not
/// looked for at scale 1). Bake and preview both unwrap through here, so
/// they find the same cached unwraps.
pub fn generate_lightmap_uvs(
    scene: &mut Scene,
    settings: &crate::scene::unwrap::UnwrapSettings,
    cache: Option<&std::path::Path>,
) -> Result<Vec<crate::scene::unwrap::GeneratedUvs>> {
    let needs_uvs = scene.instances.iter().any(crate::scene::unwrap::needs_generated_uvs);
    if settings.buried_scale >= 1.0 || !needs_uvs {
        return scene.generate_lightmap_uvs(settings, cache, None);
    }
    let geometry = buried_samples::burial_geometry(scene);
    let bvh = scene_bvh::SceneBvh::new(&geometry);
    let test =
        |instance: usize, triangles: &[[glam::Vec3; 3]]| buried_samples::triangle_burial(&bvh, instance, triangles);
    scene.generate_lightmap_uvs(settings, cache, Some(&test))
}

/// The regions of a split bake of `scene`: `count` of them, or, without
/// a count, the fewest whose memory plans each fit `--vram-budget-mib`
/// ([`regions::plan_regions`]).
pub fn plan_regions(scene: &Scene, settings: &BakeSettings, count: Option<usize>) -> Result<regions::RegionPlan> {
    let sizes = texels::lightmap_sizes(scene, &settings.layout);
    let weights: Vec<f64> = sizes.iter().map(|s| s.map_or(0.0, |[w, h]| f64::from(w * h))).collect();
    regions::plan_regions(scene, settings, &weights, count, |region| memory_plan(scene, region))
}

/// Stages "direct light" to "assemble" of a prepared bake.
fn run(
    scene: &Scene,
    prepared: Prepared<'_>,
    start: Instant,
    events: &mut dyn FnMut(BakeEvent<'_>),
) -> Result<BakeOutput> {
    let mut timings = StageTimings::default();
    let Prepared { emitters, mut texels, lights, screen, settings } = prepared;
    let buried_samples = settings.lift_buried_samples.then(|| buried_samples::lift_buried_samples(&mut texels));
    // Only the bundles start rays off the sample, and a memory plan does
    // not need the clearance: measured here, not in `Prepared::new`.
    if screen.is_some() {
        edge_clearance::measure_edge_clearance(&mut texels);
    }
    timings.rasterize_texels = start.elapsed().as_secs_f64();

    let setup = Instant::now();
    let mut tracer: Box<dyn Tracer + '_> = match screen {
        Some(screen) => {
            let tracer = BundleTracer::new(&texels, &lights, screen, settings)?;
            events(BakeEvent::Plan(tracer.memory_plan()));
            Box::new(tracer)
        }
        None => Box::new(CpuTracer::new(&texels, &lights, settings)),
    };
    timings.gpu_setup = setup.elapsed().as_secs_f64();

    let mut checkpoint = settings
        .checkpoint
        .as_ref()
        .map(|c| checkpoint::Checkpoint::open(c, checkpoint::fingerprint(scene, settings)))
        .transpose()?;
    let direct = tracer.direct_light(&mut timings)?;
    let bounces = bounces::bounce_passes(
        tracer.as_mut(),
        &texels,
        &lights,
        &direct.irradiance,
        settings,
        &mut timings,
        events,
        checkpoint.as_mut(),
    )?;
    // The filter takes the light the bundles gathered; the punctual,
    // sampled-emitter and sampled lit-surface light is exact per texel and
    // stays as it is.
    let mut bundle_light = bounces.light;
    let denoised = settings.denoise.then(|| denoise::denoise(&texels, &mut bundle_light));
    if let Some(lit_surface_light) = &bounces.lit_surface_light {
        bundle_light = bundle_light.with_direct_light(lit_surface_light);
    }
    let volume = tracer.volume()?;
    let report = tracer.finish(&mut timings)?;

    let resolved = bundle_light.with_direct_light(&direct);
    let mut direct_lightmaps = settings.split_direct.then(|| {
        let direct_only = Resolved { irradiance: direct.irradiance.clone(), ..resolved.clone() };
        (lightmap_images(&texels, &direct_only), lightmap_images(&texels, &bundle_light))
    });
    let mut lightmaps = lightmap_images(&texels, &resolved);
    let mut sh1_lightmaps = crate::directional::sh1_lightmaps(&texels, &resolved);
    let seam_report = settings.stitch_seams.then(|| {
        let found = seams::find_seams(scene, &texels);
        let baked = seams::baked_texels(&texels, &resolved);
        if let Some((direct, indirect)) = &mut direct_lightmaps {
            seams::stitch_irradiance(&found, direct, &baked);
            seams::stitch_irradiance(&found, indirect, &baked);
        }
        if let Some(layers) = &mut sh1_lightmaps {
            for k in 0..4 {
                let mut layer: Vec<LightmapImage> = layers.iter_mut().map(|l| std::mem::take(&mut l[k])).collect();
                seams::stitch_layer(&found, &mut layer, &baked);
                for (l, image) in layers.iter_mut().zip(layer) {
                    l[k] = image;
                }
            }
        }
        seams::stitch_irradiance(&found, &mut lightmaps, &baked)
    });
    let (glossy_materials, glossy_warnings) = glossy::glossy_materials(scene, settings.glossy);
    let region = settings.region.as_ref().map(|_| regions::region_report(scene, &texels, settings));
    timings.total = start.elapsed().as_secs_f64();
    let stats = BakeStats {
        device: report.device,
        device_type: report.device_type,
        driver: report.driver,
        directions: settings.directions,
        bounce: bounces.report,
        seed: settings.seed,
        directional: settings.directional,
        glossy: settings.glossy,
        glossy_materials,
        glossy_receivers: texels.glossy_lobes.as_deref().map_or(0, glossy::glossy_count),
        bundles: report.bundles,
        lights: lights
            .iter()
            .filter(|l| !matches!(l.kind, LightKind::EmitterSample { .. }))
            .map(|l| l.name.clone())
            .collect(),
        emitters: emitters.records(),
        memory: report.memory,
        receivers: texels.receivers.len(),
        buried_samples,
        seams: seam_report,
        denoise: denoised,
        vertex_receivers: texels.receivers.kinds.iter().filter(|k| matches!(k, ReceiverKind::Vertex { .. })).count(),
        probes: settings.volume.as_ref().map_or(0, |g| g.probe_count()),
        triangles: texels.indices.len() / 3,
        tessellation: texels.tessellator.report(scene).map(|tessellation| tessellation::TessellationReport {
            device_difference: report.tessellation_difference,
            ..tessellation
        }),
        warnings: report
            .warnings
            .into_iter()
            .chain(glossy_warnings)
            .chain(region.as_ref().and_then(regions::RegionReport::partial_warning))
            .collect(),
        region,
        validation_messages: report.validation_messages.len() as u64,
        timings,
    };
    Ok(BakeOutput {
        texels,
        resolved,
        lightmaps,
        direct_lightmaps,
        sh1_lightmaps,
        volume,
        stats,
        validation_messages: report.validation_messages,
    })
}
