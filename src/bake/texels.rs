//! Bake stage "rasterize texels": lightmap layout, and the receivers the
//! gather computes irradiance for.
//!
//! Each mesh instance with the lightmap UV set gets one lightmap, sized from
//! a texel density (its world area against the UV area its charts cover) or
//! a fixed resolution. Its triangles are rasterized in UV space on the CPU
//! with 4×4 subsamples per texel: a texel stands for the patch of surface
//! its square covers, so it keeps [`SAMPLES_PER_TEXEL`] sample points spread
//! over its footprint (one per quadrant, at the quadrant's centre where the
//! surface covers it), and its albedo and emission are
//! the footprint averages. A triangle that touches a texel without covering
//! any of its subsamples (a chart thinner than a texel) still gives the
//! texel one sample, at the triangle point nearest the texel centre (moved a
//! hundredth of a texel inside the triangle's edge, off the crease where the
//! chart ends at a wall), so thin charts are not lost.
//!
//! Every surface reflects light, with or without a lightmap: the vertices of
//! instances without the UV set become receivers too, and the bundle pass
//! interpolates their radiance across their triangles.
//!
//! This stage also builds the bundle geometry (world-space vertices tagged
//! with where their radiance comes from), since it assigns the
//! radiance-cache entries.

use glam::{Vec2, Vec3, Vec4};

use crate::bake::cut_outs::CutOuts;
use crate::bake::emitters::EmitterSelection;
use crate::bake::facet_concavity::FacetRings;
use crate::bake::regions::{FrozenCache, LightmapRole, MIN_PROXY_RESOLUTION};
use crate::bake::settings::BakeSettings;
use crate::bake::tessellation::{IndexRange, Tessellator};
use crate::error::{BakeError, Result};
use crate::gpu::interface::{BundleVertex, GlossyReceiver, LightmapInfo, TexelSample};
use crate::gpu::shared;
use crate::scene::{Material, MeshInstance, Reflectance, Scene};

pub const SAMPLES_PER_TEXEL: usize = shared::SAMPLES_PER_TEXEL as usize;
const SUBSAMPLES: usize = 4;

/// How lightmap resolutions are chosen.
#[derive(Debug, Clone)]
pub struct LayoutSettings {
    pub texels_per_meter: f32,
    pub min_resolution: u32,
    pub max_resolution: u32,
    /// Every lightmap at this size, ignoring the density.
    pub fixed_resolution: Option<u32>,
}

impl Default for LayoutSettings {
    fn default() -> Self {
        LayoutSettings { texels_per_meter: 32.0, min_resolution: 16, max_resolution: 1024, fixed_resolution: None }
    }
}

/// One lightmap of the layout.
#[derive(Debug, Clone)]
pub struct Lightmap {
    /// Index into `Scene::instances`.
    pub instance: usize,
    pub width: u32,
    pub height: u32,
    /// First radiance-cache entry of its texel grid (row-major, row 0 at v = 0).
    pub cache_offset: u32,
    /// Area of its triangles in UV space (fraction of the unit square).
    pub uv_area: f32,
    pub world_area: f32,
    /// Baked and written, a proxy, or frozen ([`crate::bake::regions`]).
    pub role: LightmapRole,
}

/// How a split bake lays out the instances ([`crate::bake::regions`]).
#[derive(Debug, Clone, Copy)]
pub struct LayoutSplit<'a> {
    /// Per scene instance.
    pub roles: &'a [LightmapRole],
    pub proxy_scale: f32,
    pub frozen: Option<&'a FrozenCache>,
}

/// A proxy's side for a lightmap side of `side`.
fn proxy_side(side: u32, scale: f32) -> u32 {
    ((side as f32 * scale).ceil() as u32).max(MIN_PROXY_RESOLUTION).min(side)
}

/// What a receiver is: a lightmap texel or a vertex of a mesh without one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReceiverKind {
    Texel { lightmap: u32, x: u32, y: u32 },
    Vertex { instance: u32, vertex: u32 },
}

/// Everything the bake computes irradiance for, one entry per receiver.
#[derive(Debug, Clone, Default)]
pub struct Receivers {
    /// `SAMPLES_PER_TEXEL` consecutive samples per receiver.
    pub samples: Vec<TexelSample>,
    pub kinds: Vec<ReceiverKind>,
    /// The radiance-cache entry the receiver's outgoing radiance goes to.
    pub cache_index: Vec<u32>,
    /// Footprint-averaged diffuse albedo and emitted radiance.
    pub albedo: Vec<Vec3>,
    pub emission: Vec<Vec3>,
    /// The part of `emission` the direction bundles carry: all of it but
    /// that of emitters sampled as lights ([`crate::bake::emitters`]).
    pub bundled_emission: Vec<Vec3>,
    /// Fraction of the texel's square inside its triangles (1 for vertices).
    pub coverage: Vec<f32>,
    /// World area of the surface a texel's covered subsamples stand for,
    /// from each one's triangle (0 for vertices, and for a texel that no
    /// subsample covers).
    pub world_area: Vec<f32>,
    /// Every footprint sample lies inside other geometry, too deep to move
    /// out ([`crate::bake::buried_samples`]): the texel is never seen.
    pub buried: Vec<bool>,
    /// Footprint-averaged specular lobe (F0, perceptual roughness), and
    /// whether its material is glossy ([`crate::bake::glossy`]).
    pub specular: Vec<Specular>,
}

