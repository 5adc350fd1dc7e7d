//! The bundle screen: how many rays a side each bundle pass rasterizes and
//! into how many tiles a direction is split, chosen from the texels.
//!
//! A receiver's ray runs through the centre of its bundle pixel, so the
//! ray spacing is the lateral error of every hit: it should be below the
//! texel size, or texels see past walls and light leaks at junctions; far
//! below it, the bake rasterizes many fragments per receiver for nothing.
//! `--bundle-resolution auto` (the default) aims at half the typical
//! texel, the 10th percentile of the texel sizes weighted by texel count
//! (not the single smallest, which one tiny prop would set), splits a
//! direction into tiles where that needs more than `MAX_AUTO_RESOLUTION`
//! rays a side, and names the lightmaps whose texels are much finer than
//! that. `--ray-spacing` and `--rays-per-texel` set the spacing instead,
//! and a number for `--bundle-resolution` (or `--tiles`) fixes the screen.

use glam::{Vec2, Vec3};
use serde::Serialize;

use crate::bake::settings::BakeSettings;
use crate::bake::texels::{Lightmap, TexelData};
use crate::error::{BakeError, Result};
use crate::gpu::interface::BundlePush;
use crate::scene::Scene;

/// The eight corners of the world box `lo`..`hi`.
fn box_corners(lo: Vec3, hi: Vec3) -> impl Iterator<Item = Vec3> {
    (0..8u32).map(move |corner| {
        let pick = |bit: u32, a: f32, b: f32| if corner & bit != 0 { b } else { a };
        Vec3::new(pick(1, lo.x, hi.x), pick(2, lo.y, hi.y), pick(4, lo.z, hi.z))
    })
}

/// Rays of margin around a window of a pass's screen: a receiver takes the
/// best of the 3 × 3 pixels around its own (`nearest_crossing_pixel`), and
/// the corners round outward.
const WINDOW_MARGIN: f32 = 2.0;

/// `push` with its window narrowed to the rays of the part `min`..`max` of
/// its [0, 1]² screen, with a margin of [`WINDOW_MARGIN`] rays, inside its
/// screen and at least one ray across.
pub fn windowed_to(push: BundlePush, min: Vec2, max: Vec2) -> BundlePush {
    let resolution = push.virtual_resolution as f32;
    let (min, max) = (min * resolution, max * resolution);
    let clamp = |x: f32| x.clamp(0.0, resolution) as u32;
    let origin = [clamp((min.x - WINDOW_MARGIN).floor()), clamp((min.y - WINDOW_MARGIN).floor())];
    let end = [clamp((max.x + WINDOW_MARGIN).ceil()), clamp((max.y + WINDOW_MARGIN).ceil())];
    BundlePush { tile_origin: origin, tile_extent: [(end[0] - origin[0]).max(1), (end[1] - origin[1]).max(1)], ..push }
}

/// The part of the [0, 1]² screen of the orthographic pass `push` that the
/// world box `lo`..`hi` covers, from its eight corners as `ortho_screen`
/// (glsl/projection.glsl) places points.
pub fn ortho_screen_box(push: &BundlePush, lo: Vec3, hi: Vec3) -> (Vec2, Vec2) {
    let [cx, cy, cz, half] = push.center_radius;
    let centre = Vec3::new(cx, cy, cz);
    let (u, v) = (Vec3::from_slice(&push.axis_u[..3]), Vec3::from_slice(&push.axis_v[..3]));
    box_corners(lo, hi).fold((Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)), |(min, max), p| {
        let rel = p - centre;
        let screen = Vec2::new(rel.dot(u), rel.dot(v)) / half * 0.5 + 0.5;
        (min.min(screen), max.max(screen))
    })
}

/// The part of the [0, 1]² screen of the point-light face pass `push` that
/// the world box `lo`..`hi` covers, from its eight corners as
/// `point_face_screen` (glsl/projection.glsl) places points: a box whose
/// corners all lie in front of the light projects into the hull of
/// theirs. `None` where one does not, and the box may cover any of it.
pub fn point_face_screen_box(push: &BundlePush, lo: Vec3, hi: Vec3) -> Option<(Vec2, Vec2)> {
    let light = Vec3::from_slice(&push.center_radius[..3]);
    let (u, v) = (Vec3::from_slice(&push.axis_u[..3]), Vec3::from_slice(&push.axis_v[..3]));
    let d = Vec3::from_slice(&push.axis_d[..3]);
    box_corners(lo, hi).try_fold((Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)), |(min, max), p| {
        let rel = p - light;
        let depth = rel.dot(d);
        (depth > 0.0).then(|| {
            let screen = Vec2::new(rel.dot(u), rel.dot(v)) / depth * 0.5 + 0.5;
            (min.min(screen), max.max(screen))
        })
    })
}

