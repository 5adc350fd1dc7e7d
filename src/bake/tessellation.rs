//! Tessellation on the host: what the bundle pass's tessellation stages
//! read (a [`TessellationParams`] per tessellated material and the
//! displacement texels), and the line-for-line port of
//! `glsl/tessellation.glsl` that puts the receivers on the surface those
//! stages rasterize.
//!
//! The receivers of a tessellated triangle are its patch evaluated at their
//! barycentric coordinates: position and normal of the smooth (or
//! displaced) surface. The raster draws that surface as flat pieces whose
//! pattern inside a patch is the device's to choose, so a receiver may lie
//! a little below them where the surface is concave. Each triangle's
//! receivers are lifted along their normal by four times the largest depth
//! below the pieces that its surface reaches on a grid of its coarsest
//! level, so that the gather does not find its own surface ahead of it;
//! and each receiver carries its concave curvature, by which the gathers
//! lift bundle rays that start on its tangent plane beside it
//! (`concave_clearance` in `glsl/projection.glsl`).
//!
//! Vertex and index buffers keep the base mesh's size: the base vertices
//! carry their normal (octahedral, 4 bytes), displacement UV and material,
//! and the stages evaluate everything else.

use bytemuck::Zeroable as _;
use glam::{Vec2, Vec3};

use crate::bake::bilinear::sample_scalar;
use crate::gpu::interface::TessellationParams;
use crate::gpu::shared;
use crate::gpu::{DrawRange, GraphicsPipeline};
use crate::scene::tessellation::TessellationMode;
use crate::scene::{MeshInstance, Scene};

/// A patch: one base triangle's corners.
#[derive(Debug, Clone, Copy)]
pub struct PatchCorners {
    pub position: [Vec3; 3],
    pub normal: [Vec3; 3],
    pub lightmap_uv: [Vec2; 3],
    pub displacement_uv: [Vec2; 3],
}

/// What evaluating a patch gives at one barycentric point.
#[derive(Debug, Clone, Copy)]
pub struct PatchPoint {
    pub position: Vec3,
    pub normal: Vec3,
    pub lightmap_uv: Vec2,
    pub displacement: f32,
}

/// How sharply the surface around a receiver rises above its tangent
/// plane, 1/m (0 where it only falls away): the largest 2·rise/d² over
/// points d away along six directions, at one, two and four tessellation
/// steps. The gather lifts a ray that starts on the tangent plane s away
/// from the receiver by ½·κ·s², so that a concave surface does not shadow
/// itself between bundle rays. One-sided and at several reaches, because
/// a ray may start a few steps away where the surface bends the other
/// way: just past an inflection the receiver's own curvature is convex
/// while the surface behind it, across the inflection, rises over its
/// plane (a symmetric second difference cancels that cubic term).
fn concavity(c: &PatchCorners, t: &TessellationParams, map: &DisplacementTexels, b: Vec3, point: &PatchPoint) -> f32 {
    let (_, inner) = tessellation_levels(c, t);
    let step = 1.0 / inner.max(4.0);
    let (centre, normal) = (point.position, point.normal);
    let mut concavity = 0.0f32;
    for e in [Vec3::new(1.0, -1.0, 0.0), Vec3::new(0.0, 1.0, -1.0), Vec3::new(-1.0, 0.0, 1.0)] {
        for reach in [1.0, 2.0, 4.0, -1.0, -2.0, -4.0] {
            let offset = patch_position(c, t, map, b + e * (step * reach)) - centre;
            let rise = offset.dot(normal);
            let lateral = (offset - normal * rise).length_squared();
            if lateral > 0.0 {
                concavity = concavity.max(2.0 * rise / lateral);
            }
        }
    }
    concavity
}

/// A normal packed as octahedral snorm16 × 2, as `unpackSnorm2x16` reads it.
pub fn pack_octahedral_normal(n: Vec3) -> u32 {
    let n = n.try_normalize().unwrap_or(Vec3::Z);
    let mut p = Vec2::new(n.x, n.y) / (n.x.abs() + n.y.abs() + n.z.abs());
    if n.z < 0.0 {
        let sign = Vec2::new(if p.x >= 0.0 { 1.0 } else { -1.0 }, if p.y >= 0.0 { 1.0 } else { -1.0 });
        p = (Vec2::ONE - Vec2::new(p.y.abs(), p.x.abs())) * sign;
    }
    let snorm = |x: f32| ((x.clamp(-1.0, 1.0) * 32767.0).round() as i16) as u16 as u32;
    snorm(p.x) | (snorm(p.y) << 16)
}

