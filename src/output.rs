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

/// One lightmap's entry in `bake.json`.
#[derive(Debug, Clone, Serialize)]
pub struct LightmapRecord {
    pub node: String,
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
    pub mean_irradiance: [f32; 3],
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
    for (r, kind) in texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap, .. } = kind {
            let l = *lightmap as usize;
            texel_counts[l] += 1;
            let area = f64::from(texels.receivers.coverage[r]);
            covered_area[l] += area;
            if output.resolved.invalid[r] {
                invalid[l] += 1;
            } else {
                valid_area[l] += area;
            }
        }
    }
    let lightmaps = texels
        .lightmaps
        .iter()
        .enumerate()
        .map(|(l, lightmap)| {
            let instance = &scene.instances[lightmap.instance];
            let image = &output.lightmaps[l];
            let mean = image.iter().copied().sum::<glam::Vec3>() / image.len().max(1) as f32;
            LightmapRecord {
                node: instance.node_name.clone(),
                mesh: instance.mesh_name.clone(),
                file: format!("{}.exr", file_safe_name(&instance.node_name, &mut taken)),
                width: lightmap.width,
                height: lightmap.height,
                texel_count: texel_counts[l],
                coverage: if covered_area[l] > 0.0 { valid_area[l] / covered_area[l] } else { 0.0 },
                invalid_texels: invalid[l],
                mean_irradiance: mean.to_array(),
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
        bake: output.stats.clone(),
    }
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
    let file = pending(dir, &path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
    std::fs::write(&file.temporary, bytes).map_err(|e| BakeError::io(&file.temporary, e))?;
    std::fs::rename(&file.temporary, &file.destination).map_err(|e| BakeError::io(&file.destination, e))
}

fn pending(dir: &Path, file: &str) -> PendingFile {
    let destination = dir.join(file);
    let name = destination.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let temporary = destination.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    PendingFile { temporary, destination }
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
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(channels),
    );
    Image::from_layer(layer).write().to_file(path).map_err(|e| e.to_string())
}

/// Writes every lightmap, `bake.json` and the `extra` files (name in `dir`,
/// contents) into `dir`, atomically.
pub fn write_bake(dir: &Path, report: &BakeReport, output: &BakeOutput, extra: &[(String, Vec<u8>)]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| BakeError::io(dir, e))?;
    let mut files = Vec::new();
    for (name, bytes) in extra {
        let file = pending(dir, name);
        if let Some(parent) = file.destination.parent() {
            std::fs::create_dir_all(parent).map_err(|e| BakeError::io(parent, e))?;
        }
        std::fs::write(&file.temporary, bytes).map_err(|e| BakeError::io(&file.temporary, e))?;
        files.push(file);
    }
    for (l, (record, image)) in report.lightmaps.iter().zip(&output.lightmaps).enumerate() {
        let file = pending(dir, &record.file);
        let (width, height) = (record.width as usize, record.height as usize);
        let mut layers = vec![("", image)];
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
    if let (Some(volume), Some(volume_report)) = (&output.volume, &report.volume) {
        let exr_file = pending(dir, &volume_report.file);
        write_exr(&exr_file.temporary, volume)
            .map_err(|message| BakeError::Output { path: exr_file.destination.clone(), message })?;
        files.push(exr_file);
        let json_file = pending(dir, "volume.json");
        let text = serde_json::to_string_pretty(volume_report)
            .map_err(|e| BakeError::Output { path: json_file.destination.clone(), message: e.to_string() })?;
        std::fs::write(&json_file.temporary, text + "\n").map_err(|e| BakeError::io(&json_file.temporary, e))?;
        files.push(json_file);
    }
    let json = pending(dir, "bake.json");
    let text = serde_json::to_string_pretty(report)
        .map_err(|e| BakeError::Output { path: json.destination.clone(), message: e.to_string() })?;
    std::fs::write(&json.temporary, text + "\n").map_err(|e| BakeError::io(&json.temporary, e))?;
    files.push(json);
    for file in &files {
        std::fs::rename(&file.temporary, &file.destination).map_err(|e| BakeError::io(&file.destination, e))?;
    }
    Ok(())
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
