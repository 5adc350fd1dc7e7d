//! Lightmap UV generation (`--generate-uvs`) for meshes without the
//! lightmap UV set, as Unity, Bakery and Godot generate theirs.
//!
//! **Unwrapper.** `uvunwrap`: a pure-Rust implementation of xatlas's
//! pipeline (charts grown within a normal cone, LSCM flattening with
//! as-rigid-as-possible refinement, shape packing), chosen over the one
//! crate that binds xatlas (`xatlas-rs`, which vendors xatlas as of 2019 and
//! hands out slices of C memory with unchecked lifetimes) for being
//! maintained, safe and deterministic. Its output is checked, not trusted:
//! every unwrap's charts are rasterized at 4 × 4 points per texel and the
//! points inside more than one triangle counted ([`chart_overlap`]);
//! `bake.json` reports them and a bake warns of any.
//!
//! **Density and padding.** Each unwrap is packed at the bake's
//! `--texels-per-meter` in world units, with [`PADDING_TEXELS`] empty texels
//! around every chart, onto one page that grows to fit; the page is that
//! instance's lightmap, so the padding holds in real texels and bilinear
//! filtering and dilation never bleed between charts. A page over
//! `--max-resolution` (or any page with `--resolution N`) is packed instead
//! at the density that fills one page of that side.
//!
//! **Buried triangles.** Real assets hide surface inside other geometry:
//! Sponza's floors run on under its columns, walls through walls. Such a
//! triangle is never seen, and its texels would only be filled from their
//! neighbours. The caller finds them (`crate::bake::generate_lightmap_uvs`
//! casts rays from points of every triangle); a triangle buried in part is
//! split first, along its edges' midpoints and without T-junctions, until
//! its pieces are buried whole or seen ([`refine`]). Those buried whole
//! are packed as a mesh of their own at [`UnwrapSettings::buried_scale`]
//! of the density per side: they still get texels, a sixteenth as many at
//! the default 1/4. A triangle of a shared unwrap is split as the group of
//! instances needs it, and packed small only if it is buried in every
//! instance that shares it.
//!
//! **Sharing.** Instances of one mesh with the same world area share one
//! unwrap (their vertex order is the mesh's); every instance still gets its
//! own lightmap.
//!
//! **Cache.** An unwrap is stored under `DIR/lightmap-uvs/<hash>.bin`,
//! the hash covering the world positions, the triangles, the buried ones and
//! the packing options, so a re-bake into the same directory reuses it and `preview`
//! maps the lightmaps with the same UVs.

use std::collections::hash_map::Entry;
use std::collections::HashMap;
use std::path::Path;

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::BakeError;
use crate::scene::refine::{self, BurialTest};
use crate::scene::{MeshInstance, Scene};

/// Empty texels around every chart (charts are twice this apart).
pub const PADDING_TEXELS: u32 = 2;

/// The default [`UnwrapSettings::buried_scale`].
pub const DEFAULT_BURIED_SCALE: f32 = 0.25;

/// The default [`UnwrapSettings::buried_split_levels`]: a partly buried
/// triangle becomes up to 64 pieces.
pub const DEFAULT_BURIED_SPLIT_LEVELS: u32 = 3;

/// The directory of cached unwraps inside a bake's output directory.
pub const CACHE_DIR: &str = "lightmap-uvs";

/// How generated lightmaps are sized (recorded in `bake.json`, so that
/// `preview` finds the same cached unwraps).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UnwrapSettings {
    pub texels_per_meter: f32,
    pub max_resolution: u32,
    /// Every generated lightmap packed into one page this many texels wide.
    pub fixed_resolution: Option<u32>,
    /// The density of buried triangles' charts per side, as a fraction of
    /// the others' (1: no different).
    #[serde(default = "unscaled")]
    pub buried_scale: f32,
    /// Levels of splitting of partly buried triangles ([`refine`]; 0: none).
    #[serde(default)]
    pub buried_split_levels: u32,
}

fn unscaled() -> f32 {
    1.0
}

/// One unwrap: the new vertices (each the input vertex `xref`), the same
/// triangles, the lightmap UVs, and the page the charts were packed on.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Unwrap {
    xref: Vec<u32>,
    indices: Vec<u32>,
    uv: Vec<[f32; 2]>,
    width: u32,
    height: u32,
}

/// What `--generate-uvs` did, for `bake.json`.
#[derive(Debug, Clone, Serialize)]
pub struct GeneratedUvsReport {
    pub settings: UnwrapSettings,
    pub padding_texels: u32,
    pub instances: Vec<GeneratedUvs>,
}

