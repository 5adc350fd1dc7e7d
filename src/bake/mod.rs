//! The bake: a short driver over named stages, with two backends.
//!
//! 1. **lay out receivers** ([`texels`]): lightmap layout, receivers and
//!    bundle geometry, on the CPU, leaving out of the bundles' emission the
//!    small emitters that **sample emitters** ([`emitters`]) turns into
//!    lights.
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
pub mod bounces;
pub mod bundle_tracer;
pub mod cpu_tracer;
pub mod cut_outs;
pub mod emitters;
pub mod fragment_prediction;
pub mod glossy;
pub mod lights;
pub mod memory;
pub mod probe_gather;
pub mod resolve;
pub mod resources;
pub mod scene_bvh;
pub mod screen;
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

/// Runs a whole bake of `scene` on the backend `settings` names.
pub fn bake(scene: &Scene, settings: &BakeSettings, events: &mut dyn FnMut(BakeEvent<'_>)) -> Result<BakeOutput> {
    settings.check()?;
    let start = Instant::now();
    let mut timings = StageTimings::default();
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
    timings.rasterize_texels = start.elapsed().as_secs_f64();

    let setup = Instant::now();
    let lights = lights::bake_lights(scene, settings, emitters.lights(&texels, settings));
    let mut tracer: Box<dyn Tracer + '_> = match settings.backend {
        Backend::Vulkan => {
            let screen = screen::bundle_screen(scene, &texels, settings)?;
            let tracer = BundleTracer::new(&texels, &lights, screen, settings)?;
            events(BakeEvent::Plan(tracer.memory_plan()));
            Box::new(tracer)
        }
        Backend::Cpu => Box::new(CpuTracer::new(&texels, &lights, settings)),
    };
    timings.gpu_setup = setup.elapsed().as_secs_f64();

    let direct = tracer.direct_light(&mut timings)?;
    let bounces = bounces::bounce_passes(tracer.as_mut(), &texels, &direct.irradiance, settings, &mut timings, events)?;
    let bundle_light = bounces.light;
    let volume = tracer.volume()?;
    let report = tracer.finish(&mut timings)?;

    let resolved = bundle_light.with_direct_light(&direct);
    let lightmaps = lightmap_images(&texels, &resolved);
    let direct_lightmaps = settings.split_direct.then(|| {
        let direct_only = Resolved { irradiance: direct.irradiance.clone(), ..resolved.clone() };
        (lightmap_images(&texels, &direct_only), lightmap_images(&texels, &bundle_light))
    });
    let sh1_lightmaps = crate::directional::sh1_lightmaps(&texels, &resolved);
    let (glossy_materials, glossy_warnings) = glossy::glossy_materials(scene, settings.glossy);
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
        vertex_receivers: texels.receivers.kinds.iter().filter(|k| matches!(k, ReceiverKind::Vertex { .. })).count(),
        probes: settings.volume.as_ref().map_or(0, |g| g.probe_count()),
        triangles: texels.indices.len() / 3,
        tessellation: texels.tessellator.report(scene).map(|tessellation| tessellation::TessellationReport {
            device_difference: report.tessellation_difference,
            ..tessellation
        }),
        warnings: report.warnings.into_iter().chain(glossy_warnings).collect(),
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
