//! Writing a bake: one OpenEXR lightmap per receiving instance, the
//! irradiance volume (`volume.exr`, `volume.json`) when one was baked, and a
//! `bake.json` that describes them.
//!
//! Nothing is half-written: every file goes to a temporary name in the
//! output directory first and is renamed into place only once all of them
//! were written, so a failed or interrupted bake leaves no partial output.
//! Lightmaps are RGB float32 irradiance, linear, row 0 at v = 0 (glTF's UV
//! origin is the image's first row), so they apply with TEXCOORD_1 as is.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::bake::resolve::INVALID_BACK_FACE_FRACTION;
use crate::bake::texels::ReceiverKind;
use crate::bake::{BakeOutput, BakeStats};
use crate::error::{BakeError, Result};
use crate::scene::tessellation::TessellationOverride;
use crate::scene::unwrap::GeneratedUvsReport;
use crate::scene::Scene;
use crate::volume::{write_exr, VolumeReport};

/// Which output of a bake, and which of its lightmaps, a record is (a
/// split bake has one output per region).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LightmapSource {
    pub output: usize,
    pub lightmap: usize,
}

/// One lightmap's entry in `bake.json`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct LightmapRecord {
    pub node: String,
    /// The node's mesh instance, numbered in scene order (`--only #N`).
    #[serde(default)]
    pub instance: usize,
    pub mesh: String,
    pub file: String,
    pub width: u32,
    pub height: u32,
    /// Texels with at least one sample on the mesh.
    pub texel_count: usize,
    /// Fraction of the charts' UV area inside texels that baked validly.
    pub coverage: f64,
    /// Texels whose rays mostly met back faces (inside geometry); their
    /// values were filled from valid neighbours.
    pub invalid_texels: usize,
    /// Texels whose every sample lies more than a texel inside other
    /// geometry (never seen), and the coverage over the other texels.
    #[serde(default)]
    pub buried_texels: usize,
    #[serde(default)]
    pub visible_coverage: f64,
    pub mean_irradiance: [f32; 3],
    /// Kept from the previous bake by a partial re-bake in place: this bake
    /// did not write it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub frozen: bool,
    #[serde(skip)]
    pub source: LightmapSource,
}

/// The whole `bake.json`.
#[derive(Debug, Clone, Serialize)]
pub struct BakeReport {
    pub scene: String,
    pub lightmaps: Vec<LightmapRecord>,
    /// Meshes baked without a lightmap (no lightmap UV set): they still
    /// occlude, reflect and emit.
    pub meshes_without_lightmap: Vec<String>,
    /// Lightmap UVs `--generate-uvs` made, and how.
    pub generated_lightmap_uvs: Option<GeneratedUvsReport>,
    /// `--tessellation*` as given: the preview tessellates the same way.
    pub tessellation_override: Option<TessellationOverride>,
    pub warnings: Vec<String>,
    pub invalid_back_face_fraction: f32,
    /// The irradiance volume, when one was baked (also in `volume.json`).
    pub volume: Option<VolumeReport>,
    /// A split bake's regions (`bake` is then the first region's, with the
    /// memory plan of the largest).
    pub regions: Vec<crate::bake::regions::RegionReport>,
    pub bake: BakeStats,
}

/// A name safe in any file system, made unique against `taken`
/// (case-insensitively, for case-insensitive file systems).
pub fn file_safe_name(name: &str, taken: &mut HashSet<String>) -> String {
    let mut base: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' { c } else { '_' })
        .collect();
    base = base.trim_matches('.').to_owned();
    if base.is_empty() {
        base = "lightmap".into();
    }
    let mut candidate = base.clone();
    let mut n = 2;
    while !taken.insert(candidate.to_lowercase()) {
        candidate = format!("{base}-{n}");
        n += 1;
    }
    candidate
}