/// A receiver's specular lobe.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Specular {
    pub f0: Vec3,
    pub roughness: f32,
    pub glossy_material: bool,
}

impl Specular {
    fn of(material: &Material, reflectance: Reflectance) -> Self {
        Specular {
            f0: reflectance.f0,
            roughness: reflectance.roughness,
            glossy_material: crate::bake::glossy::material_is_glossy(material),
        }
    }
}

impl Receivers {
    pub fn len(&self) -> usize {
        self.kinds.len()
    }

    pub fn is_empty(&self) -> bool {
        self.kinds.is_empty()
    }

    /// `other`'s receivers after this one's.
    fn append(&mut self, other: Receivers) {
        // Destructured, so that a field added to the struct must be added here.
        let Receivers {
            mut samples,
            mut kinds,
            mut cache_index,
            mut albedo,
            mut emission,
            mut bundled_emission,
            mut coverage,
            mut world_area,
            mut buried,
            mut specular,
        } = other;
        self.samples.append(&mut samples);
        self.kinds.append(&mut kinds);
        self.cache_index.append(&mut cache_index);
        self.albedo.append(&mut albedo);
        self.emission.append(&mut emission);
        self.bundled_emission.append(&mut bundled_emission);
        self.coverage.append(&mut coverage);
        self.world_area.append(&mut world_area);
        self.buried.append(&mut buried);
        self.specular.append(&mut specular);
    }

    fn push(
        &mut self,
        kind: ReceiverKind,
        cache_index: u32,
        samples: &[TexelSample],
        surface: ReceiverSurface,
        (coverage, world_area): (f32, f32),
    ) {
        for k in 0..SAMPLES_PER_TEXEL {
            self.samples.push(samples[k % samples.len()]);
        }
        self.kinds.push(kind);
        self.cache_index.push(cache_index);
        self.albedo.push(surface.albedo);
        self.emission.push(surface.emission.all);
        self.bundled_emission.push(surface.emission.bundled);
        self.specular.push(surface.specular);
        self.coverage.push(coverage);
        self.world_area.push(world_area);
        self.buried.push(false);
    }
}

/// The output of the texel stage.
#[derive(Debug, Clone)]
pub struct TexelData {
    pub lightmaps: Vec<Lightmap>,
    pub receivers: Receivers,
    /// Entries of the radiance cache: every lightmap grid, then vertices.
    pub cache_len: u32,
    pub vertices: Vec<BundleVertex>,
    /// Untessellated triangles first, then from `tessellated_indices_start`
    /// on those the tessellation stages draw.
    pub indices: Vec<u32>,
    pub tessellated_indices_start: usize,
    /// The draws of the tessellated triangles (see
    /// [`crate::bake::tessellation::MAX_GENERATED_TRIANGLES_PER_DRAW`]).
    pub tessellated_draws: Vec<IndexRange>,
    pub tessellator: Tessellator,
    pub cut_outs: CutOuts,
    /// Every receiver's lobe for the transfer atlas, when anything
    /// reflects through it, and whether diffuse reflection does too (the
    /// atlas check): set by [`crate::bake::glossy::route_through_atlas`].
    pub glossy_lobes: Option<Vec<GlossyReceiver>>,
    pub diffuse_through_atlas: bool,
    /// Per receiver sample, the directions over it toward which a light
    /// pass takes no lit neighbour met first (`glsl/shared.glsl`,
    /// `OVERHANG_RINGS`): set by
    /// [`crate::bake::edge_clearance::measure_edge_clearance`] (only the
    /// bundles measure it; the texel-major tracer leaves it empty).
    pub overhangs: Vec<u32>,
    /// The box around the scene, tessellated surfaces included, and its
    /// bounding sphere.
    pub bounds: (Vec3, Vec3),
    pub center: Vec3,
    pub radius: f32,
    /// A split layout's box around its fine receivers (the region's
    /// texels and those near it; see [`crate::bake::far_rays`]).
    pub fine_bounds: Option<(Vec3, Vec3)>,
}

impl TexelData {
    pub fn lightmap_infos(&self) -> Vec<LightmapInfo> {
        self.lightmaps
            .iter()
            .map(|l| LightmapInfo { cache_offset: l.cache_offset, width: l.width, height: l.height, padding: 0 })
            .collect()
    }
}

/// A texel's side in metres for each lightmap (0 for one without area).
pub fn texel_sizes(texels: &TexelData) -> Vec<f32> {
    texels
        .lightmaps
        .iter()
        .map(|l| {
            if l.uv_area > 0.0 && l.world_area > 0.0 {
                (l.world_area / l.uv_area).sqrt() / l.width.max(l.height) as f32
            } else {
                0.0
            }
        })
        .collect()
}

