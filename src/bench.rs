//! `bundlebake bench`: measurements, always as ratios within one process
//! (run-to-run noise on shared machines is ±25%, so absolute rates across
//! runs mean little).
//!
//! - `methods`: ray bundles against the texel-major CPU baker on the same
//!   scene, interleaved, with error against a high-sample reference, and
//!   the time each needs for equal error.
//! - `scaling`: how each method's cost grows with texels, triangles and
//!   samples.
//! - `pool`: bake throughput against fragment pool size and tiling.
//! - `tessellation`: fragments per direction, geometry bytes and raster
//!   time against the largest tessellation level.
//! - `indoor`: the methods at the errors users accept, on a generated
//!   interior of 0.3 M texels ([`crate::scene::indoor`]) and on the given
//!   scene at the default density, by seed-pair noise
//!   ([`seed_pair_methods`]).

use std::path::Path;

use glam::Vec3;
use serde::Serialize;

use crate::bake::texels::ReceiverKind;
use crate::bake::{bake, Backend, BakeOutput, BakeSettings, StageTimings};
use crate::error::{BakeError, Result};
use crate::output::write_atomically;
use crate::scene::Scene;

/// One configuration's measurement.
#[derive(Debug, Clone, Serialize)]
pub struct PoolBenchRow {
    pub fragment_pool_mib: u64,
    pub tiles_per_side: u32,
    pub ray_spacing: f32,
    pub bundle_passes: u64,
    pub overflowed_passes: u64,
    pub trace_seconds: f64,
    pub directions_per_second: f64,
    pub fragments_per_second: f64,
    /// Rates relative to the baseline (the first pool size, untiled).
    pub directions_ratio: f64,
    pub fragments_ratio: f64,
}

/// Bakes `scene` once per (pool, tiling) pair with `base` settings; the
/// first pool size without tiling is the baseline.
pub fn pool_and_tiling(
    scene: &Scene,
    base: &BakeSettings,
    pools_mib: &[u64],
    tilings: &[u32],
) -> Result<Vec<PoolBenchRow>> {
    let mut rows: Vec<PoolBenchRow> = Vec::new();
    for &tiles in tilings {
        for &pool in pools_mib {
            let settings = BakeSettings { fragment_pool_mib: pool, tiles: Some(tiles), ..base.clone() };
            let output = bake(scene, &settings, &mut |_| {})?;
            let stats = &output.stats;
            let seconds = stats.timings.trace_and_gather.max(1e-9);
            let directions = stats.bounce.directions_traced as f64;
            let fragments = stats.bundles.mean_fragments_per_direction * directions;
            rows.push(PoolBenchRow {
                fragment_pool_mib: pool,
                tiles_per_side: tiles,
                ray_spacing: stats.bundles.ray_spacing,
                bundle_passes: stats.bundles.bundle_passes,
                overflowed_passes: stats.bundles.overflowed_passes,
                trace_seconds: seconds,
                directions_per_second: directions / seconds,
                fragments_per_second: fragments / seconds,
                directions_ratio: 1.0,
                fragments_ratio: 1.0,
            });
        }
    }
    if let Some(baseline) = rows.first().cloned() {
        for row in &mut rows {
            row.directions_ratio = row.directions_per_second / baseline.directions_per_second;
            row.fragments_ratio = row.fragments_per_second / baseline.fragments_per_second;
        }
    }
    Ok(rows)
}

/// The rows as a table for the terminal.
pub fn table(rows: &[PoolBenchRow]) -> String {
    let mut text = String::from(
        "pool MiB  tiles  ray spacing  passes  overflowed  trace s  directions/s  ratio  Mfragments/s  ratio\n",
    );
    for r in rows {
        text += &format!(
            "{:>8}  {:>3}x{:<1}  {:>9.4} m  {:>6}  {:>10}  {:>7.2}  {:>12.2}  {:>5.2}  {:>12.2}  {:>5.2}\n",
            r.fragment_pool_mib,
            r.tiles_per_side,
            r.tiles_per_side,
            r.ray_spacing,
            r.bundle_passes,
            r.overflowed_passes,
            r.trace_seconds,
            r.directions_per_second,
            r.directions_ratio,
            r.fragments_per_second / 1e6,
            r.fragments_ratio
        );
    }
    text
}