/// Builds the report for a bake.
pub fn report(scene: &Scene, output: &BakeOutput) -> BakeReport {
    let texels = &output.texels;
    let mut taken = HashSet::new();
    let mut texel_counts = vec![0usize; texels.lightmaps.len()];
    let mut invalid = vec![0usize; texels.lightmaps.len()];
    let mut covered_area = vec![0f64; texels.lightmaps.len()];
    let mut valid_area = vec![0f64; texels.lightmaps.len()];
    let mut buried = vec![0usize; texels.lightmaps.len()];
    let mut buried_area = vec![0f64; texels.lightmaps.len()];
    let mut valid_visible_area = vec![0f64; texels.lightmaps.len()];
    for (r, kind) in texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap, .. } = kind {
            let l = *lightmap as usize;
            texel_counts[l] += 1;
            let area = f64::from(texels.receivers.coverage[r]);
            covered_area[l] += area;
            if texels.receivers.buried[r] {
                buried[l] += 1;
                buried_area[l] += area;
            }
            if output.resolved.invalid[r] {
                invalid[l] += 1;
            } else {
                valid_area[l] += area;
                if !texels.receivers.buried[r] {
                    valid_visible_area[l] += area;
                }
            }
        }
    }
    let lightmaps = texels
        .lightmaps
        .iter()
        .enumerate()
        // Every lightmap takes its name, so that the names do not depend on
        // which of them a split bake bakes.
        .map(|(l, lightmap)| (l, lightmap, file_safe_name(&scene.instances[lightmap.instance].node_name, &mut taken)))
        .filter(|(_, lightmap, _)| lightmap.role == crate::bake::regions::LightmapRole::Baked)
        .map(|(l, lightmap, name)| {
            let instance = &scene.instances[lightmap.instance];
            let image = &output.lightmaps[l];
            let mean = image.iter().copied().sum::<glam::Vec3>() / image.len().max(1) as f32;
            LightmapRecord {
                node: instance.node_name.clone(),
                instance: lightmap.instance,
                mesh: instance.mesh_name.clone(),
                file: format!("{name}.exr"),
                width: lightmap.width,
                height: lightmap.height,
                texel_count: texel_counts[l],
                coverage: if covered_area[l] > 0.0 { valid_area[l] / covered_area[l] } else { 0.0 },
                invalid_texels: invalid[l],
                buried_texels: buried[l],
                visible_coverage: {
                    let visible = covered_area[l] - buried_area[l];
                    if visible > 0.0 {
                        valid_visible_area[l] / visible
                    } else {
                        0.0
                    }
                },
                mean_irradiance: mean.to_array(),
                frozen: false,
                source: LightmapSource { output: 0, lightmap: l },
            }
        })
        .collect();
    BakeReport {
        scene: scene.path.display().to_string(),
        lightmaps,
        meshes_without_lightmap: scene
            .instances
            .iter()
            .filter(|i| i.lightmap_uv.is_none())
            .map(|i| format!("{} (mesh {})", i.node_name, i.mesh_name))
            .collect(),
        generated_lightmap_uvs: None,
        tessellation_override: None,
        warnings: scene.warnings.iter().chain(&output.stats.warnings).cloned().collect(),
        invalid_back_face_fraction: INVALID_BACK_FACE_FRACTION,
        volume: output.volume.as_ref().map(VolumeReport::new),
        regions: output.stats.region.iter().cloned().collect(),
        bake: output.stats.clone(),
    }
}

/// The report of a bake in regions: every region's lightmaps, warnings
/// and region records; the first region's stats, with the memory plan of
/// the largest region and the time of all. `outputs` is not empty.
pub fn report_split(scene: &Scene, outputs: &[BakeOutput]) -> BakeReport {
    let mut reports = outputs.iter().map(|o| report(scene, o));
    let mut merged = reports.next().expect("a bake has at least one output");
    for (k, region) in reports.enumerate() {
        for mut record in region.lightmaps {
            record.source.output = k + 1;
            merged.lightmaps.push(record);
        }
        for warning in region.warnings {
            if !merged.warnings.contains(&warning) {
                merged.warnings.push(warning);
            }
        }
        merged.regions.extend(region.regions);
        merged.volume = merged.volume.or(region.volume);
        merged.bake.timings.total += region.bake.timings.total;
        if region.bake.memory.device_local_bytes > merged.bake.memory.device_local_bytes {
            merged.bake.memory = region.bake.memory;
        }
    }
    merged.lightmaps.sort_by_key(|r| r.instance);
    merged
}

struct PendingFile {
    temporary: PathBuf,
    destination: PathBuf,
}

impl Drop for PendingFile {
    fn drop(&mut self) {
        // Still here means it was never renamed into place.
        let _ = std::fs::remove_file(&self.temporary);
    }
}

/// Writes `bytes` to `path` through a temporary file beside it, so that
/// `path` either keeps what it held or holds all of `bytes`.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    commit(&[pending_bytes(dir, &name, bytes)?])
}

fn pending(dir: &Path, file: &str) -> PendingFile {
    let destination = dir.join(file);
    let name = destination.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let temporary = destination.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    PendingFile { temporary, destination }
}

/// A partial re-bake written over the previous bake in `previous`: its
/// records of the lightmaps this bake did not make stay listed, marked
/// frozen (their files stay as they are).
pub fn keep_frozen_records(report: &mut BakeReport, previous: &Path) -> Result<()> {
    let (path, previous) = read_bake_report(previous, "--previous")?;
    let records: Vec<LightmapRecord> = serde_json::from_value(previous["lightmaps"].clone()).map_err(|e| {
        BakeError::InvalidSetting { setting: "--previous", problem: format!("{}: {e}", path.display()) }
    })?;
    for mut record in records {
        if !report.lightmaps.iter().any(|r| r.file == record.file) {
            record.frozen = true;
            report.lightmaps.push(record);
        }
    }
    report.lightmaps.sort_by_key(|r| r.instance);
    Ok(())
}

