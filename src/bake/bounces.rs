//! The bounce schemes of the driver (see `docs/bounces.md`).
//!
//! **Jacobi** (`--bounces B`): B + 1 passes of N directions; pass k
//! rasterizes `Le + ρ/π·E` of pass k − 1, so the result has exactly B
//! indirect bounces. The last pass gathers the irradiance volume's probes.
//! Where pass 0 would gather nothing (no sky, no emission left to the
//! bundles, no glossy surface), it is skipped.
//!
//! **Converged** (the default): first a radiance cache is converged bounce
//! by bounce, a Neumann series. Its pass 0 gathers emission and sky; pass
//! k ≥ 1 rasterizes only the light reflected once more, `ρ/π·ΔE(k−1)` (the
//! punctual lights' direct light joins in pass 1), under a black sky (the
//! sky came in pass 0), and gathers the next
//! bounce ΔE(k). Each bounce is an unbiased estimate of its own term, so
//! each gets its own direction count, in proportion to the share of the
//! light it is predicted to carry (`PRELIMINARY_SHARE`·N·ΔÊ/Ê, at least
//! `min_directions`; N/2 for emission and sky): a faint tail of bounces
//! costs a few directions each. The magnitudes fall
//! geometrically once the light has spread; their ratio r gives the light
//! all later bounces would add, ΔE(k)·r/(1 − r), which is added to the
//! cache. Bouncing stops when the error that tail may bring to the result
//! (`EXTRAPOLATION_ERROR` of it, reflected once more: times r) is below
//! `bounce_tolerance` of the total. Then one **final gather**
//! of N directions over the converged cache `Le + ρ/π·E` gives the result
//! (and the volume's probes): its noise is that of one pass of N, the
//! cache's own noise reaching it only averaged over N directions. A scene
//! without emission or sky skips pass 0 (emitters sampled as lights do not
//! count: their light comes with the direct light).
//!
//! **Lit surfaces sampled as lights** (`bounce_lights.rs`): the pass whose
//! gather is the result (Jacobi's last, the final gather) first picks the
//! brightest texels of its cache; their reflected light leaves its cache
//! and their light passes' irradiance comes with its result
//! (`BounceResult::lit_surface_light`).

use glam::Vec3;
use serde::Serialize;

use crate::bake::bounce_lights::{self, BounceLightRecord};
use crate::bake::checkpoint::Checkpoint;
use crate::bake::resolve::{radiance_cache, reflected_cache, DirectLight, Resolved};
use crate::bake::settings::BakeSettings;
use crate::bake::stats::{BakeEvent, BakeProgress, StageTimings};
use crate::bake::texels::TexelData;
use crate::bake::tracer::{NoCheckpoints, PassCheckpoints, PassRequest, Tracer};
use crate::error::Result;
use crate::scene::PunctualLight;
use crate::sky::Sky;

/// The converged cache's passes get this share of a pass's directions, times
/// their predicted share of the light: its noise reaches the result only
/// through one more gather, which averages it over N directions.
const PRELIMINARY_SHARE: f32 = 2.0;

/// The geometric tail added to the converged cache is taken to be off by
/// this fraction of itself: once the light has spread, every later bounce
/// has the shape of the last and falls by the same ratio, so the tail is
/// close; this is the margin the truncation estimate allows for it.
const EXTRAPOLATION_ERROR: f32 = 0.05;

/// Converged bounces stop here whatever their estimate says.
const MAX_BOUNCES: u32 = 512;

/// A bounce ratio at or above this is treated as this, so that a noisy or
/// nearly closed, white scene still gets a finite tail estimate.
const MAX_RATIO: f32 = 0.999;

/// One bounce of a converged bake, as `bake.json` reports it.
#[derive(Debug, Clone, Serialize)]
pub struct BounceRecord {
    pub directions: u32,
    /// Mean irradiance this bounce added over the valid receivers (the mean
    /// of R, G and B).
    pub mean_irradiance: f64,
}