fn triangle_uv_area(uv: &[Vec2], t: [u32; 3]) -> f32 {
    let q = t.map(|i| uv[i as usize]);
    0.5 * (q[1] - q[0]).perp_dot(q[2] - q[0]).abs()
}

/// The lightmap side length for an instance.
fn resolution(settings: &LayoutSettings, world_area: f32, uv_area: f32) -> u32 {
    if let Some(fixed) = settings.fixed_resolution {
        return fixed;
    }
    let side = if uv_area > 0.0 { (world_area / uv_area).sqrt() * settings.texels_per_meter } else { 0.0 };
    (side.ceil() as u32).clamp(settings.min_resolution, settings.max_resolution)
}

/// An instance's lightmap at full resolution, before it is laid out.
#[derive(Debug, Clone, Copy)]
struct LightmapExtent {
    size: [u32; 2],
    uv_area: f32,
    world_area: f32,
}

/// The lightmap of `instance` at full resolution, or `None` without the
/// lightmap UV set.
fn lightmap_extent(instance: &MeshInstance, settings: &LayoutSettings) -> Option<LightmapExtent> {
    let uv = instance.lightmap_uv.as_ref()?;
    let uv_area: f32 = instance.triangles.iter().map(|&t| triangle_uv_area(uv, t)).sum();
    let world_area = instance.world_area();
    let side = resolution(settings, world_area, uv_area);
    Some(LightmapExtent { size: instance.lightmap_size.unwrap_or([side, side]), uv_area, world_area })
}

/// Each instance's lightmap size at full resolution, without laying it out
/// (`None` for instances without the lightmap UV set).
pub fn lightmap_sizes(scene: &Scene, settings: &LayoutSettings) -> Vec<Option<[u32; 2]>> {
    scene.instances.iter().map(|instance| Some(lightmap_extent(instance, settings)?.size)).collect()
}

/// What a receiver's surface does with light, footprint-averaged.
#[derive(Debug, Clone, Copy)]
struct ReceiverSurface {
    albedo: Vec3,
    emission: Emission,
    specular: Specular,
}

/// Emitted radiance: all of it, and the part the direction bundles carry.
#[derive(Debug, Clone, Copy)]
struct Emission {
    all: Vec3,
    bundled: Vec3,
}

/// The attributes of a surface point, from barycentric coordinates.
struct SurfacePoint {
    sample: TexelSample,
    albedo: Vec3,
    emission: Emission,
    /// An alpha-tested surface's hole: no surface there.
    cut_away: bool,
    specular: Specular,
}

/// The instance being laid out and which of its emission is sampled.
struct Surface<'a> {
    scene: &'a Scene,
    instance: &'a MeshInstance,
    index: usize,
    emitters: &'a EmitterSelection,
    tessellator: &'a Tessellator,
    cut_outs: &'a CutOuts,
    facets: &'a FacetRings,
}

/// The own-surface rise of a tessellated patch's samples: their concavity
/// is measured over the patch at up to four steps, not extrapolated from
/// a ring of facets, and is not capped.
const UNCAPPED_RISE: f32 = 1e30;

fn surface_point(surface: &Surface<'_>, triangle: usize, b: [f32; 3]) -> SurfacePoint {
    let (scene, instance) = (surface.scene, surface.instance);
    let t = instance.triangles[triangle];
    let corners = t.map(|i| i as usize);
    let p = corners.map(|i| instance.positions[i]);
    let position = p[0] * b[0] + p[1] * b[1] + p[2] * b[2];
    let face = (p[1] - p[0]).cross(p[2] - p[0]);
    let interpolated = corners.iter().zip(b).map(|(&i, w)| instance.normals[i] * w).sum::<Vec3>();
    let mut geometric = face.try_normalize().or_else(|| interpolated.try_normalize()).unwrap_or(Vec3::Y);
    // A shading normal on the wrong side of its face would put the cosine
    // lobe under the surface: fall back to the face normal there.
    let mut shading = interpolated.try_normalize().filter(|n| n.dot(geometric) > 0.0).unwrap_or(geometric);
    // On a tessellated surface the receiver is the surface's own point,
    // with the surface's normal for both.
    let (position, concavity, rise) = match surface.tessellator.surface_point(scene, surface.index, triangle, b) {
        Some((point, curvature)) => {
            (geometric, shading) = (point.normal, point.normal);
            (point.position, curvature, UNCAPPED_RISE)
        }
        None => {
            let (concavity, rise) = surface.facets.concavity(triangle, position);
            (position, concavity, rise)
        }
    };
    let texcoords: Vec<Vec2> =
        instance.texcoords.iter().map(|set| corners.iter().zip(b).map(|(&i, w)| set[i] * w).sum()).collect();
    let color: Vec4 = corners.iter().zip(b).map(|(&i, w)| instance.colors[i] * w).sum();
    let material_index = instance.triangle_materials[triangle];
    let material = &scene.materials[material_index as usize];
    let emission = material.emission(&texcoords);
    let sampled = surface.emitters.is_sampled(surface.index, material_index, triangle);
    let reflectance = material.reflectance(&texcoords, color);
    let mut sample = TexelSample {
        position: position.extend(0.0).to_array(),
        shading_normal: shading.extend(0.0).to_array(),
        geometric_normal: geometric.extend(concavity).to_array(),
        edge: [0.0; 4],
    };
    sample.set_ray_class(shared::RAY_CLASS_FINE);
    sample.set_own_surface_rise(rise);
    SurfacePoint {
        sample,
        albedo: reflectance.albedo,
        emission: Emission { all: emission, bundled: if sampled { Vec3::ZERO } else { emission } },
        cut_away: surface.cut_outs.is_triangle_point_cut_away(scene, surface.index, triangle, b),
        specular: Specular::of(material, reflectance),
    }
}