/// What `--generate-uvs` did to one instance.
#[derive(Debug, Clone, Serialize)]
pub struct GeneratedUvs {
    pub node: String,
    pub mesh: String,
    pub width: u32,
    pub height: u32,
    /// Whether the unwrap came from the cache.
    pub cached: bool,
    /// Points of a 4 × 4 grid per texel inside more than one triangle
    /// (0 for charts that never overlap), and triangles without UV area.
    pub overlapping_points: usize,
    pub flat_triangles: usize,
    /// Triangles found inside other geometry, packed at the buried scale
    /// (pieces, where split), and input triangles split because they were
    /// partly buried ([`refine`]).
    pub buried_triangles: usize,
    pub split_triangles: usize,
}

/// Whether `--generate-uvs` gives `instance` lightmap UVs: it has
/// triangles and lacks the lightmap UV set.
pub fn needs_generated_uvs(instance: &MeshInstance) -> bool {
    instance.lightmap_uv.is_none() && !instance.triangles.is_empty()
}

/// Points of a 4 × 4 grid per texel of an instance's generated lightmap
/// that lie inside more than one of its triangles, and its triangles with
/// no UV area; (0, 0) for an instance without generated UVs.
pub fn chart_overlap(instance: &MeshInstance) -> (usize, usize) {
    let (Some([width, height]), Some(uv)) = (instance.lightmap_size, instance.lightmap_uv.as_ref()) else {
        return (0, 0);
    };
    let size = Vec2::new(width as f32, height as f32);
    let mut hits = vec![0u8; (width * height * 16) as usize];
    let mut flat = 0;
    for t in &instance.triangles {
        let p = t.map(|i| uv[i as usize] * size * 4.0);
        let double_area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
        if double_area.abs() < 1e-9 {
            flat += 1;
            continue;
        }
        let (lo, hi) = (p[0].min(p[1]).min(p[2]).floor(), p[0].max(p[1]).max(p[2]).ceil());
        for y in lo.y.max(0.0) as u32..(hi.y.max(0.0) as u32).min(height * 4) {
            for x in lo.x.max(0.0) as u32..(hi.x.max(0.0) as u32).min(width * 4) {
                let q = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                // Strictly inside, so that triangles sharing an edge do not
                // count as overlapping on it.
                let inside = (0..3).all(|k| {
                    let (a, b) = (p[k], p[(k + 1) % 3]);
                    (b - a).perp_dot(q - a) * double_area.signum() > 1e-4
                });
                if inside {
                    let cell = &mut hits[(y * width * 4 + x) as usize];
                    *cell = cell.saturating_add(1);
                }
            }
        }
    }
    (hits.iter().filter(|&&h| h > 1).count(), flat)
}

/// The triangles of one unwrap split into the parts packed at their own
/// scale: each part's indices and scale, and for every triangle its part
/// and place within it.
struct Parts {
    parts: Vec<(Vec<u32>, f32)>,
    place: Vec<(usize, usize)>,
}

fn split_buried(instance: &MeshInstance, buried: &[bool], buried_scale: f32) -> Parts {
    let mut parts: Vec<(Vec<u32>, f32)> = Vec::new();
    let mut part_of_scale = [None, None];
    let mut place = Vec::with_capacity(instance.triangles.len());
    for (t, triangle) in instance.triangles.iter().enumerate() {
        let hidden = buried.get(t).copied().unwrap_or(false) && buried_scale < 1.0;
        let part = *part_of_scale[usize::from(hidden)].get_or_insert_with(|| {
            parts.push((Vec::new(), if hidden { buried_scale } else { 1.0 }));
            parts.len() - 1
        });
        place.push((part, parts[part].0.len() / 3));
        parts[part].0.extend_from_slice(triangle);
    }
    Parts { parts, place }
}

fn pack(positions: &[[f32; 3]], parts: &Parts, density: uvunwrap::Density) -> Result<uvunwrap::Atlas, String> {
    let meshes: Vec<uvunwrap::MeshInput<'_>> = parts
        .parts
        .iter()
        .map(|(indices, scale)| uvunwrap::MeshInput { scale: *scale, ..uvunwrap::MeshInput::new(positions, indices) })
        .collect();
    let options = uvunwrap::Options { density, padding: PADDING_TEXELS, ..uvunwrap::Options::default() };
    uvunwrap::generate(&meshes, &options).map_err(|e| e.to_string())
}