/// `unpack_octahedral_normal` of `glsl/tessellation.glsl`.
pub fn unpack_octahedral_normal(packed: u32) -> Vec3 {
    let snorm = |bits: u32| (f32::from(bits as u16 as i16) / 32767.0).clamp(-1.0, 1.0);
    let (x, y) = (snorm(packed & 0xffff), snorm(packed >> 16));
    let mut n = Vec3::new(x, y, 1.0 - x.abs() - y.abs());
    let t = (-n.z).max(0.0);
    n.x += if n.x >= 0.0 { -t } else { t };
    n.y += if n.y >= 0.0 { -t } else { t };
    n.normalize()
}

/// The displacement texels of every tessellated material, back to back.
#[derive(Debug, Clone, Default)]
pub struct DisplacementTexels {
    pub texels: Vec<f32>,
}

impl DisplacementTexels {
    /// `tessellation_displacement_texel` of `glsl/displacement_texels.glsl`.
    fn sample(&self, t: &TessellationParams, uv: Vec2) -> f32 {
        sample_scalar(
            &self.texels,
            t.displacement_texture_offset,
            t.displacement_texture_width,
            t.displacement_texture_height,
            uv,
        )
    }
}

fn edge_level(a: Vec3, b: Vec3, t: &TessellationParams) -> f32 {
    ((a - b).length() / t.edge_length).ceil().clamp(1.0, t.max_level)
}

/// The outer levels (gl_TessLevelOuter: the edges from corner 0 to 1, 1
/// to 2 and 2 to 0) and the inner one.
pub fn tessellation_levels(c: &PatchCorners, t: &TessellationParams) -> ([f32; 3], f32) {
    let l01 = edge_level(c.position[0], c.position[1], t);
    let l12 = edge_level(c.position[1], c.position[2], t);
    let l20 = edge_level(c.position[2], c.position[0], t);
    ([l01, l12, l20], l01.max(l12.max(l20)))
}

fn pn_edge_point(c: &PatchCorners, i: usize, j: usize) -> Vec3 {
    let (pi, pj) = (c.position[i], c.position[j]);
    (2.0 * pi + pj - (pj - pi).dot(c.normal[i]) * c.normal[i]) / 3.0
}

fn pn_position(c: &PatchCorners, b: Vec3) -> Vec3 {
    let b210 = pn_edge_point(c, 0, 1);
    let b120 = pn_edge_point(c, 1, 0);
    let b021 = pn_edge_point(c, 1, 2);
    let b012 = pn_edge_point(c, 2, 1);
    let b102 = pn_edge_point(c, 2, 0);
    let b201 = pn_edge_point(c, 0, 2);
    let e = (b210 + b120 + b021 + b012 + b102 + b201) / 6.0;
    let v = (c.position[0] + c.position[1] + c.position[2]) / 3.0;
    let b111 = e + (e - v) * 0.5;
    let (u, w, s) = (b.x, b.y, b.z);
    c.position[0] * (u * u * u)
        + c.position[1] * (w * w * w)
        + c.position[2] * (s * s * s)
        + b210 * (3.0 * u * u * w)
        + b120 * (3.0 * u * w * w)
        + b201 * (3.0 * u * u * s)
        + b021 * (3.0 * w * w * s)
        + b102 * (3.0 * u * s * s)
        + b012 * (3.0 * w * s * s)
        + b111 * (6.0 * u * w * s)
}

fn pn_edge_normal(c: &PatchCorners, i: usize, j: usize) -> Vec3 {
    let edge = c.position[j] - c.position[i];
    let v = 2.0 * edge.dot(c.normal[i] + c.normal[j]) / edge.dot(edge).max(1e-30);
    (c.normal[i] + c.normal[j] - v * edge).normalize()
}

fn patch_base_normal(c: &PatchCorners, mode: u32, b: Vec3) -> Vec3 {
    if mode == shared::TESSELLATION_PN {
        let n = c.normal[0] * (b.x * b.x)
            + c.normal[1] * (b.y * b.y)
            + c.normal[2] * (b.z * b.z)
            + pn_edge_normal(c, 0, 1) * (b.x * b.y)
            + pn_edge_normal(c, 1, 2) * (b.y * b.z)
            + pn_edge_normal(c, 2, 0) * (b.z * b.x);
        return n.normalize();
    }
    (c.normal[0] * b.x + c.normal[1] * b.y + c.normal[2] * b.z).normalize()
}