/// One bake of a method at one sample count.
#[derive(Debug, Clone, Serialize)]
pub struct MethodRow {
    pub method: &'static str,
    /// Directions (bundles) or rays per texel, per pass.
    pub samples: u32,
    pub texels: usize,
    /// Median over the repetitions of the sampling work (the bake less
    /// one-time setup: Vulkan device and pipelines, or the BVH build).
    pub seconds: f64,
    pub setup_seconds: f64,
    pub texel_samples_per_second: f64,
    /// Relative RMSE of texel irradiance against the reference, or, in a
    /// seed-pair report, of one bake (the RMS difference of two seeds over
    /// √2).
    pub relative_rmse: f64,
    /// Per-stage seconds of the median run.
    pub timings: StageTimings,
}

/// Time at equal error, from each method's error-versus-time power law.
#[derive(Debug, Clone, Serialize)]
pub struct EqualError {
    pub target_relative_rmse: f64,
    pub bundle_seconds: f64,
    pub texel_major_seconds: f64,
    /// Texel-major time over ray-bundle time: above 1, bundles are faster.
    pub speedup: f64,
    /// The target lies outside one method's measured errors.
    pub extrapolated: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct MethodsReport {
    pub scene: String,
    pub device: String,
    /// Rays per texel per pass of the texel-major reference; 0 for a
    /// seed-pair report, which has none.
    pub reference_samples: u32,
    pub reference_cached: bool,
    pub rows: Vec<MethodRow>,
    pub equal_error: Option<EqualError>,
    /// Seed-pair reports: the relative RMS difference between the two
    /// methods' most-sampled bakes (each the mean of its seed pair) that
    /// their noise does not explain, 0 where the noise explains it all.
    pub systematic_difference: Option<f64>,
}

pub const BUNDLES: &str = "ray bundles (Vulkan)";
pub const TEXEL_MAJOR: &str = "texel-major (CPU)";

/// Luminance-like scalar of each valid lightmap texel, in receiver order.
fn texel_values(output: &BakeOutput) -> Vec<Option<f64>> {
    output
        .texels
        .receivers
        .kinds
        .iter()
        .enumerate()
        .map(|(r, k)| {
            (matches!(k, ReceiverKind::Texel { .. }) && !output.resolved.invalid[r])
                .then(|| f64::from(output.resolved.irradiance[r].dot(Vec3::splat(1.0 / 3.0))))
        })
        .collect()
}

fn relative_rmse(values: &[Option<f64>], reference: &[Option<f64>]) -> f64 {
    let pairs: Vec<(f64, f64)> = values.iter().zip(reference).filter_map(|(v, r)| Some(((*v)?, (*r)?))).collect();
    let mean = pairs.iter().map(|p| p.1).sum::<f64>() / pairs.len().max(1) as f64;
    let mse = pairs.iter().map(|(v, r)| (v - r).powi(2)).sum::<f64>() / pairs.len().max(1) as f64;
    mse.sqrt() / mean.max(1e-30)
}

/// The reference texel values: a texel-major bake with many samples,
/// cached in `cache_dir` under a key of everything that changes them.
fn reference(scene: &Scene, base: &BakeSettings, samples: u32, cache_dir: &Path) -> Result<(Vec<Option<f64>>, bool)> {
    let modified = std::fs::metadata(&scene.path).and_then(|m| m.modified()).ok();
    let key = format!(
        "{:?} {:?} bounces {:?} tolerance {} seed {} sky {:?} tpm {} res {:?} samples {samples} v2",
        scene.path,
        modified,
        base.bounces,
        base.bounce_tolerance,
        base.seed,
        base.sky,
        base.layout.texels_per_meter,
        base.layout.fixed_resolution
    );
    let hash = key.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3));
    let path = cache_dir.join(format!("reference-{hash:016x}.json"));
    if let Ok(text) = std::fs::read_to_string(&path) {
        if let Ok(values) = serde_json::from_str::<Vec<Option<f64>>>(&text) {
            return Ok((values, true));
        }
    }
    let settings = BakeSettings { directions: samples, ..base.clone() };
    let values = texel_values(&bake(scene, &BakeSettings { backend: Backend::Cpu, ..settings }, &mut |_| {})?);
    std::fs::create_dir_all(cache_dir).map_err(|e| BakeError::io(cache_dir, e))?;
    write_atomically(&path, serde_json::to_string(&values).unwrap_or_default().as_bytes())?;
    Ok((values, false))
}

