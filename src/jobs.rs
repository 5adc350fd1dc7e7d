//! Many machines: a split bake as a list of independent jobs that any batch
//! runner executes (a CI matrix, a Slurm array, Kubernetes Jobs, GNU
//! parallel), and the merge of their results. No scheduler: `bundlebake
//! plan` writes `plan.json` and `jobs.txt` (one shell command line per
//! region, each an ordinary `bundlebake bake … --only #i,#j --out
//! DIR/region-K`), and `bundlebake merge` checks the jobs' outputs against
//! the plan and assembles one bake directory.
//!
//! Each region's bake carries the rest of the scene as live proxies
//! ([`crate::bake::regions`]), so the jobs need nothing from each other,
//! and a job's lightmaps are those the same region gives in a sequential
//! split bake (`bake --vram-budget-mib`), bit for bit.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bake::regions::RegionPlan;
use crate::error::{BakeError, Result};
use crate::output::{read_bake_report, write_atomically, LightmapRecord};
use crate::scene::Scene;

/// The file `plan` writes and `merge` reads.
pub const PLAN_FILE: &str = "plan.json";
/// One command line per job, for `parallel < DIR/jobs.txt`.
pub const JOBS_FILE: &str = "jobs.txt";

/// One job: a region's bake.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Job {
    /// The region's nodes, by name.
    pub nodes: Vec<String>,
    /// The same, by instance number (`--only #N`).
    pub instances: Vec<usize>,
    /// Its output directory, relative to the plan's.
    pub out: String,
    /// The device memory its bake plans.
    pub device_local_bytes: u64,
    /// The command line, as arguments.
    pub command: Vec<String>,
}

/// `plan.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JobPlan {
    pub scene: String,
    pub jobs: Vec<Job>,
}

/// The job list for `regions` of `scene`: each job runs `bake_command`
/// (the program and its `bake` arguments, without `--out`, `--only` or
/// `--region`) restricted to its region, writing under `dir`. Jobs after
/// the first drop `volume_options` (flag, whether it takes a value): the
/// irradiance volume is gathered by the first region only, as in a
/// sequential split bake.
pub fn job_plan(
    scene: &Scene,
    regions: &RegionPlan,
    bake_command: &[String],
    volume_options: &[(&str, bool)],
    dir: &Path,
) -> JobPlan {
    let jobs = regions
        .regions
        .iter()
        .enumerate()
        .map(|(k, region)| {
            let out = format!("region-{k:03}");
            let mut command =
                if k == 0 { bake_command.to_vec() } else { without_options(bake_command, volume_options) };
            command.extend(["--only".into(), region.only().join(","), "--out".into()]);
            command.push(dir.join(&out).display().to_string());
            Job {
                nodes: region.instances.iter().map(|&i| scene.instances[i].node_name.clone()).collect(),
                instances: region.instances.clone(),
                out,
                device_local_bytes: region.device_local_bytes,
                command,
            }
        })
        .collect();
    JobPlan { scene: scene.path.display().to_string(), jobs }
}

/// `args` without the options `options` names (flag, whether it takes a
/// value), and their values.
pub fn without_options(args: &[String], options: &[(&str, bool)]) -> Vec<String> {
    let mut kept = Vec::new();
    let mut skip_value = false;
    for arg in args {
        if std::mem::take(&mut skip_value) {
            continue;
        }
        let named = options.iter().find(|(flag, _)| arg == flag || arg.starts_with(&format!("{flag}=")));
        match named {
            Some((flag, takes_value)) => skip_value = *takes_value && arg == flag,
            None => kept.push(arg.clone()),
        }
    }
    kept
}

/// One argument quoted for a POSIX shell where it needs it.
fn shell_quoted(arg: &str) -> String {
    let plain = !arg.is_empty()
        && arg.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,#+@%".contains(c))
        && !arg.starts_with('#');
    if plain {
        arg.to_owned()
    } else {
        format!("'{}'", arg.replace('\'', "'\\''"))
    }
}

/// Writes `plan.json` and `jobs.txt` into `dir`.
pub fn write_plan(dir: &Path, plan: &JobPlan) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| BakeError::io(dir, e))?;
    let lines: String = plan
        .jobs
        .iter()
        .map(|job| job.command.iter().map(|a| shell_quoted(a)).collect::<Vec<_>>().join(" ") + "\n")
        .collect();
    write_atomically(&dir.join(JOBS_FILE), lines.as_bytes())?;
    let text = serde_json::to_string_pretty(plan)
        .map_err(|e| BakeError::Output { path: dir.join(PLAN_FILE), message: e.to_string() })?;
    write_atomically(&dir.join(PLAN_FILE), (text + "\n").as_bytes())
}

/// What `merge` assembled.
#[derive(Debug, Clone, Serialize)]
pub struct MergeReport {
    pub jobs: usize,
    pub lightmaps: usize,
}