fn unwrap(instance: &MeshInstance, settings: &UnwrapSettings, buried: &[bool]) -> Result<Unwrap, String> {
    let positions: Vec<[f32; 3]> = instance.positions.iter().map(|p| p.to_array()).collect();
    let parts = split_buried(instance, buried, settings.buried_scale);
    let fit_page = |side: u32| uvunwrap::Density::Auto { page_size: side };
    let mut atlas = match settings.fixed_resolution {
        Some(side) => pack(&positions, &parts, fit_page(side))?,
        None => pack(
            &positions,
            &parts,
            uvunwrap::Density::Fixed { texels_per_unit: settings.texels_per_meter, page_size: None },
        )?,
    };
    if atlas.width.max(atlas.height) > settings.max_resolution {
        atlas = pack(&positions, &parts, fit_page(settings.max_resolution))?;
    }
    if atlas.page_count != 1 {
        return Err(format!("its charts do not fit one {}-texel lightmap", atlas.width));
    }
    if atlas.meshes.len() != parts.parts.len() {
        return Err("the unwrapper returned a different number of meshes".into());
    }
    // One vertex list for the parts, the triangles back in their order.
    let mut first_vertex = Vec::with_capacity(atlas.meshes.len());
    let (mut xref, mut uv) = (Vec::new(), Vec::new());
    for mesh in &atlas.meshes {
        first_vertex.push(xref.len() as u32);
        xref.extend(mesh.vertices.iter().map(|v| v.xref));
        uv.extend(mesh.vertices.iter().map(|v| v.uv));
    }
    let mut indices = Vec::with_capacity(instance.triangles.len() * 3);
    for &(part, k) in &parts.place {
        let corners = atlas.meshes[part].indices.get(k * 3..k * 3 + 3).ok_or("the unwrapper dropped a triangle")?;
        indices.extend(corners.iter().map(|&c| c + first_vertex[part]));
    }
    Ok(Unwrap { xref, uv, indices, width: atlas.width, height: atlas.height })
}

/// The cache key of one unwrap: its input and options.
fn unwrap_hash(instance: &MeshInstance, settings: &UnwrapSettings, buried: &[bool]) -> String {
    let mut hasher = blake3::Hasher::new();
    hasher.update(b"bundlebake unwrap 3");
    for p in &instance.positions {
        hasher.update(bytemuck::cast_slice(&p.to_array()));
    }
    for t in &instance.triangles {
        hasher.update(bytemuck::cast_slice(t));
    }
    hasher.update(&settings.texels_per_meter.to_le_bytes());
    hasher.update(&settings.max_resolution.to_le_bytes());
    hasher.update(&settings.fixed_resolution.unwrap_or(0).to_le_bytes());
    hasher.update(&PADDING_TEXELS.to_le_bytes());
    hasher.update(&settings.buried_scale.to_le_bytes());
    let buried: Vec<u8> = buried.iter().map(|&b| u8::from(b)).collect();
    hasher.update(&buried);
    hasher.finalize().to_hex()[..32].to_owned()
}

/// The instance with the unwrap's vertices: every attribute copied from
/// the vertex each new one came from.
fn apply(instance: &mut MeshInstance, unwrap: &Unwrap) {
    let pick = |values: &[Vec3]| unwrap.xref.iter().map(|&x| values[x as usize]).collect::<Vec<_>>();
    instance.positions = pick(&instance.positions);
    instance.normals = pick(&instance.normals);
    instance.texcoords =
        instance.texcoords.iter().map(|set| unwrap.xref.iter().map(|&x| set[x as usize]).collect()).collect();
    instance.colors = unwrap.xref.iter().map(|&x| instance.colors[x as usize]).collect();
    instance.triangles = unwrap.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    instance.lightmap_uv = Some(unwrap.uv.iter().map(|&uv| Vec2::from(uv)).collect());
    instance.lightmap_size = Some([unwrap.width, unwrap.height]);
}