/// Least-squares fit of log(error) = a + b·log(time).
fn power_law(rows: &[&MethodRow]) -> Option<(f64, f64)> {
    let points: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.seconds > 0.0 && r.relative_rmse > 0.0)
        .map(|r| (r.seconds.ln(), r.relative_rmse.ln()))
        .collect();
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let (sx, sy) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / n, sy / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let b = sxy / sxx;
    (b < 0.0).then_some((my - b * mx, b))
}

/// The time each method needs for one error: `target` where given (and
/// extrapolated if it lies outside either method's measured errors), else
/// the middle of the range both measured.
fn equal_error(rows: &[MethodRow], target: Option<f64>) -> Option<EqualError> {
    let of = |m: &str| rows.iter().filter(|r| r.method == m).collect::<Vec<_>>();
    let (bundles, texel_major) = (of(BUNDLES), of(TEXEL_MAJOR));
    let (fit_b, fit_t) = (power_law(&bundles)?, power_law(&texel_major)?);
    let range = |rs: &[&MethodRow]| {
        rs.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| (lo.min(r.relative_rmse), hi.max(r.relative_rmse)))
    };
    let (rb, rt) = (range(&bundles), range(&texel_major));
    let (lo, hi) = (rb.0.max(rt.0), rb.1.min(rt.1));
    let middle = if lo <= hi { (lo * hi).sqrt() } else { (rb.0 * rb.1 * rt.0 * rt.1).powf(0.25) };
    let target = target.unwrap_or(middle);
    let time = |(a, b): (f64, f64)| ((target.ln() - a) / b).exp();
    let (tb, tt) = (time(fit_b), time(fit_t));
    Some(EqualError {
        target_relative_rmse: target,
        bundle_seconds: tb,
        texel_major_seconds: tt,
        speedup: tt / tb,
        extrapolated: !(lo..=hi).contains(&target),
    })
}

fn run(scene: &Scene, settings: &BakeSettings, method: &'static str) -> Result<BakeOutput> {
    let backend = if method == BUNDLES { Backend::Vulkan } else { Backend::Cpu };
    bake(scene, &BakeSettings { backend, ..settings.clone() }, &mut |_| {})
}

/// What the methods comparison runs.
#[derive(Debug, Clone)]
pub struct MethodsPlan {
    /// Directions per pass for the ray bundles, one bake each.
    pub bundle_counts: Vec<u32>,
    /// Rays per texel per pass for the texel-major baker.
    pub texel_major_counts: Vec<u32>,
    pub repetitions: u32,
    pub reference_samples: u32,
    /// Where the reference is cached between runs.
    pub cache_dir: std::path::PathBuf,
}