/// What the bounce scheme did.
#[derive(Debug, Clone, Serialize)]
pub struct BounceReport {
    /// `"jacobi"` or `"converged"`.
    pub scheme: &'static str,
    /// Indirect bounces in the result.
    pub bounces: u32,
    /// Passes run (the final gather of a converged bake included).
    pub passes: u32,
    /// Directions traced over every pass.
    pub directions_traced: u64,
    /// The light that the bounces left out are estimated to add, as a
    /// fraction of the mean irradiance (0 where it cannot be estimated).
    pub estimated_truncation: f64,
    /// Converged bakes: the share of the cache's light that its geometric
    /// tail, extrapolated from the last bounce, makes up.
    pub extrapolated_tail: f64,
    /// Converged bakes: each bounce, emission and sky first.
    pub per_bounce: Vec<BounceRecord>,
    /// The brightest lit surfaces of the last pass's cache, and whether
    /// they were sampled as lights; absent where the bake could not sample
    /// them (no lights, `--bounces 0`, a region).
    pub lit_surfaces: Option<BounceLightRecord>,
}

/// The gathered light (without the punctual lights' direct light) and what
/// it took.
pub struct BounceResult {
    pub light: Resolved,
    /// The light of the lit surfaces sampled as lights, which `light`
    /// lacks: exact per texel as the direct light is, for the denoiser to
    /// leave alone.
    pub lit_surface_light: Option<DirectLight>,
    pub report: BounceReport,
}

/// What the pass that gives the result gathered.
struct Gathered {
    light: Resolved,
    lit_surface_light: Option<DirectLight>,
    lit_surfaces: Option<BounceLightRecord>,
}

/// The passes of one bake, with progress.
struct Passes<'a, 'e> {
    tracer: &'a mut dyn Tracer,
    texels: &'a TexelData,
    /// The bake's lights, for the rule of the lit surfaces sampled.
    lights: &'a [PunctualLight],
    settings: &'a BakeSettings,
    sky: Sky,
    /// What rays that leave the scene see in passes that carry only light
    /// reflected once more: nothing, or each such pass would add the sky
    /// again.
    black: Sky,
    timings: &'a mut StageTimings,
    events: &'a mut dyn FnMut(BakeEvent<'e>),
    checkpoint: Option<&'a mut Checkpoint>,
    traced: u64,
    passes: u32,
}

/// One pass to trace: which, how many directions, what its escaping rays
/// see, and whether it also gathers the volume's probes.
#[derive(Debug, Clone, Copy)]
struct Pass {
    index: u32,
    directions: u32,
    escape: Escape,
    probes: bool,
}

/// What the rays of a pass that leave the scene see.
#[derive(Debug, Clone, Copy)]
enum Escape {
    /// The sky: passes whose cache is the whole outgoing light.
    Sky,
    /// Nothing: passes whose cache is one more bounce of reflected light.
    Black,
}

impl Passes<'_, '_> {
    /// One pass over `cache`; `expected_total` is the
    /// directions the bake is now expected to take in all, and `known` the
    /// passes in all where they are known.
    fn run(&mut self, pass: Pass, cache: &[[f32; 4]], expected_total: u64, known: Option<u32>) -> Result<Resolved> {
        let sky = match pass.escape {
            Escape::Sky => &self.sky,
            Escape::Black => &self.black,
        };
        let (index, directions) = (pass.index, pass.directions);
        let whole_light = matches!(pass.escape, Escape::Sky);
        let request = PassRequest { pass: index, directions, cache, sky, probes: pass.probes, whole_light };
        let (events, traced) = (&mut *self.events, self.traced);
        // A bake of known passes counts those it runs (Jacobi's pass 0 may
        // be skipped); a converged one names the bounce.
        let shown = if known.is_some() { self.passes } else { index };
        let mut none = NoCheckpoints;
        let mut checkpointer;
        let checkpoints: &mut dyn PassCheckpoints = match self.checkpoint.as_deref_mut() {
            Some(checkpoint) => {
                checkpointer = checkpoint.pass(self.passes as usize, directions, traced);
                &mut checkpointer
            }
            None => &mut none,
        };
        let sums = self.tracer.trace_pass(&request, self.timings, checkpoints, &mut |done| {
            let directions_done = traced + done;
            let progress = BakeProgress {
                pass: shown,
                passes: known,
                directions_done,
                directions_total: expected_total.max(directions_done),
            };
            events(BakeEvent::Progress(progress));
        })?;
        self.traced += u64::from(directions);
        self.passes += 1;
        Ok(sums.resolve())
    }

