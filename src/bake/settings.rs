//! What a bake can be told, with the defaults the command line shows, and
//! the checks that refuse a setting before any work starts.

use std::sync::Arc;

use glam::Vec3;

use crate::bake::checkpoint::CheckpointSettings;
use crate::bake::regions::{FrozenCache, RegionSpec};
use crate::bake::texels::LayoutSettings;
use crate::error::{BakeError, Result};
use crate::gpu::DeviceSelection;
use crate::scene::PunctualLight;
use crate::sky::EnvironmentMap;
use crate::volume::VolumeGrid;

/// The largest [`BakeSettings::light_resolution_scale`]: 64 times the
/// direction bundles' rays per light pass.
pub const MAX_LIGHT_RESOLUTION_SCALE: u32 = 8;

/// Which tracer answers the driver's passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// Ray bundles on a Vulkan device.
    #[default]
    Vulkan,
    /// Texel-major ray casting on every CPU core (`directions` is then rays
    /// per receiver per pass).
    Cpu,
}

/// What a lightmap holds besides irradiance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Directional {
    /// Irradiance only.
    #[default]
    None,
    /// Also the L0 and L1 spherical-harmonic coefficients of the incident
    /// radiance, for normal-mapped surfaces (docs/directional.md).
    Sh1,
}

/// Everything a bake can be told.
#[derive(Debug, Clone)]
pub struct BakeSettings {
    pub backend: Backend,
    /// Global directions per bounce pass.
    pub directions: u32,
    /// Exactly this many indirect bounces as Jacobi passes of `directions`
    /// each (0 = direct light from sky and emitters only); `None` adds
    /// bounces until the estimated rest is below `bounce_tolerance`.
    pub bounces: Option<u32>,
    /// With converged bounces: stop when the light the remaining bounces
    /// would add is estimated below this fraction of the irradiance.
    pub bounce_tolerance: f32,
    pub seed: u64,
    /// The bundle screen is this many rays on a side; `None` chooses it
    /// from the texels (see [`crate::bake::screen`]).
    pub bundle_resolution: Option<u32>,
    /// Size of the fragment (linked-list node) pool.
    pub fragment_pool_mib: u64,
    /// Split tiles before rendering where their predicted fragments would
    /// overflow the pool ([`crate::bake::fragment_prediction`]).
    pub predict_fragments: bool,
    /// Reserve pool nodes with one atomic per subgroup where the device
    /// can (`glsl/bundle_fragment.glsl`); off: one per fragment.
    pub subgroup_append: bool,
    /// The gathers read the fragment pool's nodes as texels where the
    /// device's texel buffers hold the whole pool (`glsl/lists.glsl`);
    /// off: by its device address (the same lightmaps, for comparison).
    pub node_texels: bool,
    /// Tile passes dispatch only the gather workgroups whose receivers may
    /// lie in their tile, and transfer passes those without a glossy
    /// receiver apart, without the transfer's code
    /// ([`crate::bake::texel_gather`]); off: all of them, with it (the same
    /// lightmaps, for comparison).
    pub list_workgroups: bool,
    /// Turn and offset every bundle's ray grid at random
    /// ([`crate::directions::bundle_frames`]), and turn every point light's
    /// cubes ([`crate::bake::lights::light_cubes`]); off: fixed grids,
    /// whose aliasing with the geometry adds up into moiré, and one square
    /// cube per point light (for comparison).
    pub jittered_grids: bool,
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
    /// Bundles per directional light: over its disc when it has an angle,
    /// all toward it otherwise, each with its own ray-grid frame.
    pub sun_samples: u32,
    /// Cubes of light passes per point or spot light, each turned by its
    /// own random rotation and carrying its share of the intensity, so
    /// that hard shadow edges are antialiased.
    pub point_light_samples: u32,
    /// Rays on a side of each sun bundle and of each cube face of a point
    /// or spot light, as a multiple of the direction bundles': a hard
    /// shadow's edge is as sharp as its light bundle's rays are fine, where
    /// a direction's is one of hundreds. Emitter samples trace at it
    /// where their count times the scale squared is at most `directions`,
    /// else at the directions' resolution (`lights::fine_emitter_samples`).
    pub light_resolution_scale: u32,
    /// Light samples on small emissive surfaces, split over them by power
    /// and at least [`crate::bake::emitters::PATCH_SAMPLES`] per patch (see
    /// [`crate::bake::emitters`]); 0 leaves every emitter to the bundles.
    pub emitter_samples: u32,
    /// Light samples on the brightest directly lit surfaces, for their
    /// first bounce (see [`crate::bake::bounce_lights`]); 0 leaves it to
    /// the bundles.
    pub bounce_light_samples: u32,
    /// Also keep direct (punctual-light) and bundle-gathered light apart.
    pub split_direct: bool,
    /// Directional lightmaps (`--directional sh1`).
    pub directional: Directional,
    /// Glossy interreflection through the transfer atlas (`--glossy`).
    pub glossy: crate::bake::glossy::GlossyMode,
    pub layout: LayoutSettings,
    /// Bake this part of the scene at full resolution, the rest as
    /// proxies or frozen ([`crate::bake::regions`]); `None` bakes it all.
    pub region: Option<RegionSpec>,
    /// Side scale of proxy and frozen lightmaps.
    pub proxy_scale: f32,
    /// Trace the rays far from the region coarser, at the ray spacing over
    /// `proxy_scale` ([`crate::bake::far_rays`]).
    pub coarse_far_rays: bool,
    /// Move texel samples buried in other geometry out of it, where it is
    /// near ([`crate::bake::buried_samples`]).
    pub lift_buried_samples: bool,
    /// Make the texels on both sides of smooth UV seams agree
    /// ([`crate::bake::seams`]).
    pub stitch_seams: bool,
    /// Filter the lightmaps with the edge-stopping à-trous filter
    /// ([`crate::bake::denoise`]).
    pub denoise: bool,
    /// The previous bake whose lightmaps outside the region stay fixed.
    pub frozen: Option<Arc<FrozenCache>>,
    /// Save the bake's state as it goes, and resume from it
    /// ([`crate::bake::checkpoint`]).
    pub checkpoint: Option<CheckpointSettings>,
    /// An irradiance volume to bake with the same bundles.
    pub volume: Option<VolumeGrid>,
    pub device: DeviceSelection,
    pub validate: bool,
}