fn patch_surface(c: &PatchCorners, t: &TessellationParams, b: Vec3) -> Vec3 {
    let flat_point = c.position[0] * b.x + c.position[1] * b.y + c.position[2] * b.z;
    if t.mode == shared::TESSELLATION_PN {
        return pn_position(c, b);
    }
    if t.mode == shared::TESSELLATION_PHONG {
        let mut phong = Vec3::ZERO;
        for i in 0..3 {
            let projected = flat_point - (flat_point - c.position[i]).dot(c.normal[i]) * c.normal[i];
            phong += projected * b[i];
        }
        return flat_point.lerp(phong, t.phong_alpha);
    }
    flat_point
}

fn patch_displacement(c: &PatchCorners, t: &TessellationParams, map: &DisplacementTexels, b: Vec3) -> f32 {
    let mut value = 1.0;
    if t.displacement_texture_offset != shared::NO_DISPLACEMENT_TEXTURE {
        let uv = c.displacement_uv[0] * b.x + c.displacement_uv[1] * b.y + c.displacement_uv[2] * b.z;
        value = map.sample(t, uv);
    }
    t.displacement_offset + t.displacement_factor * value
}

/// The tessellated surface's point: what the bundle pass rasterizes.
pub fn patch_position(c: &PatchCorners, t: &TessellationParams, map: &DisplacementTexels, b: Vec3) -> Vec3 {
    let p = patch_surface(c, t, b);
    let d = patch_displacement(c, t, map, b);
    if d == 0.0 {
        p
    } else {
        p + d * patch_base_normal(c, t.mode, b)
    }
}

/// The unit normal of the tessellated surface, on the base triangle's
/// front side.
pub fn patch_normal(c: &PatchCorners, t: &TessellationParams, map: &DisplacementTexels, b: Vec3) -> Vec3 {
    let centre = (c.position[0] + c.position[1] + c.position[2]) / 3.0;
    let mut r = *c;
    for p in &mut r.position {
        *p -= centre;
    }
    let h = 1.0 / 256.0;
    let (eu, ev) = (Vec3::new(h, 0.0, -h), Vec3::new(0.0, h, -h));
    let du = patch_position(&r, t, map, b + eu) - patch_position(&r, t, map, b - eu);
    let dv = patch_position(&r, t, map, b + ev) - patch_position(&r, t, map, b - ev);
    let mut n = du.cross(dv);
    let face = (r.position[1] - r.position[0]).cross(r.position[2] - r.position[0]);
    if n.dot(n) <= 0.0 {
        n = face;
    }
    (if n.dot(face) < 0.0 { -n } else { n }).normalize()
}

pub fn evaluate_patch(c: &PatchCorners, t: &TessellationParams, map: &DisplacementTexels, b: Vec3) -> PatchPoint {
    PatchPoint {
        position: patch_position(c, t, map, b),
        normal: patch_normal(c, t, map, b),
        lightmap_uv: c.lightmap_uv[0] * b.x + c.lightmap_uv[1] * b.y + c.lightmap_uv[2] * b.z,
        displacement: patch_displacement(c, t, map, b),
    }
}

/// The most triangles one draw of tessellated patches may generate.
/// Lavapipe (Mesa 22 to 24 at least) scrambles a draw whose tessellator
/// output passes about 2^16 triangles: patches beyond land at other
/// patches' places. Draws of at most this many are drawn right; on other
/// devices the split costs a few draw calls.
pub const MAX_GENERATED_TRIANGLES_PER_DRAW: u32 = 1 << 15;

/// A range of the index buffer that one draw covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IndexRange {
    pub first: u32,
    pub count: u32,
}

/// The tessellated triangles from index `start` on, whose tessellation
/// generates `generated[k]` triangles each, split into draws of at most
/// [`MAX_GENERATED_TRIANGLES_PER_DRAW`] generated triangles.
pub fn tessellated_draws(start: usize, generated: &[u32]) -> Vec<IndexRange> {
    let mut draws: Vec<IndexRange> = Vec::new();
    let mut in_draw = u32::MAX;
    for (k, &triangles) in generated.iter().enumerate() {
        match draws.last_mut() {
            Some(draw) if in_draw + triangles <= MAX_GENERATED_TRIANGLES_PER_DRAW => {
                draw.count += 3;
                in_draw += triangles;
            }
            _ => {
                draws.push(IndexRange { first: (start + 3 * k) as u32, count: 3 });
                in_draw = triangles;
            }
        }
    }
    draws
}