    /// The pass that gives the result, over the cache `Le + ρ/π·E` with
    /// `irradiance` as E: its brightest lit surfaces sampled as lights
    /// where the rule of `bounce_lights.rs` picks them.
    fn run_result(
        &mut self,
        pass: Pass,
        irradiance: &Resolved,
        expected_total: u64,
        known: Option<u32>,
    ) -> Result<Gathered> {
        let chosen = bounce_lights::select(self.texels, self.lights, irradiance, self.settings);
        let Some(sampled) = chosen.as_ref().filter(|c| !c.lights.is_empty()) else {
            let cache = self.cache(|| radiance_cache(self.texels, Some(irradiance)));
            let light = self.run(pass, &cache, expected_total, known)?;
            return Ok(Gathered { light, lit_surface_light: None, lit_surfaces: chosen.map(|c| c.record) });
        };
        let lit_surface_light = self.tracer.add_lights(self.texels, &sampled.lights, self.timings)?;
        let mut kept = irradiance.clone();
        for (e, _) in kept.irradiance.iter_mut().zip(&sampled.sampled).filter(|(_, &s)| s) {
            *e = Vec3::ZERO;
        }
        let cache = self.cache(|| radiance_cache(self.texels, Some(&kept)));
        let light = self.run(pass, &cache, expected_total, known)?;
        Ok(Gathered { light, lit_surface_light: Some(lit_surface_light), lit_surfaces: chosen.map(|c| c.record) })
    }

    fn cache(&mut self, make: impl FnOnce() -> Vec<[f32; 4]>) -> Vec<[f32; 4]> {
        let start = std::time::Instant::now();
        let cache = make();
        self.timings.cache_update += start.elapsed().as_secs_f64();
        cache
    }
}

/// Runs the bounce scheme `settings` asks for.
#[allow(clippy::too_many_arguments)]
pub fn bounce_passes<'e>(
    tracer: &mut dyn Tracer,
    texels: &TexelData,
    lights: &[PunctualLight],
    direct: &[Vec3],
    settings: &BakeSettings,
    timings: &mut StageTimings,
    events: &mut dyn FnMut(BakeEvent<'e>),
    checkpoint: Option<&mut Checkpoint>,
) -> Result<BounceResult> {
    let sky = settings.sky_map.clone().map_or(Sky::Uniform(settings.sky), Sky::Map);
    let black = Sky::Uniform(Vec3::ZERO);
    let mut passes =
        Passes { tracer, texels, lights, settings, sky, black, timings, events, checkpoint, traced: 0, passes: 0 };
    match settings.bounces {
        Some(bounces) => jacobi(&mut passes, direct, settings, bounces),
        None => converged(&mut passes, direct, settings),
    }
}

