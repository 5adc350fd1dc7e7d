//! Bake stage "sample lit surfaces": the brightest lit surfaces light the
//! pass that gives the result as lights.
//!
//! A surface that the light makes far brighter than the rest of the scene
//! (the cove behind the top of `vr-gallery`'s walls, lit by the LED strips
//! inside it) is, for the light it reflects, a small emitter: every
//! receiver shares each direction, so a direction either meets it or misses
//! it for a whole region at once, and the directions' hits print streaks
//! across the room that only many more directions thin out. Such surfaces
//! are sampled as lights, as small emitters are for the direct light
//! ([`crate::bake::emitters`]), in the one pass whose gather is the result
//! (Jacobi's last, the converged bake's final gather): each of their
//! texels is a square of its surface with the outgoing radiance `ρ/π · E`
//! of that pass's cache, the squares are merged per plane into patches,
//! and points on the patches become one-sided lights traced by light
//! bundles, each adding its share of its patch's exact irradiance where
//! its point is visible. Their reflected light leaves that pass's radiance
//! cache, whose gather gets the light passes' irradiance instead, so
//! nothing is counted twice (`bounces.rs`). The earlier passes' caches keep
//! them: their streaks reach the result only averaged over its directions.
//!
//! **Which texels.** The lightmap texels of diffuse surfaces (not glossy
//! ones, whose outgoing light is not `ρ/π · E`; not vertices, nor texels
//! inside geometry) whose reflected radiance is at least [`BRIGHTNESS`]
//! times the mean of all texels' (weighted by area). They are sampled, with
//! `--bounce-light-samples` in all, when together they carry at least
//! [`MIN_POWER_SHARE`] of all the light the texels reflect: otherwise the
//! bright spots are few and the bundles meet them well enough (the Cornell
//! box's lamp surround is not sampled; `vr-gallery`'s cove is: 3% of the
//! area, two thirds of the reflected light). A bake with `--bounces 0`
//! has no reflected light in its result; a region bake's cache is partly
//! frozen and keeps its light in the bundles; a bake without lights (sky
//! and bundled emitters only) has its light spread and builds no light
//! passes.

use glam::Vec3;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::Serialize;

use crate::bake::emitters::{luminance, sample_squares, SurfaceSquare};
use crate::bake::resolve::Resolved;
use crate::bake::settings::BakeSettings;
use crate::bake::texels::{ReceiverKind, TexelData, SAMPLES_PER_TEXEL};
use crate::scene::PunctualLight;

/// Texels whose reflected radiance is at least this many times the
/// mean are bright enough to sample.
pub const BRIGHTNESS: f32 = 8.0;

/// The bright texels are sampled when they carry at least this share of
/// the reflected power.
pub const MIN_POWER_SHARE: f32 = 0.1;

/// The lit surfaces sampled as lights, as `bake.json` reports them.
#[derive(Debug, Clone, Serialize)]
pub struct BounceLightRecord {
    /// Texels at least [`BRIGHTNESS`] times the mean reflected radiance.
    pub bright_texels: usize,
    /// Their share of the texels' area.
    pub area_share: f32,
    /// Their share of the light the texels reflect.
    pub power_share: f32,
    /// Light samples on them; 0 when the bundles carry their light.
    pub samples: u32,
    /// The patches the samples stand for.
    pub patches: usize,
    /// The texels the samples stand for (the rest stay in the cache).
    pub sampled_texels: usize,
    /// Why they are or are not sampled.
    pub rule: &'static str,
}

/// The lit surfaces chosen to light the result's pass.
#[derive(Debug, Clone)]
pub struct BounceLights {
    pub lights: Vec<PunctualLight>,
    /// Per receiver: its reflected light is carried by `lights`.
    pub sampled: Vec<bool>,
    pub record: BounceLightRecord,
}