impl Scene {
    /// Gives every instance without lightmap UVs generated ones, reading
    /// and writing unwraps under `cache` (a bake's `DIR/lightmap-uvs`)
    /// when given. `buried[i]` flags the triangles of instance `i` that lie
    /// inside other geometry (empty: none).
    pub fn generate_lightmap_uvs(
        &mut self,
        settings: &UnwrapSettings,
        cache: Option<&Path>,
        burial: Option<&BurialTest<'_>>,
    ) -> Result<Vec<GeneratedUvs>, BakeError> {
        // Same mesh, same world area to 0.1%: the same unwrap.
        let share_key = |instance: &MeshInstance| {
            let area = instance.world_area();
            (instance.mesh_index, (area.max(1e-12).ln() * 1000.0).round() as i64 as u32)
        };
        let mut groups: HashMap<(usize, u32), Vec<usize>> = HashMap::new();
        for (index, instance) in self.instances.iter().enumerate().filter(|(_, i)| needs_generated_uvs(i)) {
            groups.entry(share_key(instance)).or_default().push(index);
        }
        // Triangles split where partly buried, and the pieces buried whole.
        let mut shared_buried: HashMap<(usize, u32), (Vec<bool>, usize)> = HashMap::new();
        for (key, members) in &groups {
            let refinement = burial
                .filter(|_| settings.buried_scale < 1.0)
                .map(|test| refine::refine_buried(&self.instances, members, settings, test));
            let buried = match refinement {
                Some(refinement) => {
                    members.iter().for_each(|&m| refine::apply(&mut self.instances[m], &refinement));
                    (refinement.buried, refinement.split_triangles)
                }
                None => (vec![false; self.instances[members[0]].triangles.len()], 0),
            };
            shared_buried.insert(*key, buried);
        }
        let mut shared: HashMap<(usize, u32), (Unwrap, bool)> = HashMap::new();
        let mut records = Vec::new();
        let path = self.path.clone();
        for instance in self.instances.iter_mut().filter(|i| needs_generated_uvs(i)) {
            let key = share_key(instance);
            let (buried, split_triangles) = &shared_buried[&key];
            if let Entry::Vacant(slot) = shared.entry(key) {
                slot.insert(cached_unwrap(instance, settings, cache, buried).map_err(|problem| {
                    BakeError::InvalidScene {
                        path: path.clone(),
                        problem: format!(
                            "cannot generate lightmap UVs for {} (mesh {}): {problem}",
                            instance.node_name, instance.mesh_name
                        ),
                    }
                })?);
            }
            let (unwrap, cached) = &shared[&key];
            apply(instance, unwrap);
            let (overlapping_points, flat_triangles) = chart_overlap(instance);
            if overlapping_points > 0 {
                self.warnings.push(format!(
                    "the generated lightmap UVs of {} (mesh {}) overlap at {overlapping_points} points of a 4×4 \
                     grid per texel: texels there mix two surfaces",
                    instance.node_name, instance.mesh_name
                ));
            }
            records.push(GeneratedUvs {
                node: instance.node_name.clone(),
                mesh: instance.mesh_name.clone(),
                width: unwrap.width,
                height: unwrap.height,
                cached: *cached,
                overlapping_points,
                flat_triangles,
                buried_triangles: buried.iter().filter(|&&b| b).count(),
                split_triangles: *split_triangles,
            });
        }
        Ok(records)
    }
}

/// The unwrap of `instance`, from the cache under `cache` when it holds it
/// (and whether it did), or made and stored there.
fn cached_unwrap(
    instance: &MeshInstance,
    settings: &UnwrapSettings,
    cache: Option<&Path>,
    buried: &[bool],
) -> Result<(Unwrap, bool), String> {
    let file = cache.map(|dir| dir.join(format!("{}.bin", unwrap_hash(instance, settings, buried))));
    let cached = file
        .as_ref()
        .and_then(|f| std::fs::read(f).ok())
        .and_then(|bytes| bincode::deserialize::<Unwrap>(&bytes).ok())
        .filter(|u| u.xref.iter().all(|&x| (x as usize) < instance.positions.len()));
    if let Some(unwrap) = cached {
        return Ok((unwrap, true));
    }
    let made = unwrap(instance, settings, buried)?;
    if let Some(file) = &file {
        let bytes = bincode::serialize(&made).map_err(|e| e.to_string())?;
        write_cache(file, &bytes).map_err(|e| e.to_string())?;
    }
    Ok((made, false))
}

/// Writes one cache file atomically: a temporary name, renamed.
fn write_cache(file: &Path, bytes: &[u8]) -> Result<(), BakeError> {
    let io = |e: std::io::Error| BakeError::Io { path: file.to_path_buf(), source: e };
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let temporary = file.with_extension("bin.tmp");
    std::fs::write(&temporary, bytes).map_err(io)?;
    std::fs::rename(&temporary, file).map_err(io)
}
