//! The bundle geometry as a CPU ray-tracing structure: an obvhs CWBVH
//! over the world-space triangles the bundles rasterize, in the same order,
//! so a hit's triangle indexes the bundle geometry. The texel-major tracer
//! traces its rays through it; the emitter sampler asks it which sides of
//! an emitter face other surfaces. obvhs was chosen over Embree for being
//! pure Rust (nothing to install, same build everywhere) with a SIMD wide
//! BVH fast enough that the bench compares against a serious CPU tracer.

use std::time::Duration;

use glam::{Vec3, Vec3A};
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use rand::Rng;
use rand_pcg::Pcg64;

use crate::bake::texels::{texel_sizes, ReceiverKind, TexelData, SAMPLES_PER_TEXEL};
use crate::gpu::interface::LightmapInfo;
use crate::gpu::shared;

/// The bundle geometry in a BVH.
pub struct SceneBvh<'a> {
    bvh: CwBvh,
    triangles: Vec<Triangle>,
    pub texels: &'a TexelData,
    pub lightmaps: Vec<LightmapInfo>,
    /// Offset of ray origins along the geometric normal.
    pub epsilon: f32,
}

/// Where a ray first meets the geometry.
pub struct Hit {
    /// Index into the bundle geometry's triangles.
    pub triangle: usize,
    pub point: Vec3,
}

impl<'a> SceneBvh<'a> {
    pub fn new(texels: &'a TexelData) -> Self {
        let triangles: Vec<Triangle> = texels
            .indices
            .chunks_exact(3)
            .map(|t| {
                let p = |i: u32| Vec3A::from(texels.vertices[i as usize].position);
                Triangle { v0: p(t[0]), v1: p(t[1]), v2: p(t[2]) }
            })
            .collect();
        let bvh = build_cwbvh_from_tris(&triangles, BvhBuildParams::medium_build(), &mut Duration::default());
        SceneBvh { bvh, triangles, texels, lightmaps: texels.lightmap_infos(), epsilon: texels.radius * 1e-5 }
    }

    pub fn first_hit(&self, origin: Vec3, direction: Vec3, max: f32) -> Option<Hit> {
        // A component of −0 (a sun in an axis plane, negated) turns the
        // traversal's slab test to NaN and the ray passes through
        // everything: zeros are made +0.
        let direction = Vec3::select(direction.cmpeq(Vec3::ZERO), Vec3::ZERO, direction);
        let ray = Ray::new(origin.into(), direction.into(), 0.0, max);
        let mut hit = RayHit::none();
        if self.triangles.is_empty()
            || !self.bvh.ray_traverse(ray, &mut hit, |ray, id| {
                let triangle = self.bvh.primitive_indices[id] as usize;
                let t = self.triangles[triangle].intersect(ray);
                if t.is_finite() && self.is_cut_away(triangle, origin + direction * t) {
                    f32::INFINITY
                } else {
                    t
                }
            })
        {
            return None;
        }
        Some(Hit {
            triangle: self.bvh.primitive_indices[hit.primitive_id as usize] as usize,
            point: origin + direction * hit.t,
        })
    }

    pub fn visible(&self, origin: Vec3, direction: Vec3, max: f32) -> bool {
        self.first_hit(origin, direction, max).is_none()
    }

    pub fn face_normal(&self, triangle: usize) -> Vec3 {
        let t = &self.triangles[triangle];
        Vec3::from((t.v1 - t.v0).cross(t.v2 - t.v0)).normalize_or_zero()
    }

    pub fn barycentric(&self, triangle: usize, p: Vec3) -> [f32; 3] {
        let t = &self.triangles[triangle];
        let (a, b, c) = (Vec3::from(t.v0), Vec3::from(t.v1), Vec3::from(t.v2));
        let n = (b - a).cross(c - a);
        let area = n.length_squared().max(1e-30);
        let w0 = (c - b).cross(p - b).dot(n) / area;
        let w1 = (a - c).cross(p - c).dot(n) / area;
        [w0, w1, 1.0 - w0 - w1]
    }

    /// Whether `point` of `triangle` is a hole of an alpha-tested material
    /// (see [`crate::bake::cut_outs`]), so rays pass it.
    fn is_cut_away(&self, triangle: usize, point: Vec3) -> bool {
        let corners = [0, 1, 2].map(|k| &self.texels.vertices[self.texels.indices[triangle * 3 + k] as usize]);
        if corners[0].cut_out == shared::NO_CUT_OUT {
            return false;
        }
        let b = self.barycentric(triangle, point);
        let uv = corners.iter().zip(b).map(|(v, w)| glam::Vec2::from(v.material_uv) * w).sum();
        self.texels.cut_outs.is_cut_away(corners[0].cut_out, uv)
    }

    /// Whether a ray along `direction` that meets `triangle` meets a
    /// surface: its front, or either side of a double-sided material.
    pub fn meets_surface(&self, triangle: usize, direction: Vec3) -> bool {
        let first = self.texels.indices[triangle * 3] as usize;
        let two_sided = self.texels.vertices[first].flags & shared::VERTEX_FLAG_TWO_SIDED != 0;
        two_sided || self.face_normal(triangle).dot(direction) <= 0.0
    }
}

/// One lightmap texel's footprint sample, as the layout stages that cast
/// rays from it see it.
pub struct TexelSampleAt {
    /// The lightmap's index and the side of its texels, metres.
    pub lightmap: usize,
    pub texel: f32,
    pub position: Vec3,
    pub geometric_normal: Vec3,
}

/// `f` of every footprint sample of `texels` (in sample order), run in
/// parallel over the bundle geometry's BVH; `None` for vertex receivers'
/// samples and for lightmaps without area.
pub fn per_texel_sample<T: Send>(
    texels: &TexelData,
    f: impl Fn(&SceneBvh<'_>, &TexelSampleAt) -> Option<T> + Sync,
) -> Vec<Option<T>> {
    use rayon::prelude::*;
    let sizes = texel_sizes(texels);
    let bvh = SceneBvh::new(texels);
    let receivers = &texels.receivers;
    (0..receivers.len() * SAMPLES_PER_TEXEL)
        .into_par_iter()
        .map(|k| {
            let ReceiverKind::Texel { lightmap, .. } = receivers.kinds[k / SAMPLES_PER_TEXEL] else {
                return None;
            };
            let texel = sizes[lightmap as usize];
            let sample = &receivers.samples[k];
            let geometric_normal = Vec3::from_slice(&sample.geometric_normal[..3]);
            if texel <= 0.0 || geometric_normal == Vec3::ZERO {
                return None;
            }
            let at = TexelSampleAt {
                lightmap: lightmap as usize,
                texel,
                position: Vec3::from_slice(&sample.position[..3]),
                geometric_normal,
            };
            f(&bvh, &at)
        })
        .collect()
}

/// A direction uniformly distributed over the hemisphere about `n`.
pub fn uniform_hemisphere_direction(n: Vec3, rng: &mut Pcg64) -> Vec3 {
    let (u1, u2): (f32, f32) = (rng.random(), rng.random());
    let r = (1.0 - u1 * u1).max(0.0).sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (t, b) = n.any_orthonormal_pair();
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * u1).normalize()
}

/// A cosine-distributed direction about `n`.
pub fn cosine_direction(n: Vec3, rng: &mut Pcg64) -> Vec3 {
    let (u1, u2): (f32, f32) = (rng.random(), rng.random());
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (t, b) = n.any_orthonormal_pair();
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - u1).max(0.0).sqrt()).normalize()
}