/// A scene's triangles as one index buffer over its instances' vertices
/// laid end to end: the untessellated ones first, then from
/// `tessellated_start` on those of tessellated materials, in `draws`.
#[derive(Debug, Clone)]
pub struct SceneIndices {
    pub indices: Vec<u32>,
    pub tessellated_start: usize,
    pub tessellated_draws: Vec<IndexRange>,
}

/// The draws of an index buffer laid out as [`SceneIndices`]: the
/// untessellated triangles with `plain`, then each tessellated draw with
/// `tessellated` (when something tessellates).
pub fn draw_ranges<'a>(
    tessellated_start: usize,
    tessellated_draws: &[IndexRange],
    plain: &'a GraphicsPipeline,
    tessellated: Option<&'a GraphicsPipeline>,
) -> Vec<DrawRange<'a>> {
    let mut ranges = vec![DrawRange { pipeline: plain, first_index: 0, index_count: tessellated_start as u32 }];
    if let Some(pipeline) = tessellated {
        ranges.extend(tessellated_draws.iter().map(|d| DrawRange {
            pipeline,
            first_index: d.first,
            index_count: d.count,
        }));
    }
    ranges
}

/// The regular barycentric grid of level `n`: (n + 1)(n + 2)/2 points.
fn grid(n: u32) -> impl Iterator<Item = Vec3> {
    (0..=n).flat_map(move |i| (0..=n - i).map(move |j| Vec3::new(i as f32, j as f32, (n - i - j) as f32) / n as f32))
}

/// The tessellation of one instance's base mesh.
#[derive(Debug, Clone, Default)]
struct InstancePatches {
    /// Per vertex: packed normal and displacement UV.
    normals: Vec<u32>,
    displacement_uv: Vec<Vec2>,
    /// Per triangle: its material's params, when it tessellates.
    params: Vec<Option<u32>>,
    /// Per triangle: how far its receivers are lifted (see the module doc).
    lift: Vec<f32>,
}

/// How the bake tessellates a scene.
#[derive(Debug, Clone, Default)]
pub struct Tessellator {
    /// One per tessellated material.
    pub params: Vec<TessellationParams>,
    /// The scene material each of `params` comes from.
    pub materials: Vec<u32>,
    pub displacement: DisplacementTexels,
    instances: Vec<InstancePatches>,
}

/// Levels, for the report.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct TessellationReport {
    /// Tessellated base triangles.
    pub triangles: usize,
    /// Their largest and mean inner level.
    pub max_level: f32,
    pub mean_level: f32,
    /// Triangles the device generates (about the inner level squared per
    /// base triangle).
    pub generated_triangles: u64,
    /// The materials tessellated: name and mode.
    pub materials: Vec<(String, String)>,
    /// Largest displacement magnitude, metres, and receiver lift.
    pub max_displacement: f32,
    pub max_lift: f32,
    /// The largest distance between the device's surface and this port's
    /// at the points "check tessellation" compared, metres.
    pub device_difference: Option<f32>,
}

impl Tessellator {
    pub fn new(scene: &Scene) -> Self {
        let mut tessellator = Tessellator::default();
        let mut material_params = vec![None; scene.materials.len()];
        for (m, material) in scene.materials.iter().enumerate() {
            let Some(tessellation) = &material.tessellation else {
                continue;
            };
            let (mode, phong_alpha) = match tessellation.mode {
                TessellationMode::Flat => (shared::TESSELLATION_FLAT, 0.0),
                TessellationMode::Pn => (shared::TESSELLATION_PN, 0.0),
                TessellationMode::Phong { alpha } => (shared::TESSELLATION_PHONG, alpha),
            };
            let mut params = TessellationParams {
                mode,
                phong_alpha,
                edge_length: tessellation.edge_length,
                max_level: tessellation.max_level as f32,
                displacement_texture_offset: shared::NO_DISPLACEMENT_TEXTURE,
                ..TessellationParams::zeroed()
            };
            if let Some(displacement) = &tessellation.displacement {
                params.displacement_factor = displacement.factor;
                params.displacement_offset = displacement.offset;
                if let Some(texture) = &displacement.texture {
                    params.displacement_texture_offset = tessellator.displacement.texels.len() as u32;
                    params.displacement_texture_width = texture.width;
                    params.displacement_texture_height = texture.height;
                    tessellator.displacement.texels.extend(texture.texels.iter().map(|t| t.x));
                }
            }
            material_params[m] = Some(tessellator.params.len() as u32);
            tessellator.params.push(params);
            tessellator.materials.push(m as u32);
        }
        tessellator.instances =
            scene.instances.iter().map(|i| tessellator.instance_patches(scene, i, &material_params)).collect();
        tessellator
    }