/// One lightmap of a written bake, read back.
pub struct ReadLightmap {
    pub instance: usize,
    pub width: u32,
    pub height: u32,
    /// RGBA per texel, row-major, row 0 at v = 0.
    pub rgba: Vec<[f32; 4]>,
}

/// `DIR/bake.json` of the bake in `dir`, parsed, and its path; `setting`
/// names the option that pointed at it in errors.
pub fn read_bake_report(dir: &Path, setting: &'static str) -> Result<(PathBuf, serde_json::Value)> {
    let report_path = dir.join("bake.json");
    let text = std::fs::read_to_string(&report_path).map_err(|e| BakeError::io(&report_path, e))?;
    let report = serde_json::from_str(&text)
        .map_err(|e| BakeError::InvalidSetting { setting, problem: format!("{}: {e}", report_path.display()) })?;
    Ok((report_path, report))
}

/// Every lightmap `bake.json` in `dir` lists, matched to `scene`'s
/// instances by number where the record has one (and its node name
/// agrees), by node name otherwise.
pub fn read_lightmaps(scene: &Scene, dir: &Path, setting: &'static str) -> Result<Vec<ReadLightmap>> {
    let (report_path, report) = read_bake_report(dir, setting)?;
    let invalid = |problem: String| BakeError::InvalidSetting { setting, problem };
    let mut lightmaps = Vec::new();
    for entry in report["lightmaps"].as_array().cloned().unwrap_or_default() {
        let (Some(node), Some(file)) = (entry["node"].as_str(), entry["file"].as_str()) else {
            continue;
        };
        let numbered = entry["instance"].as_u64().map(|k| k as usize);
        let instance = match numbered {
            Some(k) if scene.instances.get(k).is_some_and(|i| i.node_name == node) => k,
            Some(k) => {
                return Err(invalid(format!(
                    "{} lists instance {k} as node '{node}', but the scene's instance {k} is {}; was it baked from another scene?",
                    report_path.display(),
                    scene.instances.get(k).map_or("missing".to_owned(), |i| format!("'{}'", i.node_name))
                )))
            }
            None => scene.instances.iter().position(|i| i.node_name == node).ok_or_else(|| {
                invalid(format!("{} names node '{node}', which the scene does not have", report_path.display()))
            })?,
        };
        let path = dir.join(file);
        let image = exr::prelude::read_first_rgba_layer_from_file(
            &path,
            |resolution, _| (resolution.width(), vec![[0f32; 4]; resolution.width() * resolution.height()]),
            |(width, texels), position, (r, g, b, a): (f32, f32, f32, f32)| {
                texels[position.y() * *width + position.x()] = [r, g, b, a]
            },
        )
        .map_err(|e| invalid(format!("{}: {e}", path.display())))?;
        let size = image.layer_data.size;
        lightmaps.push(ReadLightmap {
            instance,
            width: size.width() as u32,
            height: size.height() as u32,
            rgba: image.layer_data.channel_data.pixels.1,
        });
    }
    Ok(lightmaps)
}

/// Writes `files` (name in `dir`, contents) and then `last` into `dir`,
/// all or nothing: each goes to a temporary name first, and all are
/// renamed into place once every one was written (`last` after the rest,
/// so that a reader that finds it finds the others).
pub fn write_files(dir: &Path, files: &[(String, Vec<u8>)], last: (&str, Vec<u8>)) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| BakeError::io(dir, e))?;
    let pending: Vec<PendingFile> = files
        .iter()
        .map(|(name, bytes)| pending_bytes(dir, name, bytes))
        .chain([pending_bytes(dir, last.0, &last.1)])
        .collect::<Result<_>>()?;
    commit(&pending)
}

/// `bytes` written under a temporary name for `name` in `dir` (its folders
/// made), to be renamed into place by [`commit`].
fn pending_bytes(dir: &Path, name: &str, bytes: &[u8]) -> Result<PendingFile> {
    let file = pending(dir, name);
    if let Some(parent) = file.destination.parent() {
        std::fs::create_dir_all(parent).map_err(|e| BakeError::io(parent, e))?;
    }
    std::fs::write(&file.temporary, bytes).map_err(|e| BakeError::io(&file.temporary, e))?;
    Ok(file)
}

/// Renames every written file into place.
fn commit(files: &[PendingFile]) -> Result<()> {
    for file in files {
        std::fs::rename(&file.temporary, &file.destination).map_err(|e| BakeError::io(&file.destination, e))?;
    }
    Ok(())
}