fn jacobi(passes: &mut Passes<'_, '_>, direct: &[Vec3], settings: &BakeSettings, bounces: u32) -> Result<BounceResult> {
    let (n, texels) = (settings.directions, passes.texels);
    // Pass 0 rasterizes the emission under the sky; where there is neither
    // (and no glossy surface reflects the direct light in it), it would
    // gather nothing, and the bounces start from pass 1. `--bounces 0`
    // still traces it: its pass is the result, and says which receivers
    // lie inside geometry.
    let skips_first = bounces > 0 && !emits_light(texels, settings) && texels.glossy_lobes.is_none();
    let pass_count = bounces + u32::from(!skips_first);
    let total = u64::from(pass_count) * u64::from(n);
    let known = Some(pass_count);
    let mut light = if skips_first {
        Resolved::dark(texels.receivers.len())
    } else {
        let cache = passes.cache(|| radiance_cache(texels, None));
        passes.run(Pass { index: 0, directions: n, escape: Escape::Sky, probes: bounces == 0 }, &cache, total, known)?
    };
    let (mut lit_surfaces, mut lit_surface_light) = (None, None);
    for pass in 1..=bounces {
        let previous = light.with_direct(direct);
        let this = Pass { index: pass, directions: n, escape: Escape::Sky, probes: pass == bounces };
        if pass == bounces {
            let gathered = passes.run_result(this, &previous, total, known)?;
            (light, lit_surface_light, lit_surfaces) =
                (gathered.light, gathered.lit_surface_light, gathered.lit_surfaces);
        } else {
            let cache = passes.cache(|| radiance_cache(texels, Some(&previous)));
            light = passes.run(this, &cache, total, known)?;
        }
    }
    let report = BounceReport {
        scheme: "jacobi",
        bounces,
        passes: passes.passes,
        directions_traced: passes.traced,
        estimated_truncation: 0.0,
        extrapolated_tail: 0.0,
        per_bounce: Vec::new(),
        lit_surfaces,
    };
    Ok(BounceResult { light, lit_surface_light, report })
}

/// Mean of R, G and B over the receivers that baked validly.
fn mean_irradiance(values: &[Vec3], valid: &Resolved) -> f32 {
    let (sum, count) = values
        .iter()
        .zip(&valid.invalid)
        .filter(|(_, &invalid)| !invalid)
        .fold((0.0f64, 0u64), |(s, n), (e, _)| (s + f64::from(e.x + e.y + e.z) / 3.0, n + 1));
    (sum / count.max(1) as f64) as f32
}

/// The bounce ratio after `magnitudes` (one per bounce so far, emission and
/// sky first, then indirect bounces), from the last two indirect bounces,
/// or `None` before there are two.
fn bounce_ratio(magnitudes: &[f32]) -> Option<f32> {
    let m = &magnitudes[1..];
    let ratio = match m.len() {
        0 | 1 => return None,
        2 => m[1] / m[0],
        n => (m[n - 1] + m[n - 2]) / (m[n - 2] + m[n - 3]),
    };
    Some(clamp_ratio(ratio))
}

/// A measured or predicted ratio of successive bounces, made safe for a
/// geometric tail: within [0, `MAX_RATIO`], and 0 where it is not finite.
fn clamp_ratio(ratio: f32) -> f32 {
    if ratio.is_finite() {
        ratio.clamp(0.0, MAX_RATIO)
    } else {
        0.0
    }
}

/// The light every bounce after one of magnitude `last` adds, at `ratio`.
fn geometric_tail(last: f32, ratio: f32) -> f32 {
    last * ratio / (1.0 - ratio)
}

/// What an extrapolated `tail` may bring to the result: its assumed error,
/// reflected once more by the final gather.
fn tail_residual(tail: f32, ratio: f32) -> f32 {
    ratio * EXTRAPOLATION_ERROR * tail
}

/// The light bounce `k` ≥ 1 is predicted to add, and the ratio of
/// successive bounces: for the first two, the receivers' albedo times the
/// light they last received (as if every reflected ray met a surface), over
/// that light; after that, the measured ratio of the last bounces.
///
/// The second bounce is predicted as the first is, not by the first's
/// share of what lit it: a light that lights a few texels brightly (a
/// point light just under a ceiling) can give a first bounce whose mean
/// over the receivers exceeds the direct light's, and that "share" above 1
/// predicted an endless series, and so the fewest directions, for the
/// bounce that carries most of the rest.
fn predict_bounce(k: u32, magnitudes: &[f32], direct_mean: f32, texels: &TexelData, bounce: &Resolved) -> (f32, f32) {
    if let (3.., Some(ratio)) = (k, bounce_ratio(magnitudes)) {
        return (magnitudes[magnitudes.len() - 1] * ratio, ratio);
    }
    let lit = if k == 1 { direct_mean + magnitudes[0] } else { magnitudes[magnitudes.len() - 1] };
    let reflected: Vec<Vec3> =
        bounce.irradiance.iter().zip(&texels.receivers.albedo).map(|(e, albedo)| *e * *albedo).collect();
    let predicted = mean_irradiance(&reflected, bounce);
    (predicted, clamp_ratio(predicted / lit))
}