    fn instance_patches(
        &self,
        scene: &Scene,
        instance: &MeshInstance,
        material_params: &[Option<u32>],
    ) -> InstancePatches {
        let params: Vec<Option<u32>> =
            instance.triangle_materials.iter().map(|&m| material_params[m as usize]).collect();
        let mut patches = InstancePatches {
            normals: instance.normals.iter().map(|&n| pack_octahedral_normal(n)).collect(),
            displacement_uv: vec![Vec2::ZERO; instance.positions.len()],
            lift: vec![0.0; instance.triangles.len()],
            params,
        };
        // A vertex belongs to one primitive, so to one material: its
        // displacement UV is that material's texture's.
        for (triangle, t) in instance.triangles.iter().enumerate() {
            let material = &scene.materials[instance.triangle_materials[triangle] as usize];
            let texture =
                material.tessellation.as_ref().and_then(|t| t.displacement.as_ref()).and_then(|d| d.texture.as_ref());
            if let Some(texture) = texture {
                let set = instance.texcoords.get(texture.tex_coord as usize);
                for &v in t {
                    let uv = set.map_or(Vec2::ZERO, |s| s[v as usize]);
                    patches.displacement_uv[v as usize] = texture.uv_transform.transform_point2(uv);
                }
            }
        }
        for triangle in 0..instance.triangles.len() {
            if let Some(p) = patches.params[triangle] {
                let corners = corners_of(instance, &patches, triangle);
                patches.lift[triangle] = self.concave_depth(&corners, &self.params[p as usize]);
            }
        }
        patches
    }

    /// How far below the flat pieces of its tessellation a patch's surface
    /// reaches, times 4 (the device's ring pattern has longer pieces than
    /// the regular grid near edges of unequal levels), on the grid of its
    /// coarsest level (at most 16;
    /// beyond, scaled as the square of the spacing).
    fn concave_depth(&self, c: &PatchCorners, t: &TessellationParams) -> f32 {
        if !changes_surface(t) {
            return 0.0;
        }
        let (outer, inner) = tessellation_levels(c, t);
        let level = outer.iter().fold(inner, |a, &b| a.min(b)) as u32;
        let n = level.min(16);
        let point = |b: Vec3| patch_position(c, t, &self.displacement, b);
        let mut deepest = 0.0f32;
        for b in grid(n) {
            // The grid's upward triangle with corner b, and its centroid.
            let step = 1.0 / n as f32;
            let corners = [b, b + Vec3::new(-step, step, 0.0), b + Vec3::new(-step, 0.0, step)];
            if corners.iter().any(|q| q.min_element() < -1e-6) {
                continue;
            }
            let flat = (point(corners[0]) + point(corners[1]) + point(corners[2])) / 3.0;
            let centroid = (corners[0] + corners[1] + corners[2]) / 3.0;
            let normal = patch_normal(c, t, &self.displacement, centroid);
            deepest = deepest.max((flat - point(centroid)).dot(normal));
        }
        let scale = (n as f32 / level as f32).powi(2);
        4.0 * deepest * scale
    }

    fn patches(&self, instance: usize) -> &InstancePatches {
        &self.instances[instance]
    }

    /// How many triangles a tessellated triangle becomes, at most: the
    /// inner level squared (the triangles of its rings) plus the outer
    /// levels (those where an edge's level differs from the inner one).
    pub fn generated_triangles(&self, scene: &Scene, instance: usize, triangle: usize) -> u32 {
        let Some(p) = self.patches(instance).params[triangle] else {
            return 1;
        };
        let (outer, inner) = tessellation_levels(&self.corners(scene, instance, triangle), &self.params[p as usize]);
        (inner * inner + outer.iter().sum::<f32>()) as u32
    }