/// Barycentric coordinates of `q` in the 2D triangle `p`, given twice its
/// signed area.
fn barycentric(p: [Vec2; 3], double_area: f32, q: Vec2) -> [f32; 3] {
    let b0 = (p[1] - q).perp_dot(p[2] - q) / double_area;
    let b1 = (p[2] - q).perp_dot(p[0] - q) / double_area;
    [b0, b1, 1.0 - b0 - b1]
}

fn closest_on_segment(a: Vec2, b: Vec2, q: Vec2) -> Vec2 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((q - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    a + ab * t
}

/// The point of the 2D triangle nearest to `q`.
fn closest_on_triangle(p: [Vec2; 3], double_area: f32, q: Vec2) -> Vec2 {
    if barycentric(p, double_area, q).iter().all(|&b| b >= 0.0) {
        return q;
    }
    [(p[0], p[1]), (p[1], p[2]), (p[2], p[0])]
        .into_iter()
        .map(|(a, b)| closest_on_segment(a, b, q))
        .min_by(|x, y| x.distance_squared(q).total_cmp(&y.distance_squared(q)))
        .unwrap_or(q)
}

/// How far a texel's nearest-point sample lies inside its triangle, in
/// texels: on the edge itself, where a chart ends at a wall, the sample
/// lies on the wall's plane, the edge clearance's rays along the plane
/// start in it and meet nothing, and half the sample's light passes
/// started behind the wall (a floor's texels at a wall's foot read 0.37 to
/// 0.75 of the lit E under a sun in front of the wall).
const FALLBACK_INSET: f32 = 0.01;

/// `edge_point`, on the boundary of the 2D triangle `p`, moved
/// [`FALLBACK_INSET`] toward its centroid (at most half way).
fn inside_the_edge(p: [Vec2; 3], edge_point: Vec2) -> Vec2 {
    let to_centroid = (p[0] + p[1] + p[2]) / 3.0 - edge_point;
    let length = to_centroid.length();
    if length <= 0.0 {
        return edge_point;
    }
    edge_point + to_centroid * (FALLBACK_INSET / length).min(0.5)
}

/// Footprint accumulation for one texel.
#[derive(Default)]
struct TexelFootprint {
    covered: u16,
    /// World area of the covered subsamples.
    world_area: f32,
    /// The surface at each quadrant's centre, where a triangle covers it.
    centres: [Option<TexelSample>; SAMPLES_PER_TEXEL],
    /// Otherwise the first covered subsample of the quadrant.
    quadrants: [Option<TexelSample>; SAMPLES_PER_TEXEL],
    albedo_sum: Vec3,
    emission_sum: Vec3,
    bundled_emission_sum: Vec3,
    f0_sum: Vec3,
    roughness_sum: f32,
    glossy_material: bool,
    fallback: Option<SurfacePoint>,
}

fn rasterize_lightmap(surface: &Surface<'_>, uv: &[Vec2], width: u32, height: u32) -> Vec<TexelFootprint> {
    let mut grid: Vec<TexelFootprint> = (0..width * height).map(|_| TexelFootprint::default()).collect();
    let size = Vec2::new(width as f32, height as f32);
    for (triangle, t) in surface.instance.triangles.iter().enumerate() {
        let p = t.map(|i| uv[i as usize] * size);
        let double_area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
        if double_area.abs() < 1e-12 {
            continue;
        }
        let world = t.map(|i| surface.instance.positions[i as usize]);
        let subsample_area = 0.5 * (world[1] - world[0]).cross(world[2] - world[0]).length()
            / (0.5 * double_area.abs())
            / (SUBSAMPLES * SUBSAMPLES) as f32;
        let min = p[0].min(p[1]).min(p[2]).floor().max(Vec2::ZERO);
        let max = p[0].max(p[1]).max(p[2]).ceil().min(size);
        for y in min.y as u32..max.y as u32 {
            for x in min.x as u32..max.x as u32 {
                let footprint = &mut grid[(y * width + x) as usize];
                let mut hit_here = false;
                for (quadrant, centre) in footprint.centres.iter_mut().enumerate() {
                    let q = Vec2::new(
                        x as f32 + 0.25 + 0.5 * (quadrant % 2) as f32,
                        y as f32 + 0.25 + 0.5 * (quadrant / 2) as f32,
                    );
                    let b = barycentric(p, double_area, q);
                    if centre.is_none() && b.iter().all(|&w| w >= 0.0) {
                        let point = surface_point(surface, triangle, b);
                        *centre = (!point.cut_away).then_some(point.sample);
                    }
                }
                for j in 0..SUBSAMPLES {
                    for i in 0..SUBSAMPLES {
                        let bit = 1u16 << (j * SUBSAMPLES + i);
                        if footprint.covered & bit != 0 {
                            continue;
                        }
                        let q = Vec2::new(
                            x as f32 + (i as f32 + 0.5) / SUBSAMPLES as f32,
                            y as f32 + (j as f32 + 0.5) / SUBSAMPLES as f32,
                        );
                        let b = barycentric(p, double_area, q);
                        if b.iter().any(|&w| w < 0.0) {
                            continue;
                        }
                        let point = surface_point(surface, triangle, b);
                        if point.cut_away {
                            continue;
                        }
                        footprint.covered |= bit;
                        footprint.world_area += subsample_area;
                        footprint.albedo_sum += point.albedo;
                        footprint.emission_sum += point.emission.all;
                        footprint.bundled_emission_sum += point.emission.bundled;
                        footprint.f0_sum += point.specular.f0;
                        footprint.roughness_sum += point.specular.roughness;
                        footprint.glossy_material |= point.specular.glossy_material;
                        let quadrant = (i * 2 / SUBSAMPLES) + 2 * (j * 2 / SUBSAMPLES);
                        footprint.quadrants[quadrant].get_or_insert(point.sample);
                        hit_here = true;
                    }
                }
                if !hit_here && footprint.covered == 0 && footprint.fallback.is_none() {
                    let centre = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                    let nearest = closest_on_triangle(p, double_area, centre);
                    let offset = (nearest - centre).abs();
                    if offset.x <= 0.5 && offset.y <= 0.5 {
                        let b = barycentric(p, double_area, inside_the_edge(p, nearest)).map(|w| w.clamp(0.0, 1.0));
                        let sum = b[0] + b[1] + b[2];
                        let point = surface_point(surface, triangle, b.map(|w| w / sum));
                        footprint.fallback = (!point.cut_away).then_some(point);
                    }
                }
            }
        }
    }
    grid
}

/// The most lightmap cells rasterized at once (about 3 GB of footprint
/// grids), where several lightmaps are rasterized in parallel.
const PARALLEL_LAYOUT_CELLS: u64 = 4 << 20;

/// The side of the square blocks receivers are listed in.
const RECEIVER_BLOCK: u32 = 8;

/// Where lightmap cell `cell` of a lightmap `width` wide comes in the
/// receivers: by blocks of `RECEIVER_BLOCK`² texels, row by row within
/// each. A gather workgroup (64 receivers) is then a square of its chart
/// rather than a run along one row, and its box, by which the gather lists
/// the workgroups of a tile, cube face or glossy lobe, as small as its
/// texels allow.
fn block_order(cell: u32, width: u32) -> (u32, u32, u32, u32) {
    let (x, y) = (cell % width, cell / width);
    (y / RECEIVER_BLOCK, x / RECEIVER_BLOCK, y % RECEIVER_BLOCK, x % RECEIVER_BLOCK)
}

/// Bake stage "rasterize texels": lays out the lightmaps and lists every
/// receiver with its footprint samples and material, and builds the bundle
/// geometry.
pub fn rasterize_texels(scene: &Scene, settings: &LayoutSettings, emitters: &EmitterSelection) -> TexelData {
    let roles = vec![LightmapRole::Baked; scene.instances.len()];
    rasterize_split(scene, settings, emitters, LayoutSplit { roles: &roles, proxy_scale: 1.0, frozen: None })
}

/// The receivers of one lightmap's covered texels, in [`block_order`].
fn lightmap_receivers(surface: &Surface<'_>, uv: &[Vec2], lightmap_index: u32, lightmap: &Lightmap) -> Receivers {
    let (width, height) = (lightmap.width, lightmap.height);
    let mut receivers = Receivers::default();
    let grid = rasterize_lightmap(surface, uv, width, height);
    // The cells sorted, not the footprints: a footprint is 724 bytes.
    let mut order: Vec<u32> = (0..width * height).collect();
    order.sort_by_key(|&cell| block_order(cell, width));
    for cell in order {
        let cell = cell as usize;
        let footprint = &grid[cell];
        let kind = ReceiverKind::Texel { lightmap: lightmap_index, x: cell as u32 % width, y: cell as u32 / width };
        let cache_index = lightmap.cache_offset + cell as u32;
        let count = footprint.covered.count_ones();
        if count > 0 {
            // Quadrant centres keep samples a quarter texel from chart
            // edges, where bundle rays are least likely to clip
            // neighbouring geometry.
            let samples: Vec<TexelSample> = footprint
                .centres
                .iter()
                .zip(&footprint.quadrants)
                .filter_map(|(centre, first)| centre.or(*first))
                .collect();
            let n = count as f32;
            let coverage = n / (SUBSAMPLES * SUBSAMPLES) as f32;
            let surface = ReceiverSurface {
                albedo: footprint.albedo_sum / n,
                emission: Emission { all: footprint.emission_sum / n, bundled: footprint.bundled_emission_sum / n },
                specular: Specular {
                    f0: footprint.f0_sum / n,
                    roughness: footprint.roughness_sum / n,
                    glossy_material: footprint.glossy_material,
                },
            };
            receivers.push(kind, cache_index, &samples, surface, (coverage, footprint.world_area));
        } else if let Some(point) = &footprint.fallback {
            let surface = ReceiverSurface { albedo: point.albedo, emission: point.emission, specular: point.specular };
            receivers.push(kind, cache_index, &[point.sample], surface, (0.0, 0.0));
        }
    }
    receivers
}

/// [`rasterize_texels`] for a split bake: proxies and frozen lightmaps at
/// `split.proxy_scale` per side, and frozen receivers emitting their
/// previous light (`ρ/π·E`) with nothing more to reflect.
pub fn rasterize_split(
    scene: &Scene,
    settings: &LayoutSettings,
    emitters: &EmitterSelection,
    split: LayoutSplit<'_>,
) -> TexelData {
    let tessellator = Tessellator::new(scene);
    let cut_outs = CutOuts::new(scene);
    let mut lightmaps = Vec::new();
    let mut cache_len = 0u32;
    for (index, instance) in scene.instances.iter().enumerate() {
        let Some(LightmapExtent { size: [mut width, mut height], uv_area, world_area }) =
            lightmap_extent(instance, settings)
        else {
            continue;
        };
        let role = split.roles[index];
        if matches!(role, LightmapRole::Proxy | LightmapRole::Frozen) {
            (width, height) = (proxy_side(width, split.proxy_scale), proxy_side(height, split.proxy_scale));
        }
        lightmaps.push(Lightmap { instance: index, width, height, cache_offset: cache_len, uv_area, world_area, role });
        cache_len += width * height;
    }
    // Each lightmap's texels are independent of the others': rasterized in
    // parallel, then listed in the lightmaps' order, so the receivers are
    // the same whatever the thread count. A lightmap's footprint grid is
    // 724 bytes a cell while it is rasterized, so the lightmaps go
    // in runs of at most PARALLEL_LAYOUT_CELLS cells (or one lightmap),
    // not all at once: many threads must not hold many grids.
    let rasterize = |lightmap_index: usize| {
        let lightmap = &lightmaps[lightmap_index];
        let instance = &scene.instances[lightmap.instance];
        let facets = FacetRings::new(instance);
        let surface = Surface {
            scene,
            instance,
            index: lightmap.instance,
            emitters,
            tessellator: &tessellator,
            cut_outs: &cut_outs,
            facets: &facets,
        };
        let uv = instance.lightmap_uv.as_deref().expect("a lightmap's instance has lightmap UVs");
        lightmap_receivers(&surface, uv, lightmap_index as u32, lightmap)
    };
    let mut receivers = Receivers::default();
    let mut first = 0;
    while first < lightmaps.len() {
        let mut end = first + 1;
        let mut cells = lightmaps[first].width as u64 * lightmaps[first].height as u64;
        while end < lightmaps.len() {
            let next = lightmaps[end].width as u64 * lightmaps[end].height as u64;
            if cells + next > PARALLEL_LAYOUT_CELLS {
                break;
            }
            cells += next;
            end += 1;
        }
        let run: Vec<Receivers> = {
            use rayon::prelude::*;
            (first..end).into_par_iter().map(rasterize).collect()
        };
        for part in run {
            receivers.append(part);
        }
        first = end;
    }
    if let Some(frozen) = split.frozen {
        freeze(&mut receivers, &lightmaps, frozen);
    }
    let vertices =
        bundle_vertices(scene, &lightmaps, emitters, &tessellator, &cut_outs, &mut receivers, &mut cache_len);
    let fine_bounds = crate::bake::far_rays::classify(&mut receivers, &lightmaps);
    let indices = tessellator.scene_indices(scene);
    let bounds = tessellator.bounds(scene);
    let (center, radius) = bounding_sphere(bounds.0, bounds.1);
    TexelData {
        lightmaps,
        receivers,
        cache_len,
        vertices,
        indices: indices.indices,
        tessellated_indices_start: indices.tessellated_start,
        tessellated_draws: indices.tessellated_draws,
        tessellator,
        cut_outs,
        glossy_lobes: None,
        diffuse_through_atlas: false,
        overhangs: Vec::new(),
        bounds,
        center,
        radius,
        fine_bounds,
    }
}

/// Frozen receivers emit what they reflected in the previous bake, whose
/// irradiance holds every bounce, and reflect nothing more.
fn freeze(receivers: &mut Receivers, lightmaps: &[Lightmap], frozen: &FrozenCache) {
    for r in 0..receivers.len() {
        let ReceiverKind::Texel { lightmap, x, y } = receivers.kinds[r] else {
            continue;
        };
        let lightmap = &lightmaps[lightmap as usize];
        let Some(previous) = frozen.lightmaps.get(&lightmap.instance).filter(|_| lightmap.role == LightmapRole::Frozen)
        else {
            continue;
        };
        let irradiance = previous.box_filtered(x, y, lightmap.width, lightmap.height);
        receivers.bundled_emission[r] += receivers.albedo[r] * irradiance / std::f32::consts::PI;
        receivers.albedo[r] = Vec3::ZERO;
        receivers.specular[r] = Specular::default();
    }
}

/// The bundle vertices: every instance's vertices in world space, each
/// tagged with where its radiance comes from. Instances without a
/// lightmap get one radiance-cache entry per vertex, from `cache_len` on,
/// and their vertices become receivers.
fn bundle_vertices(
    scene: &Scene,
    lightmaps: &[Lightmap],
    emitters: &EmitterSelection,
    tessellator: &Tessellator,
    cut_outs: &CutOuts,
    receivers: &mut Receivers,
    cache_len: &mut u32,
) -> Vec<BundleVertex> {
    let mut vertices = Vec::new();
    let lightmap_of = |instance: usize| lightmaps.iter().position(|l: &Lightmap| l.instance == instance);
    for (index, instance) in scene.instances.iter().enumerate() {
        let mut vertex_triangle = vec![None; instance.positions.len()];
        for (triangle, t) in instance.triangles.iter().enumerate() {
            for &v in t {
                vertex_triangle[v as usize].get_or_insert(triangle);
            }
        }
        let lightmap = lightmap_of(index);
        for (v, position) in instance.positions.iter().enumerate() {
            let material_index = vertex_triangle[v].map(|t| instance.triangle_materials[t]);
            let material = material_index.map(|m| &scene.materials[m as usize]);
            let mut flags = if material.is_some_and(|m| m.double_sided) { shared::VERTEX_FLAG_TWO_SIDED } else { 0 };
            if material.is_some_and(crate::bake::glossy::material_is_glossy) {
                flags |= shared::VERTEX_FLAG_GLOSSY;
            }
            let (radiance_source, lightmap_uv) = match (lightmap, &instance.lightmap_uv) {
                (Some(l), Some(uv)) => (l as u32, uv[v].to_array()),
                _ => {
                    flags |= shared::VERTEX_FLAG_PER_VERTEX_RADIANCE;
                    let entry = *cache_len;
                    *cache_len += 1;
                    let texcoords: Vec<Vec2> = instance.texcoords.iter().map(|set| set[v]).collect();
                    let (albedo, emission, specular) =
                        material.map_or((Vec3::ZERO, Vec3::ZERO, Specular::default()), |m| {
                            let reflectance = m.reflectance(&texcoords, instance.colors[v]);
                            (reflectance.albedo, m.emission(&texcoords), Specular::of(m, reflectance))
                        });
                    let mut normal = instance.normals[v].try_normalize().unwrap_or(Vec3::Y);
                    let mut position = *position;
                    if let Some(triangle) = vertex_triangle[v] {
                        let corner = instance.triangles[triangle].iter().position(|&c| c as usize == v);
                        let b = [0, 1, 2].map(|k| if Some(k) == corner { 1.0 } else { 0.0 });
                        if let Some((point, _)) = tessellator.surface_point(scene, index, triangle, b) {
                            (position, normal) = (point.position, point.normal);
                        }
                    }
                    let mut sample = TexelSample {
                        position: position.extend(0.0).to_array(),
                        shading_normal: normal.extend(0.0).to_array(),
                        geometric_normal: normal.extend(0.0).to_array(),
                        edge: [0.0; 4],
                    };
                    sample.set_ray_class(shared::RAY_CLASS_FINE);
                    let kind = ReceiverKind::Vertex { instance: index as u32, vertex: v as u32 };
                    let sampled = vertex_triangle[v]
                        .is_some_and(|t| emitters.is_sampled(index, instance.triangle_materials[t], t));
                    let bundled = if sampled { Vec3::ZERO } else { emission };
                    let surface = ReceiverSurface { albedo, emission: Emission { all: emission, bundled }, specular };
                    receivers.push(kind, entry, &[sample], surface, (1.0, 0.0));
                    (entry, [0.0, 0.0])
                }
            };
            vertices.push(BundleVertex {
                position: position.to_array(),
                radiance_source,
                lightmap_uv,
                flags,
                tessellation: vertex_triangle[v]
                    .map_or(shared::NO_TESSELLATION, |t| tessellator.triangle_params(index, t)),
                normal: tessellator.packed_normal(index, v),
                cut_out: material_index.map_or(shared::NO_CUT_OUT, |m| cut_outs.of_material(m)),
                displacement_uv: tessellator.displacement_uv(index, v).to_array(),
                material_uv: cut_outs.material_uv(index, v).to_array(),
                padding0: 0,
                padding1: 0,
            });
        }
    }
    vertices
}

/// The texel stage of a bake: the layout and receivers of
/// [`rasterize_texels`], with the bounding sphere grown to hold the
/// irradiance volume's probes; refuses a scene with nothing to bake.
pub fn layout_receivers(scene: &Scene, settings: &BakeSettings, emitters: &EmitterSelection) -> Result<TexelData> {
    let frozen = settings.frozen.as_deref();
    let roles = crate::bake::regions::roles(scene, settings.region.as_ref(), frozen)?;
    let split = LayoutSplit { roles: &roles, proxy_scale: settings.proxy_scale, frozen };
    let mut texels = rasterize_split(scene, &settings.layout, emitters, split);
    if let Some(grid) = &settings.volume {
        let (lo, hi) = texels.bounds;
        (texels.center, texels.radius) = bounding_sphere(lo.min(Vec3::from(grid.min)), hi.max(Vec3::from(grid.max)));
    }
    if texels.lightmaps.is_empty() && settings.volume.is_none() {
        return Err(nothing_to_bake(scene));
    }
    Ok(texels)
}

/// The error for a scene none of whose meshes has the lightmap UV set.
pub fn nothing_to_bake(scene: &Scene) -> BakeError {
    BakeError::InvalidScene {
        path: scene.path.clone(),
        problem: "no mesh has the lightmap UV set, so there is nothing to bake (see --uv-set, or --generate-uvs)"
            .into(),
    }
}

/// The sphere that the bundles cover for the box `[min, max]`; a margin
/// keeps every point strictly inside the depth range.
pub fn bounding_sphere(min: Vec3, max: Vec3) -> (Vec3, f32) {
    if min.cmpgt(max).any() {
        return (Vec3::ZERO, 1.0);
    }
    ((min + max) * 0.5, ((max - min).length() * 0.5).max(1e-3) * 1.01)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, Scene};

    /// A 1 m × 8 m strip whose UV chart is 0.2 texels wide and 8 texels
    /// long in a 16² lightmap: narrower than the subsample spacing.
    fn sliver_scene() -> Scene {
        let positions =
            vec![Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 0.0, -8.0), Vec3::new(0.0, 0.0, -8.0)];
        let (u0, u1) = (3.40 / 16.0, 3.60 / 16.0);
        let uv = vec![Vec2::new(u0, 0.25), Vec2::new(u1, 0.25), Vec2::new(u1, 0.75), Vec2::new(u0, 0.75)];
        let instance = MeshInstance {
            node_name: "sliver".into(),
            node_index: 0,
            mesh_name: "sliver".into(),
            mesh_index: 0,
            normals: vec![Vec3::Y; 4],
            texcoords: vec![uv.clone()],
            lightmap_uv: Some(uv),
            lightmap_size: None,
            colors: vec![Vec4::ONE; 4],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            triangle_materials: vec![0, 0],
            positions,
        };
        let material = Material::diffuse("grey", Vec3::splat(0.5));
        Scene {
            path: "sliver".into(),
            instances: vec![instance],
            materials: vec![material],
            cameras: vec![],
            lights: vec![],
            nodes: vec![],
            warnings: vec![],
        }
    }

    #[test]
    fn charts_thinner_than_a_texel_keep_their_texels() {
        let settings = LayoutSettings { fixed_resolution: Some(16), ..LayoutSettings::default() };
        let data = rasterize_texels(&sliver_scene(), &settings, &EmitterSelection::default());
        // The chart crosses column 3 only, rows 4..12, and no subsample
        // centre (x = 3.125, 3.375, 3.625, 3.875) falls inside 3.40..3.60:
        // only the nearest-point fallback can keep these texels.
        let rows: Vec<u32> = data
            .receivers
            .kinds
            .iter()
            .filter_map(|k| match *k {
                ReceiverKind::Texel { x: 3, y, .. } => Some(y),
                _ => None,
            })
            .collect();
        assert_eq!(rows, (4..12).collect::<Vec<_>>(), "every texel the sliver crosses is kept");
        for (r, kind) in data.receivers.kinds.iter().enumerate() {
            if let ReceiverKind::Texel { x, .. } = *kind {
                assert_eq!(x, 3, "no texel outside the chart");
                assert_eq!(data.receivers.coverage[r], 0.0, "no subsample is covered");
                let p = data.receivers.samples[r * SAMPLES_PER_TEXEL].position;
                assert!(p[0] >= 0.0 && p[0] <= 1.0, "samples lie on the strip");
                assert!((data.receivers.albedo[r] - Vec3::splat(0.5)).length() < 1e-6);
            }
        }
    }

    #[test]
    fn density_sizes_lightmaps_from_world_over_uv_area() {
        let settings =
            LayoutSettings { texels_per_meter: 10.0, min_resolution: 4, max_resolution: 4096, fixed_resolution: None };
        // 8 m² of surface in 0.2/16 × 0.5 of UV space.
        let uv_area = 0.2 / 16.0 * 0.5;
        assert_eq!(resolution(&settings, 8.0, uv_area), ((8.0f32 / uv_area).sqrt() * 10.0).ceil() as u32);
        assert_eq!(resolution(&LayoutSettings { max_resolution: 64, ..settings.clone() }, 8.0, uv_area), 64);
    }
}