/// Tiles per side beyond which a density request is refused rather than
/// silently costing hours.
pub const MAX_DENSITY_TILES: u32 = 64;

/// The largest side `auto` gives one tile: 4 MiB of list heads.
pub const MAX_AUTO_RESOLUTION: u32 = 1024;

/// The smallest side `auto` gives a bundle, however coarse the texels.
pub const MIN_AUTO_RESOLUTION: u32 = 64;

/// The largest side of one light pass's tile: 16 MiB of list heads. A
/// light bundle finer than this is tiled.
pub const MAX_LIGHT_RESOLUTION: u32 = 2048;

/// The side a bundle has without `auto` and without a number (with
/// `--tiles`).
pub const DEFAULT_RESOLUTION: u32 = 512;

/// `auto` aims at this many ray spacings per typical texel.
const RAYS_PER_TYPICAL_TEXEL: f32 = 2.0;

/// Lightmaps whose texels are this much finer than the typical texel are
/// named in a warning.
const OUTLIER_FACTOR: f32 = 4.0;

/// The half-size of a direction's screen for a bounding sphere of `radius`:
/// two ray spacings larger, so that a screen moved by a sub-ray grid offset
/// ([`crate::directions::BundleFrame`]) still covers the sphere.
pub fn screen_half_size(radius: f32, virtual_resolution: u32) -> f32 {
    radius * (1.0 + 4.0 / virtual_resolution as f32)
}

/// What the bundle passes of a bake rasterize.
#[derive(Debug, Clone, Serialize)]
pub struct BundleScreen {
    /// Rays on a side of one tile pass (the list heads are this squared).
    pub resolution: u32,
    /// Tiles per side of a direction's screen.
    pub tiles: u32,
    /// Distance between neighbouring rays, metres.
    pub ray_spacing: f32,
    /// Whether `auto` chose the resolution.
    pub auto: bool,
    /// The 10th percentile of the texel sizes, metres (0 without lightmaps).
    pub typical_texel: f32,
    /// Rays on a side of a light bundle's whole screen (a sun's bundle, a
    /// point or spot light's cube face): `light_resolution_scale` times a direction's (a
    /// light pass keeps one depth per ray, and its shadow edges are as
    /// sharp as its rays are fine).
    pub light_virtual_resolution: u32,
    /// Lightmaps much finer than the spacing serves, for the user to see.
    pub warnings: Vec<String>,
}

impl BundleScreen {
    /// Rays on a side of a direction's whole (virtual) screen.
    pub fn virtual_resolution(&self) -> u32 {
        self.resolution * self.tiles
    }

    /// Rays on a side of the list heads: a light pass's tile where the
    /// bake has light passes on the light bundles' screen (the light
    /// screen in the fewest tiles of at most [`MAX_LIGHT_RESOLUTION`]),
    /// else a direction's.
    pub fn heads_side(&self, fine_light_passes: bool) -> u32 {
        let light = self.light_virtual_resolution;
        let light_tile = light.div_ceil(light.div_ceil(MAX_LIGHT_RESOLUTION));
        if fine_light_passes {
            self.resolution.max(light_tile)
        } else {
            self.resolution
        }
    }
}

/// The size of one of a lightmap's texels, metres; none for a lightmap
/// with no area.
fn texel_size(lightmap: &Lightmap) -> Option<f32> {
    (lightmap.uv_area > 0.0 && lightmap.world_area > 0.0)
        .then(|| (lightmap.world_area / lightmap.uv_area).sqrt() / lightmap.width as f32)
}

/// The lightmaps a bake writes: a split bake's proxies do not choose the
/// ray spacing.
fn baked(texels: &TexelData) -> impl Iterator<Item = &Lightmap> {
    texels.lightmaps.iter().filter(|l| l.role == crate::bake::regions::LightmapRole::Baked)
}

/// The size of one texel of each lightmap, metres, with its texel count.
fn texel_sizes(texels: &TexelData) -> Vec<(f32, f32)> {
    baked(texels).filter_map(|l| Some((texel_size(l)?, l.uv_area * (l.width * l.height) as f32))).collect()
}

/// The size below which `fraction` of all texels lie.
fn percentile(mut sizes: Vec<(f32, f32)>, fraction: f32) -> Option<f32> {
    sizes.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f32 = sizes.iter().map(|s| s.1).sum();
    let mut seen = 0.0;
    for (size, count) in &sizes {
        seen += count;
        if seen >= fraction * total {
            return Some(*size);
        }
    }
    sizes.last().map(|s| s.0)
}