/// Checks every job of the plan in `dir` against it (each wrote a bake of
/// the plan's scene that baked exactly its region's nodes, with its
/// lightmap files present) and writes one bake into `out`: every job's
/// lightmaps, the first job's irradiance volume, and a `bake.json` listing
/// them all with every job's region. Nothing is written unless every
/// check passes.
pub fn merge(dir: &Path, out: &Path) -> Result<MergeReport> {
    let plan_path = dir.join(PLAN_FILE);
    let text = std::fs::read_to_string(&plan_path).map_err(|e| BakeError::io(&plan_path, e))?;
    let plan: JobPlan = serde_json::from_str(&text).map_err(|e| BakeError::InvalidSetting {
        setting: "merge",
        problem: format!("{}: {e}", plan_path.display()),
    })?;
    let invalid = |problem: String| BakeError::InvalidSetting { setting: "merge", problem };
    let mut merged: Option<serde_json::Value> = None;
    let mut records: Vec<LightmapRecord> = Vec::new();
    let mut regions = Vec::new();
    let mut files: Vec<(PathBuf, String)> = Vec::new();
    let mut total_seconds = 0.0;
    for (k, job) in plan.jobs.iter().enumerate() {
        let job_dir = dir.join(&job.out);
        let (report_path, report) = read_bake_report(&job_dir, "merge")
            .map_err(|e| invalid(format!("job {k} ({}) has no finished bake: {e}", job_dir.display())))?;
        if report["scene"].as_str() != Some(plan.scene.as_str()) {
            return Err(invalid(format!(
                "{} baked {}, the plan is for {}",
                report_path.display(),
                report["scene"],
                plan.scene
            )));
        }
        let mut baked: Vec<String> = serde_json::from_value(report["regions"][0]["baked"].clone()).unwrap_or_default();
        let mut expected = job.nodes.clone();
        baked.sort();
        expected.sort();
        if baked != expected {
            return Err(invalid(format!(
                "{} baked {baked:?}, but the plan gives job {k} {:?}",
                report_path.display(),
                job.nodes
            )));
        }
        let job_records: Vec<LightmapRecord> = serde_json::from_value(report["lightmaps"].clone())
            .map_err(|e| invalid(format!("{}: {e}", report_path.display())))?;
        for record in &job_records {
            let path = job_dir.join(&record.file);
            if !path.is_file() {
                return Err(invalid(format!("{} lists {}, which is missing", report_path.display(), path.display())));
            }
            files.push((path, record.file.clone()));
        }
        if k == 0 {
            for name in ["volume.exr", "volume.json"] {
                if job_dir.join(name).is_file() {
                    files.push((job_dir.join(name), name.to_owned()));
                }
            }
        }
        records.extend(job_records);
        regions.extend(report["regions"].as_array().cloned().unwrap_or_default());
        total_seconds += report["bake"]["timings"]["total"].as_f64().unwrap_or(0.0);
        merged.get_or_insert(report);
    }
    let mut seen = HashSet::new();
    for record in &records {
        if !seen.insert(record.file.to_lowercase()) {
            return Err(invalid(format!("two jobs wrote {}: the plan's regions overlap", record.file)));
        }
    }
    let Some(mut report) = merged else {
        return Err(invalid(format!("{} lists no jobs", plan_path.display())));
    };
    records.sort_by_key(|r| r.instance);
    report["lightmaps"] = serde_json::to_value(&records).map_err(|e| invalid(e.to_string()))?;
    report["regions"] = serde_json::Value::Array(regions);
    report["bake"]["timings"]["total"] = serde_json::json!(total_seconds);
    let contents: Vec<(String, Vec<u8>)> = files
        .iter()
        .map(|(path, name)| std::fs::read(path).map(|bytes| (name.clone(), bytes)).map_err(|e| BakeError::io(path, e)))
        .collect::<Result<_>>()?;
    let text = serde_json::to_string_pretty(&report).map_err(|e| invalid(e.to_string()))?;
    crate::output::write_files(out, &contents, ("bake.json", (text + "\n").into_bytes()))?;
    Ok(MergeReport { jobs: plan.jobs.len(), lightmaps: records.len() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn volume_options_are_dropped_with_their_values() {
        let args: Vec<String> =
            ["bake", "s.gltf", "--volume", "0,0,0:1,1,1", "--directions=64", "--probe-spacing=0.5", "--seed", "3"]
                .map(String::from)
                .to_vec();
        let kept = without_options(&args, &[("--volume", true), ("--probe-spacing", true)]);
        assert_eq!(kept, ["bake", "s.gltf", "--directions=64", "--seed", "3"]);
    }

    #[test]
    fn arguments_are_quoted_for_the_shell() {
        assert_eq!(shell_quoted("--only"), "--only");
        assert_eq!(shell_quoted("#3,#4"), "'#3,#4'");
        assert_eq!(shell_quoted("my scene.gltf"), "'my scene.gltf'");
        assert_eq!(shell_quoted("it's"), "'it'\\''s'");
    }
}