/// Ray bundles against the texel-major CPU baker on one scene: each at
/// several sample counts, interleaved, `repetitions` times, timed, and
/// measured against a high-sample reference.
pub fn methods(
    scene: &Scene,
    base: &BakeSettings,
    plan: &MethodsPlan,
    progress: &mut dyn FnMut(&str),
) -> Result<MethodsReport> {
    let MethodsPlan { bundle_counts, texel_major_counts, repetitions, reference_samples, cache_dir } = plan;
    let (repetitions, reference_samples) = (*repetitions, *reference_samples);
    progress("reference");
    let (reference_values, reference_cached) = reference(scene, base, reference_samples, cache_dir)?;
    let configs: Vec<(&'static str, u32)> = bundle_counts
        .iter()
        .map(|&n| (BUNDLES, n))
        .zip(texel_major_counts.iter().map(|&n| (TEXEL_MAJOR, n)))
        .flat_map(|(a, b)| [a, b])
        .collect();
    let mut runs: Vec<Vec<(f64, BakeOutput)>> = configs.iter().map(|_| Vec::new()).collect();
    let mut device = String::new();
    for repetition in 0..repetitions {
        for (i, &(method, samples)) in configs.iter().enumerate() {
            progress(&format!("{method}, {samples} samples, repetition {}", repetition + 1));
            let output = run(scene, &BakeSettings { directions: samples, ..base.clone() }, method)?;
            if method == BUNDLES {
                device = format!("{} ({})", output.stats.device, output.stats.driver);
            }
            runs[i].push((output.stats.timings.total - output.stats.timings.gpu_setup, output));
        }
    }
    let rows = configs
        .iter()
        .zip(runs.iter_mut())
        .map(|(&(method, samples), outputs)| {
            outputs.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (seconds, median) = &outputs[outputs.len() / 2];
            let texels = median.texels.receivers.len();
            MethodRow {
                method,
                samples,
                texels,
                seconds: *seconds,
                setup_seconds: median.stats.timings.gpu_setup,
                texel_samples_per_second: texels as f64 * median.stats.bounce.directions_traced as f64
                    / seconds.max(1e-9),
                relative_rmse: relative_rmse(&texel_values(median), &reference_values),
                timings: median.stats.timings.clone(),
            }
        })
        .collect::<Vec<_>>();
    Ok(MethodsReport {
        scene: scene.path.display().to_string(),
        device,
        reference_samples,
        reference_cached,
        equal_error: equal_error(&rows, None),
        rows,
        systematic_difference: None,
    })
}

/// What the seed-pair comparison runs.
#[derive(Debug, Clone)]
pub struct SeedPairPlan {
    pub bundle_counts: Vec<u32>,
    pub texel_major_counts: Vec<u32>,
    /// The relative error at which the methods' times are compared.
    pub target: f64,
}

/// Ray bundles against the texel-major baker where a reference fine
/// enough to measure errors of a few percent would cost hours: every
/// configuration is baked with two seeds, and its error is the noise of
/// one bake, RMS(a − b) / √2 over the mean. That is the error of an
/// unbiased bake; whether the methods agree is checked apart, by the
/// difference of their most-sampled bakes beyond what their noise
/// explains ([`MethodsReport::systematic_difference`]).
pub fn seed_pair_methods(
    scene: &Scene,
    base: &BakeSettings,
    plan: &SeedPairPlan,
    progress: &mut dyn FnMut(&str),
) -> Result<MethodsReport> {
    let configs: Vec<(&'static str, u32)> = plan
        .bundle_counts
        .iter()
        .map(|&n| (BUNDLES, n))
        .chain(plan.texel_major_counts.iter().map(|&n| (TEXEL_MAJOR, n)))
        .collect();
    let mut device = String::new();
    let mut rows = Vec::new();
    // Per method, the most-sampled pair's mean values and one bake's noise.
    let mut best: Vec<(&'static str, u32, Vec<Option<f64>>, f64)> = Vec::new();
    for &(method, samples) in &configs {
        let mut pair = Vec::new();
        for seed in [base.seed, base.seed + 1] {
            progress(&format!("{method}, {samples} samples, seed {seed}"));
            pair.push(run(scene, &BakeSettings { directions: samples, seed, ..base.clone() }, method)?);
        }
        if method == BUNDLES {
            device = format!("{} ({})", pair[0].stats.device, pair[0].stats.driver);
        }
        let (a, b) = (texel_values(&pair[0]), texel_values(&pair[1]));
        let noise = relative_rmse(&a, &b) / std::f64::consts::SQRT_2;
        let seconds: f64 =
            pair.iter().map(|o| o.stats.timings.total - o.stats.timings.gpu_setup).sum::<f64>() / pair.len() as f64;
        let texels = pair[0].texels.receivers.len();
        rows.push(MethodRow {
            method,
            samples,
            texels,
            seconds,
            setup_seconds: pair[0].stats.timings.gpu_setup,
            texel_samples_per_second: texels as f64 * pair[0].stats.bounce.directions_traced as f64 / seconds.max(1e-9),
            relative_rmse: noise,
            timings: pair[0].stats.timings.clone(),
        });
        if best.iter().all(|(m, n, _, _)| *m != method || *n < samples) {
            best.retain(|(m, ..)| *m != method);
            let mean = a.iter().zip(&b).map(|(a, b)| Some(0.5 * ((*a)? + (*b)?))).collect();
            best.push((method, samples, mean, noise));
        }
    }
    let systematic_difference = match &best[..] {
        [(_, _, x, noise_x), (_, _, y, noise_y)] => {
            // Each mean of a pair holds half its bake's noise variance.
            let unexplained = relative_rmse(x, y).powi(2) - 0.5 * (noise_x.powi(2) + noise_y.powi(2));
            Some(unexplained.max(0.0).sqrt())
        }
        _ => None,
    };
    Ok(MethodsReport {
        scene: scene.path.display().to_string(),
        device,
        reference_samples: 0,
        reference_cached: false,
        equal_error: equal_error(&rows, Some(plan.target)),
        rows,
        systematic_difference,
    })
}

/// The methods report as a table.
pub fn methods_table(report: &MethodsReport) -> String {
    let error = if report.reference_samples > 0 {
        format!(
            "reference: texel-major, {} rays/texel/pass{}",
            report.reference_samples,
            if report.reference_cached { " (cached)" } else { "" }
        )
    } else {
        "error: seed-pair noise of one bake".to_owned()
    };
    let mut text = format!(
        "{} on {}; {error}\n\
         method                 samples  receivers  seconds  setup s  texel-samples/s  rel. RMSE  GPU raster s  GPU gather s\n",
        report.scene, report.device,
    );
    for r in &report.rows {
        let gpu = |t: Option<f64>| t.map_or("-".to_owned(), |t| format!("{t:.2}"));
        text += &format!(
            "{:<22} {:>7}  {:>9}  {:>7.2}  {:>7.2}  {:>15.3e}  {:>9.4}  {:>12}  {:>12}\n",
            r.method,
            r.samples,
            r.texels,
            r.seconds,
            r.setup_seconds,
            r.texel_samples_per_second,
            r.relative_rmse,
            gpu(r.timings.gpu_bundle_raster),
            gpu(r.timings.gpu_gather)
        );
    }
    if let Some(e) = &report.equal_error {
        text += &format!(
            "equal error (rel. RMSE {:.4}{}): ray bundles {:.2} s, texel-major {:.2} s, texel-major/bundles = {:.2}\n",
            e.target_relative_rmse,
            if e.extrapolated { ", extrapolated" } else { "" },
            e.bundle_seconds,
            e.texel_major_seconds,
            e.speedup
        );
    }
    if let Some(d) = report.systematic_difference {
        text +=
            &format!("the methods' most-sampled bakes differ by {:.2}% (relative RMS) beyond their noise\n", d * 100.0);
    }
    text
}

/// One configuration of the scaling series.
#[derive(Debug, Clone, Serialize)]
pub struct ScalingRow {
    pub method: &'static str,
    pub grown: &'static str,
    pub receivers: usize,
    pub triangles: usize,
    pub samples: u32,
    pub seconds: f64,
    /// Seconds over the same method's base configuration.
    pub ratio: f64,
}

/// A production scene for the scaling series: baked as it is, lit by
/// `settings`' sky and suns.
pub struct ProductionCase<'a> {
    pub name: &'static str,
    pub scene: &'a Scene,
    pub settings: BakeSettings,
}

/// How each method's cost grows as texels, triangles and samples grow 4×,
/// and what each `production` scene costs against the base.
pub fn scaling(
    scene: &Scene,
    base: &BakeSettings,
    production: &[ProductionCase<'_>],
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<ScalingRow>> {
    let dense = BakeSettings {
        layout: crate::bake::texels::LayoutSettings {
            texels_per_meter: base.layout.texels_per_meter * 2.0,
            ..base.layout.clone()
        },
        ..base.clone()
    };
    let more = BakeSettings { directions: base.directions * 4, ..base.clone() };
    let fine = crate::scene::geometry::subdivided(scene);
    let mut cases: Vec<(&'static str, &Scene, &BakeSettings)> = vec![
        ("base", scene, base),
        ("texels ×4", scene, &dense),
        ("triangles ×4", &fine, base),
        ("samples ×4", scene, &more),
    ];
    cases.extend(production.iter().map(|p| (p.name, p.scene, &p.settings)));
    let mut rows: Vec<ScalingRow> = Vec::new();
    for method in [BUNDLES, TEXEL_MAJOR] {
        for &(grown, s, settings) in &cases {
            progress(&format!("{method}: {grown}"));
            let output = run(s, settings, method)?;
            let seconds = output.stats.timings.total - output.stats.timings.gpu_setup;
            let base_seconds = rows.iter().find(|r| r.method == method).map_or(seconds, |r| r.seconds);
            rows.push(ScalingRow {
                method,
                grown,
                receivers: output.texels.receivers.len(),
                triangles: output.stats.triangles,
                samples: settings.directions,
                seconds,
                ratio: seconds / base_seconds,
            });
        }
    }
    Ok(rows)
}

pub fn scaling_table(rows: &[ScalingRow]) -> String {
    let mut text = String::from("method                 grown         receivers  triangles  samples  seconds  ratio\n");
    for r in rows {
        text += &format!(
            "{:<22} {:<12} {:>10}  {:>9}  {:>7}  {:>7.2}  {:>5.2}\n",
            r.method, r.grown, r.receivers, r.triangles, r.samples, r.seconds, r.ratio
        );
    }
    text
}

/// One tessellation level of the tessellation series.
#[derive(Debug, Clone, Serialize)]
pub struct TessellationRow {
    /// `--tessellation-max-level`, or `None` for the base meshes.
    pub max_level: Option<u32>,
    pub mean_level: f32,
    /// Triangles the tessellator generates from the tessellated materials;
    /// for the base meshes, the scene's triangles.
    pub generated_triangles: u64,
    pub mean_fragments_per_direction: f64,
    pub peak_fragments_per_direction: u64,
    /// The memory plan's geometry (vertex and index) bytes.
    pub geometry_bytes: u64,
    /// GPU seconds of bundle raster per bundle pass.
    pub raster_seconds_per_pass: f64,
    /// Raster time over the base meshes'.
    pub raster_ratio: f64,
}

/// What tessellation costs the bundles: the scene's tessellated materials
/// at each largest level of `levels`, against its base meshes.
pub fn tessellation(
    scene: &Scene,
    base: &BakeSettings,
    levels: &[u32],
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<TessellationRow>> {
    use crate::scene::tessellation::{TessellationModeSetting, TessellationOverride};
    if scene.materials.iter().all(|m| m.tessellation.is_none()) {
        return Err(BakeError::InvalidSetting {
            setting: "--suite tessellation",
            problem: format!("{} has no tessellated material", scene.path.display()),
        });
    }
    let mut rows: Vec<TessellationRow> = Vec::new();
    let cases = std::iter::once(None).chain(levels.iter().map(|&l| Some(l)));
    for max_level in cases {
        progress(&max_level.map_or("base meshes".into(), |l| format!("max level {l}")));
        let overrides = match max_level {
            None => {
                TessellationOverride { mode: Some(TessellationModeSetting::Off), ..TessellationOverride::default() }
            }
            Some(l) => TessellationOverride { max_level: Some(l), ..TessellationOverride::default() },
        };
        let mut tessellated = scene.clone();
        overrides.apply(&mut tessellated.materials);
        let output = run(&tessellated, base, BUNDLES)?;
        let stats = &output.stats;
        let report = stats.tessellation.as_ref();
        let raster = stats.timings.gpu_bundle_raster.unwrap_or(0.0) / stats.bundles.bundle_passes.max(1) as f64;
        let base_raster = rows.first().map_or(raster, |r| r.raster_seconds_per_pass);
        rows.push(TessellationRow {
            max_level,
            mean_level: report.map_or(1.0, |t| t.mean_level),
            generated_triangles: report.map_or(stats.triangles as u64, |t| t.generated_triangles),
            mean_fragments_per_direction: stats.bundles.mean_fragments_per_direction,
            peak_fragments_per_direction: stats.bundles.peak_fragments_per_direction,
            geometry_bytes: stats.memory.entries.iter().filter(|e| e.category == "geometry").map(|e| e.bytes).sum(),
            raster_seconds_per_pass: raster,
            raster_ratio: raster / base_raster,
        });
    }
    Ok(rows)
}

pub fn tessellation_table(rows: &[TessellationRow]) -> String {
    let mut text = String::from(
        "max level  mean level  generated triangles  fragments/direction (mean, peak)  geometry bytes  raster ms/pass  ratio\n",
    );
    for r in rows {
        text += &format!(
            "{:<9}  {:>10.1}  {:>19}  {:>18.0} {:>13}  {:>14}  {:>14.2}  {:>5.2}\n",
            r.max_level.map_or("base".into(), |l| l.to_string()),
            r.mean_level,
            r.generated_triangles,
            r.mean_fragments_per_direction,
            r.peak_fragments_per_direction,
            r.geometry_bytes,
            r.raster_seconds_per_pass * 1000.0,
            r.raster_ratio
        );
    }
    text
}