/// Directions for a bounce predicted to add `predicted` of a total
/// `total`: a multiple of the footprint's sample count, so every sample
/// point of a texel is used equally.
fn directions_for(predicted: f32, total: f32, settings: &BakeSettings) -> u32 {
    let step = crate::bake::texels::SAMPLES_PER_TEXEL as u32;
    let minimum = min_directions(settings);
    let wanted = (settings.directions as f32 * predicted / total.max(f32::MIN_POSITIVE)).ceil();
    let wanted = if wanted.is_finite() { wanted.min(settings.directions as f32) as u32 } else { settings.directions };
    wanted.div_ceil(step).saturating_mul(step).clamp(minimum, settings.directions)
}

/// The fewest directions a bounce gets: 1/64 of a pass, at least four.
fn min_directions(settings: &BakeSettings) -> u32 {
    (settings.directions / 64).max(4).min(settings.directions)
}

/// The directions the rest of a converged bake is expected to take, from
/// its last bounce `last` at ratio `ratio`, out of a total `total`.
fn expected_remaining(last: f32, ratio: f32, total: f32, settings: &BakeSettings) -> u64 {
    let mut predicted = last;
    let mut remaining = 0u64;
    for _ in 0..MAX_BOUNCES {
        let tail = geometric_tail(predicted, ratio);
        if tail_residual(tail, ratio) <= settings.bounce_tolerance * (total + tail) || predicted <= 0.0 {
            break;
        }
        predicted *= ratio;
        remaining += u64::from(directions_for(PRELIMINARY_SHARE * predicted, total, settings));
    }
    remaining
}

fn converged(passes: &mut Passes<'_, '_>, direct: &[Vec3], settings: &BakeSettings) -> Result<BounceResult> {
    let n = settings.directions;
    let cache = converged_cache(passes, direct, settings)?;
    let expected = passes.traced + u64::from(n);
    let final_pass = cache.per_bounce.len() as u32;
    let cache_light = cache.light.with_direct(direct);
    let Gathered { light, lit_surface_light, lit_surfaces } = passes.run_result(
        Pass { index: final_pass, directions: n, escape: Escape::Sky, probes: settings.volume.is_some() },
        &cache_light,
        expected,
        None,
    )?;
    let report = BounceReport {
        scheme: "converged",
        bounces: cache.per_bounce.len() as u32,
        passes: passes.passes,
        directions_traced: passes.traced,
        estimated_truncation: f64::from(cache.truncation),
        extrapolated_tail: f64::from(cache.extrapolated_tail),
        per_bounce: cache.per_bounce,
        lit_surfaces,
    };
    Ok(BounceResult { light, lit_surface_light, report })
}

/// The light of a converged cache: its bounces, what each took, and the
/// estimated truncation of the final gather over it.
struct ConvergedCache {
    light: Resolved,
    per_bounce: Vec<BounceRecord>,
    truncation: f32,
    /// The geometric tail added after the last bounce, as a share of it all.
    extrapolated_tail: f32,
}

/// Whether the direction bundles meet any light of their own: a sky, or
/// emission not sampled as lights (whose light comes with the direct
/// light).
fn emits_light(texels: &TexelData, settings: &BakeSettings) -> bool {
    settings.sky_map.is_some()
        || settings.sky.max_element() > 0.0
        || texels.receivers.bundled_emission.iter().any(|e| e.max_element() > 0.0)
}