/// Per texel of lightmap `l`: 1 where it baked validly, 0 where its value
/// was filled from neighbours (outside every chart, or inside geometry).
pub fn validity_mask(output: &BakeOutput, l: u32) -> Vec<f32> {
    let lightmap = &output.texels.lightmaps[l as usize];
    let mut mask = vec![0.0; (lightmap.width * lightmap.height) as usize];
    for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap: owner, x, y } = *kind {
            if owner == l && !output.resolved.invalid[r] {
                mask[(y * lightmap.width + x) as usize] = 1.0;
            }
        }
    }
    mask
}

/// Writes RGB float images as one EXR: each `(prefix, image)` becomes the
/// channels `prefixR`, `prefixG`, `prefixB`; `alpha` becomes `A`.
fn write_channels(
    path: &Path,
    width: usize,
    height: usize,
    layers: &[(&str, &Vec<glam::Vec3>)],
    alpha: Vec<f32>,
) -> Result<(), String> {
    use exr::prelude::*;
    let mut channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
    channels.push(AnyChannel::new("A", FlatSamples::F32(alpha)));
    for (prefix, image) in layers {
        for (c, name) in ["R", "G", "B"].iter().enumerate() {
            let samples: Vec<f32> = image.iter().map(|v| v[c]).collect();
            channels.push(AnyChannel::new(format!("{prefix}{name}").as_str(), FlatSamples::F32(samples)));
        }
    }
    let layer = Layer::new(
        (width, height),
        LayerAttributes::named("lightmap"),
        // Increasing line order: chunks compressed in parallel are still
        // written in one order, so the same bake writes the same bytes.
        Encoding { line_order: LineOrder::Increasing, ..Encoding::FAST_LOSSLESS },
        AnyChannels::sort(channels),
    );
    Image::from_layer(layer).write().to_file(path).map_err(|e| e.to_string())
}

/// Writes every lightmap, `bake.json` and the `extra` files (name in `dir`,
/// contents) into `dir`, atomically.
pub fn write_bake(dir: &Path, report: &BakeReport, output: &BakeOutput, extra: &[(String, Vec<u8>)]) -> Result<()> {
    write_split(dir, report, std::slice::from_ref(output), extra)
}

/// [`write_bake`] for the outputs of a bake in regions, as
/// [`report_split`] reports them. Records of lightmaps this bake did not
/// make (a partial re-bake in place keeps the frozen ones) have no output
/// and are listed only.
pub fn write_split(dir: &Path, report: &BakeReport, outputs: &[BakeOutput], extra: &[(String, Vec<u8>)]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| BakeError::io(dir, e))?;
    let mut files: Vec<PendingFile> =
        extra.iter().map(|(name, bytes)| pending_bytes(dir, name, bytes)).collect::<Result<_>>()?;
    for record in report.lightmaps.iter().filter(|r| !r.frozen) {
        let LightmapSource { output, lightmap: l } = record.source;
        let output = &outputs[output];
        let file = pending(dir, &record.file);
        let (width, height) = (record.width as usize, record.height as usize);
        let mut layers = vec![("", &output.lightmaps[l])];
        if let Some((direct, rest)) = &output.direct_lightmaps {
            layers.push(("direct.", &direct[l]));
            layers.push(("indirect.", &rest[l]));
        }
        if let Some(sh1) = &output.sh1_lightmaps {
            layers.extend(crate::directional::SH1_LAYERS.into_iter().zip(&sh1[l]));
        }
        write_channels(&file.temporary, width, height, &layers, validity_mask(output, l as u32))
            .map_err(|message| BakeError::Output { path: file.destination.clone(), message })?;
        files.push(file);
    }
    let volume = outputs.iter().find_map(|o| o.volume.as_ref());
    if let (Some(volume), Some(volume_report)) = (volume, &report.volume) {
        let exr_file = pending(dir, &volume_report.file);
        write_exr(&exr_file.temporary, volume)
            .map_err(|message| BakeError::Output { path: exr_file.destination.clone(), message })?;
        files.push(exr_file);
        let text = serde_json::to_string_pretty(volume_report)
            .map_err(|e| BakeError::Output { path: dir.join("volume.json"), message: e.to_string() })?;
        files.push(pending_bytes(dir, "volume.json", (text + "\n").as_bytes())?);
    }
    let text = serde_json::to_string_pretty(report)
        .map_err(|e| BakeError::Output { path: dir.join("bake.json"), message: e.to_string() })?;
    files.push(pending_bytes(dir, "bake.json", (text + "\n").as_bytes())?);
    commit(&files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_file_safe_and_unique() {
        let mut taken = HashSet::new();
        assert_eq!(file_safe_name("wall/left:1", &mut taken), "wall_left_1");
        assert_eq!(file_safe_name("Wall", &mut taken), "Wall");
        assert_eq!(file_safe_name("wall", &mut taken), "wall-2");
        assert_eq!(file_safe_name("..", &mut taken), "lightmap");
    }
}