/// How many light samples on lit surfaces a bake with `lights` may add: its
/// tracer's room for them.
pub fn reserved_samples(settings: &BakeSettings, lights: &[PunctualLight], texels: &TexelData) -> u32 {
    let bounces = settings.bounces != Some(0);
    if lights.is_empty() || !bounces || settings.region.is_some() || texels.diffuse_through_atlas {
        0
    } else {
        settings.bounce_light_samples
    }
}

/// The lit surfaces to sample under a cache that reflects `irradiance`, by
/// the rule of the module doc; `None` where the bake has no room for them
/// ([`reserved_samples`]) or no texel reflects any light.
pub fn select(
    texels: &TexelData,
    lights: &[PunctualLight],
    irradiance: &Resolved,
    settings: &BakeSettings,
) -> Option<BounceLights> {
    let count = reserved_samples(settings, lights, texels);
    if count == 0 {
        return None;
    }
    let receivers = &texels.receivers;
    // The texels that may be sampled, by the world area they stand for.
    let texel_area = |r: usize| match receivers.kinds[r] {
        ReceiverKind::Texel { .. } if !receivers.buried[r] && !irradiance.invalid[r] => receivers.world_area[r],
        _ => 0.0,
    };
    let diffuse = |r: usize| !receivers.specular[r].glossy_material;
    let reflected: Vec<Vec3> =
        (0..receivers.len()).map(|r| receivers.albedo[r] * irradiance.irradiance[r] / std::f32::consts::PI).collect();
    let area: f64 = (0..receivers.len()).map(|r| f64::from(texel_area(r))).sum();
    let power: f64 = reflected.iter().enumerate().map(|(r, l)| f64::from(texel_area(r) * luminance(*l))).sum();
    if power <= 0.0 {
        return None;
    }
    let threshold = BRIGHTNESS * (power / area) as f32;
    let bright: Vec<usize> = (0..receivers.len())
        .filter(|&r| texel_area(r) > 0.0 && diffuse(r) && luminance(reflected[r]) >= threshold)
        .collect();
    let share = |f: &dyn Fn(usize) -> f64, total: f64| (bright.iter().fold(0.0, |sum, &r| sum + f(r)) / total) as f32;
    let mut record = BounceLightRecord {
        bright_texels: bright.len(),
        area_share: share(&|r| f64::from(texel_area(r)), area),
        power_share: share(&|r| f64::from(texel_area(r) * luminance(reflected[r])), power),
        samples: 0,
        patches: 0,
        sampled_texels: 0,
        rule: "",
    };
    let mut sampled = vec![false; receivers.len()];
    if record.power_share < MIN_POWER_SHARE {
        record.rule = "bundles: the bright texels reflect too little of the light";
        return Some(BounceLights { lights: Vec::new(), sampled, record });
    }
    let squares: Vec<SurfaceSquare> = bright
        .iter()
        .map(|&r| {
            let samples = &receivers.samples[r * SAMPLES_PER_TEXEL..(r + 1) * SAMPLES_PER_TEXEL];
            let points: Vec<Vec3> = samples.iter().map(|s| Vec3::from_slice(&s.position[..3])).collect();
            let center = points.iter().sum::<Vec3>() / points.len() as f32;
            SurfaceSquare {
                points,
                center,
                normal: Vec3::from_slice(&samples[0].geometric_normal[..3]),
                side: texel_area(r).sqrt(),
                radiance: reflected[r],
            }
        })
        .collect();
    let mut rng = Pcg64::seed_from_u64(settings.seed ^ 0xB0C7_5E11);
    let (lights, chosen, patches) = sample_squares(&squares, count, texels.radius, "lit surface sample", &mut rng);
    for (&r, &chosen) in bright.iter().zip(&chosen) {
        sampled[r] = chosen;
    }
    record.samples = lights.len() as u32;
    record.patches = patches;
    record.sampled_texels = chosen.iter().filter(|&&c| c).count();
    record.rule = if lights.is_empty() {
        "bundles: no plane of them bright enough to sample"
    } else {
        "sampled: small and bright"
    };
    Some(BounceLights { lights, sampled, record })
}