/// Sums bounces into a cache until the rest is below the tolerance, each
/// bounce with `PRELIMINARY_SHARE` times its predicted share of a pass's
/// directions (emission and sky with half a pass).
fn converged_cache(passes: &mut Passes<'_, '_>, direct: &[Vec3], settings: &BakeSettings) -> Result<ConvergedCache> {
    let texels = passes.texels;
    // Emission and sky are gathered again, with N, by the final gather;
    // here they only light the first bounce.
    let first_directions = directions_for(0.5, 1.0, settings);
    // A scene lit by punctual lights alone has neither emission nor sky,
    // and skips gathering them.
    let emits = emits_light(texels, settings);
    let emitted = if emits {
        let cache = passes.cache(|| radiance_cache(texels, None));
        let expected = u64::from(first_directions) + 2 * u64::from(settings.directions);
        passes.run(
            Pass { index: 0, directions: first_directions, escape: Escape::Sky, probes: false },
            &cache,
            expected,
            None,
        )?
    } else {
        Resolved::dark(texels.receivers.len())
    };
    let mut light = emitted.clone();
    let mut bounce = emitted.with_direct(direct);
    let direct_mean = mean_irradiance(direct, &emitted);
    let mut magnitudes = vec![mean_irradiance(&emitted.irradiance, &emitted)];
    let mut per_bounce = vec![BounceRecord {
        directions: if emits { first_directions } else { 0 },
        mean_irradiance: f64::from(magnitudes[0]),
    }];
    let (mut truncation, mut extrapolated) = (0.0f32, 0.0f32);
    let mut total = direct_mean + magnitudes[0];
    for k in 1..=MAX_BOUNCES {
        let (predicted, ratio) = predict_bounce(k, &magnitudes, direct_mean, texels, &bounce);
        let predicted_total = total + predicted / (1.0 - ratio);
        let directions = directions_for(PRELIMINARY_SHARE * predicted, predicted_total, settings);
        let expected = passes.traced
            + u64::from(directions)
            + expected_remaining(predicted, ratio, predicted_total, settings)
            + u64::from(settings.directions);
        let cache = passes.cache(|| reflected_cache(texels, &bounce));
        // Without pass 0 (so under a black sky), the first bounce's cache is
        // the whole outgoing light: the glossy surfaces' reflection of the
        // direct light belongs to it, or the cache would never hold that
        // light nor its bounces (only the final gather would see it).
        let first_pass = k == 1 && !emits;
        let escape = if first_pass { Escape::Sky } else { Escape::Black };
        let mut gathered = passes.run(Pass { index: k, directions, escape, probes: false }, &cache, expected, None)?;
        // Which receivers lie inside geometry comes from the first pass.
        if first_pass {
            light.invalid.clone_from(&gathered.invalid);
            light.back_face_fraction.clone_from(&gathered.back_face_fraction);
        }
        gathered.invalid.clone_from(&light.invalid);
        gathered.back_face_fraction.clone_from(&light.back_face_fraction);
        let magnitude = mean_irradiance(&gathered.irradiance, &light);
        for (sum, e) in light.irradiance.iter_mut().zip(&gathered.irradiance) {
            *sum += *e;
        }
        magnitudes.push(magnitude);
        per_bounce.push(BounceRecord { directions, mean_irradiance: f64::from(magnitude) });
        total += magnitude;
        bounce = gathered;
        let ratio = bounce_ratio(&magnitudes);
        let tail = ratio.map_or(f32::INFINITY, |r| geometric_tail(magnitude, r));
        let residual = ratio.map_or(f32::INFINITY, |r| tail_residual(tail, r));
        truncation = if total > 0.0 && residual.is_finite() { residual / (total + tail) } else { 0.0 };
        extrapolated = ratio.filter(|_| magnitude > 0.0).map_or(0.0, |r| r / (1.0 - r));
        if magnitude <= 0.0 || total <= 0.0 || (residual.is_finite() && truncation <= settings.bounce_tolerance) {
            break;
        }
    }
    for (sum, e) in light.irradiance.iter_mut().zip(&bounce.irradiance) {
        *sum += *e * extrapolated;
    }
    let tail_share = extrapolated * magnitudes[magnitudes.len() - 1]
        / (total + extrapolated * magnitudes[magnitudes.len() - 1]).max(f32::MIN_POSITIVE);
    Ok(ConvergedCache { light, per_bounce, truncation, extrapolated_tail: tail_share })
}