    /// The index buffer of the bundle pass and the preview (see
    /// [`SceneIndices`]).
    pub fn scene_indices(&self, scene: &Scene) -> SceneIndices {
        let (mut indices, mut tessellated, mut generated) = (Vec::new(), Vec::new(), Vec::new());
        let mut base = 0u32;
        for (i, instance) in scene.instances.iter().enumerate() {
            for (t, triangle) in instance.triangles.iter().enumerate() {
                let corners = triangle.iter().map(|&v| base + v);
                if self.patches(i).params[t].is_some() {
                    tessellated.extend(corners);
                    generated.push(self.generated_triangles(scene, i, t));
                } else {
                    indices.extend(corners);
                }
            }
            base += instance.positions.len() as u32;
        }
        let tessellated_start = indices.len();
        indices.extend(tessellated);
        SceneIndices { indices, tessellated_start, tessellated_draws: tessellated_draws(tessellated_start, &generated) }
    }

    /// The params index of a triangle's material, or `NO_TESSELLATION`.
    pub fn triangle_params(&self, instance: usize, triangle: usize) -> u32 {
        self.patches(instance).params[triangle].unwrap_or(shared::NO_TESSELLATION)
    }

    /// Whether any triangle of `instance` is tessellated.
    pub fn tessellates(&self, instance: usize) -> bool {
        self.patches(instance).params.iter().any(Option::is_some)
    }

    pub fn packed_normal(&self, instance: usize, vertex: usize) -> u32 {
        self.patches(instance).normals[vertex]
    }

    pub fn displacement_uv(&self, instance: usize, vertex: usize) -> Vec2 {
        self.patches(instance).displacement_uv[vertex]
    }

    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// A triangle's patch corners, as the stages see them.
    pub fn corners(&self, scene: &Scene, instance: usize, triangle: usize) -> PatchCorners {
        corners_of(&scene.instances[instance], self.patches(instance), triangle)
    }

    /// Where a receiver at barycentric `b` of a triangle lies, with its
    /// normal and concavity (see [`concavity`]), when tessellation moves it
    /// off the base triangle; `None`
    /// when the triangle's surface is the base triangle itself.
    pub fn surface_point(
        &self,
        scene: &Scene,
        instance: usize,
        triangle: usize,
        b: [f32; 3],
    ) -> Option<(PatchPoint, f32)> {
        let patches = self.patches(instance);
        let t = &self.params[patches.params[triangle]? as usize];
        if !changes_surface(t) {
            return None;
        }
        let corners = corners_of(&scene.instances[instance], patches, triangle);
        let mut point = evaluate_patch(&corners, t, &self.displacement, Vec3::from(b));
        let concavity = concavity(&corners, t, &self.displacement, Vec3::from(b), &point);
        point.position += point.normal * patches.lift[triangle];
        Some((point, concavity))
    }

    /// The box around every point the tessellated scene reaches: the base
    /// vertices and each tessellated patch on a grid of level 4, widened by
    /// the largest displacement where a texture may peak between them.
    pub fn bounds(&self, scene: &Scene) -> (Vec3, Vec3) {
        let (mut lo, mut hi) = scene.bounds();
        for (i, instance) in scene.instances.iter().enumerate() {
            for triangle in 0..instance.triangles.len() {
                let Some(p) = self.patches(i).params[triangle] else {
                    continue;
                };
                let t = &self.params[p as usize];
                let corners = self.corners(scene, i, triangle);
                for b in grid(4) {
                    let q = patch_position(&corners, t, &self.displacement, b);
                    lo = lo.min(q);
                    hi = hi.max(q);
                }
            }
        }
        let margin = self.max_displacement(scene);
        (lo - Vec3::splat(margin), hi + Vec3::splat(margin))
    }

    /// The largest displacement magnitude any material can produce.
    pub fn max_displacement(&self, scene: &Scene) -> f32 {
        self.materials
            .iter()
            .filter_map(|&m| scene.materials[m as usize].tessellation.as_ref()?.displacement.as_ref())
            .map(|d| {
                let (lo, hi) = d.range();
                lo.abs().max(hi.abs())
            })
            .fold(0.0, f32::max)
    }