/// Chooses the screen for `texels` of `scene` under `settings`.
pub fn bundle_screen(scene: &Scene, texels: &TexelData, settings: &BakeSettings) -> Result<BundleScreen> {
    let diameter = 2.0 * texels.radius;
    let sizes = texel_sizes(texels);
    let smallest = sizes.iter().map(|s| s.0).fold(f32::INFINITY, f32::min);
    let typical = percentile(sizes.clone(), 0.1);
    let wanted = match (settings.ray_spacing, settings.rays_per_texel) {
        (Some(spacing), _) => Some(spacing),
        (None, Some(rays)) if smallest.is_finite() => Some(smallest / rays),
        _ => None,
    };
    let auto = settings.bundle_resolution.is_none() && settings.tiles.is_none();
    let (resolution, tiles) = match (settings.bundle_resolution, settings.tiles) {
        (resolution, Some(tiles)) => (resolution.unwrap_or(DEFAULT_RESOLUTION), tiles),
        (Some(resolution), None) => {
            let tiles = wanted.map_or(1, |spacing| (diameter / (resolution as f32 * spacing)).ceil() as u32);
            (resolution, tiles.max(1))
        }
        (None, None) => {
            let spacing = wanted.or(typical.map(|t| t / RAYS_PER_TYPICAL_TEXEL));
            // Five rays more than the diameter needs pay for the screen's
            // margin for the grid offset (`screen_half_size`).
            let rays = spacing.map_or(DEFAULT_RESOLUTION, |s| (diameter / s).ceil().min(u32::MAX as f32) as u32 + 5);
            let tiles = rays.div_ceil(MAX_AUTO_RESOLUTION).max(1);
            (rays.div_ceil(tiles).clamp(MIN_AUTO_RESOLUTION, MAX_AUTO_RESOLUTION), tiles)
        }
    };
    if tiles >= MAX_DENSITY_TILES {
        return Err(BakeError::InvalidSetting {
            setting: "--ray-spacing/--rays-per-texel",
            problem: format!(
                "that density needs {tiles}² tiles per direction ({MAX_DENSITY_TILES}² at most); raise --bundle-resolution or ask for fewer rays"
            ),
        });
    }
    let ray_spacing = 2.0 * screen_half_size(texels.radius, tiles * resolution) / (tiles * resolution) as f32;
    let warnings = baked(texels)
        .filter_map(|l| {
            let size = texel_size(l)?;
            (auto && size * OUTLIER_FACTOR < ray_spacing * RAYS_PER_TYPICAL_TEXEL).then(|| {
                format!(
                    "{}: texels of {:.4} m get {:.2} bundle rays across (ray spacing {:.4} m, chosen for the typical texel of {:.4} m); \
                     --rays-per-texel or --ray-spacing serve it better",
                    scene.instances[l.instance].node_name,
                    size,
                    size / ray_spacing,
                    ray_spacing,
                    typical.unwrap_or(0.0)
                )
            })
        })
        .collect();
    Ok(BundleScreen {
        resolution,
        tiles,
        ray_spacing,
        auto,
        typical_texel: typical.unwrap_or(0.0),
        light_virtual_resolution: tiles * resolution * settings.light_resolution_scale,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_face_sees_a_box_in_front_of_the_light_within_its_corners() {
        // The +z face of a light at the origin: screen x along +x, y along
        // +y. A unit cube 2 to 3 in front, 1 to 2 right, 0 to 1 up: its
        // near corners reach farthest out, its far ones stay nearest the
        // axis.
        let push = BundlePush {
            axis_u: [1.0, 0.0, 0.0, 0.0],
            axis_v: [0.0, 1.0, 0.0, 0.0],
            axis_d: [0.0, 0.0, 1.0, 0.0],
            ..bytemuck::Zeroable::zeroed()
        };
        let (min, max) = point_face_screen_box(&push, Vec3::new(1.0, 0.0, 2.0), Vec3::new(2.0, 1.0, 3.0)).unwrap();
        let expected_min = Vec2::new(1.0 / 3.0, 0.0) * 0.5 + 0.5;
        let expected_max = Vec2::new(2.0 / 2.0, 1.0 / 2.0) * 0.5 + 0.5;
        assert!(min.abs_diff_eq(expected_min, 1e-6) && max.abs_diff_eq(expected_max, 1e-6), "{min} {max}");
        // A box reaching behind the light bounds nothing.
        assert_eq!(point_face_screen_box(&push, Vec3::new(-1.0, -1.0, -1.0), Vec3::new(1.0, 1.0, 1.0)), None);
    }

    #[test]
    fn the_percentile_weighs_lightmaps_by_their_texels() {
        // One tiny prop of 100 fine texels among 10 000 coarse ones.
        let sizes = vec![(0.001, 100.0), (0.05, 10_000.0)];
        assert_eq!(percentile(sizes.clone(), 0.1), Some(0.05));
        assert_eq!(percentile(sizes, 0.005), Some(0.001));
        assert_eq!(percentile(Vec::new(), 0.1), None);
    }
}