impl Default for BakeSettings {
    fn default() -> Self {
        BakeSettings {
            backend: Backend::Vulkan,
            directions: 512,
            bounces: None,
            bounce_tolerance: 1e-3,
            seed: 1,
            bundle_resolution: None,
            fragment_pool_mib: 64,
            predict_fragments: true,
            subgroup_append: true,
            node_texels: true,
            jittered_grids: true,
            list_workgroups: true,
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
            point_light_samples: 4,
            light_resolution_scale: 3,
            emitter_samples: 48,
            bounce_light_samples: 128,
            split_direct: false,
            directional: Directional::None,
            glossy: crate::bake::glossy::GlossyMode::On,
            layout: LayoutSettings::default(),
            region: None,
            proxy_scale: crate::bake::regions::DEFAULT_PROXY_SCALE,
            coarse_far_rays: true,
            lift_buried_samples: true,
            stitch_seams: true,
            denoise: false,
            frozen: None,
            checkpoint: None,
            volume: None,
            device: DeviceSelection::Auto,
            validate: false,
        }
    }
}

impl BakeSettings {
    /// Refuses settings that no bake could use, naming the option.
    pub fn check(&self) -> Result<()> {
        let invalid = |setting, problem: &str| Err(BakeError::InvalidSetting { setting, problem: problem.into() });
        if self.directions == 0 {
            return invalid("--directions", "must be at least 1");
        }
        if !(self.bounce_tolerance.is_finite() && self.bounce_tolerance > 0.0 && self.bounce_tolerance < 1.0) {
            return invalid("--bounce-tolerance", "must be a fraction in (0, 1)");
        }
        if self.bundle_resolution.is_some_and(|r| r < 16) {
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
        if self.point_light_samples == 0 {
            return invalid("--point-light-samples", "must be at least 1");
        }
        if !(1..=MAX_LIGHT_RESOLUTION_SCALE).contains(&self.light_resolution_scale) {
            return invalid("--light-resolution-scale", &format!("must be 1 to {MAX_LIGHT_RESOLUTION_SCALE}"));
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
        if self.backend == Backend::Cpu && self.volume.is_some() {
            return invalid(
                "--backend cpu",
                "the CPU backend does not bake irradiance volumes; use the Vulkan backend",
            );
        }
        if !(self.proxy_scale.is_finite() && self.proxy_scale > 0.0 && self.proxy_scale <= 1.0) {
            return invalid("--proxy-scale", "must be a fraction in (0, 1]");
        }
        if self.frozen.is_some() && self.region.is_none() {
            return invalid("--previous", "freezes the lightmaps outside --only or --region; give one of them");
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