    pub fn report(&self, scene: &Scene) -> Option<TessellationReport> {
        if self.is_empty() {
            return None;
        }
        let mut report = TessellationReport {
            materials: self
                .materials
                .iter()
                .map(|&m| {
                    let material = &scene.materials[m as usize];
                    let mode = material.tessellation.as_ref().map_or("", |t| t.mode.name());
                    (material.name.clone(), mode.to_owned())
                })
                .collect(),
            max_displacement: self.max_displacement(scene),
            ..TessellationReport::default()
        };
        let mut level_sum = 0.0;
        for (i, instance) in scene.instances.iter().enumerate() {
            for triangle in 0..instance.triangles.len() {
                let Some(p) = self.patches(i).params[triangle] else {
                    continue;
                };
                let (_, inner) = tessellation_levels(&self.corners(scene, i, triangle), &self.params[p as usize]);
                report.triangles += 1;
                report.max_level = report.max_level.max(inner);
                report.max_lift = report.max_lift.max(self.patches(i).lift[triangle]);
                level_sum += inner;
                report.generated_triangles += (inner * inner) as u64;
            }
        }
        report.mean_level = if report.triangles > 0 { level_sum / report.triangles as f32 } else { 0.0 };
        Some(report)
    }
}

/// Whether a material's tessellation moves its surface off the base
/// triangles (flat without displacement does not).
pub fn changes_surface(t: &TessellationParams) -> bool {
    t.mode != shared::TESSELLATION_FLAT || t.displacement_factor != 0.0 || t.displacement_offset != 0.0
}

fn corners_of(instance: &MeshInstance, patches: &InstancePatches, triangle: usize) -> PatchCorners {
    let v = instance.triangles[triangle].map(|i| i as usize);
    let lightmap_uv = instance.lightmap_uv.as_ref().map_or([Vec2::ZERO; 3], |uv| v.map(|i| uv[i]));
    PatchCorners {
        position: v.map(|i| instance.positions[i]),
        normal: v.map(|i| unpack_octahedral_normal(patches.normals[i])),
        lightmap_uv,
        displacement_uv: v.map(|i| patches.displacement_uv[i]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn octahedral_normals_round_trip_within_a_ten_thousandth() {
        let mut worst = 0.0f32;
        for i in 0..2000 {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / 2000.0;
            let phi = i as f32 * 2.399_963;
            let r = (1.0 - z * z).sqrt();
            let n = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            worst = worst.max((unpack_octahedral_normal(pack_octahedral_normal(n)) - n).length());
        }
        assert!(worst < 1e-4, "worst round-trip error {worst}");
    }

    #[test]
    fn pn_triangles_of_a_sphere_octant_stay_near_the_sphere() {
        let p = [Vec3::X, Vec3::Y, Vec3::Z];
        let c = PatchCorners { position: p, normal: p, lightmap_uv: [Vec2::ZERO; 3], displacement_uv: [Vec2::ZERO; 3] };
        let t = TessellationParams {
            mode: shared::TESSELLATION_PN,
            edge_length: 0.1,
            max_level: 16.0,
            displacement_texture_offset: shared::NO_DISPLACEMENT_TEXTURE,
            ..TessellationParams::zeroed()
        };
        let map = DisplacementTexels::default();
        let flat = TessellationParams { mode: shared::TESSELLATION_FLAT, ..t };
        let centre = Vec3::splat(1.0 / 3.0);
        // One octant is a very coarse patch: PN bulges the flat centre
        // (0.577 from the origin) out toward the sphere.
        let pn_radius = patch_position(&c, &t, &map, centre).length();
        let flat_radius = patch_position(&c, &flat, &map, centre).length();
        assert!((flat_radius - 1.0 / 3f32.sqrt()).abs() < 1e-6, "flat centre radius {flat_radius}");
        assert!(pn_radius > 0.75 && pn_radius < 1.0, "PN centre radius {pn_radius}");
        // Corners are exact, and the normal there is the corner normal.
        for (i, &corner) in p.iter().enumerate() {
            let mut b = Vec3::ZERO;
            b[i] = 1.0;
            assert_eq!(patch_position(&c, &t, &map, b), corner);
            assert!(patch_normal(&c, &t, &map, b).angle_between(corner) < 0.05);
        }
        let (outer, inner) = tessellation_levels(&c, &t);
        assert_eq!(outer, [15.0; 3], "edges of length √2 at 0.1 m");
        assert_eq!(inner, 15.0);
    }
}
