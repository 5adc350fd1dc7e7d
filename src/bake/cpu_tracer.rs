//! The CPU texel-major tracer: the approach ray bundles replace, kept as
//! the baseline of `bundlebake bench`, as an independent reference, and as
//! a backend for machines with no Vulkan at all (`bake --backend cpu`).
//!
//! It answers the same passes as the ray-bundle tracer, through the same
//! driver, with the same model: the receivers, samples and bundle geometry
//! of [`crate::bake::texels`], the radiance cache of
//! [`crate::bake::resolve`] (bilinear in the hit's lightmap, interpolated
//! across a vertex-lit triangle), the same sky, emitters and direct lights.
//! Only the visibility differs: per receiver, `directions`
//! cosine-weighted random rays (sample k on footprint point k mod 4) traced
//! through an obvhs CWBVH on all cores with rayon, instead of shared
//! bundles. obvhs was chosen over Embree for being pure Rust (nothing to
//! install, same build everywhere) with a SIMD wide BVH fast enough that
//! the comparison is against a serious CPU tracer.

use std::time::{Duration, Instant};

use glam::{Vec2, Vec3, Vec3A};
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;

use crate::bake::lights::sun_directions;
use crate::bake::memory::MemoryPlan;
use crate::bake::resolve::PassSums;
use crate::bake::settings::BakeSettings;
use crate::bake::stats::{BundleStats, StageTimings, TracerReport};
use crate::bake::texels::TexelData;
use crate::bake::tracer::{PassRequest, Tracer};
use crate::error::Result;
use crate::gpu::interface::{LightmapInfo, TexelSample};
use crate::gpu::shared;
use crate::scene::{LightKind, PunctualLight};
use crate::volume::IrradianceVolume;

/// The scene as the CPU tracer sees it.
struct SceneBvh<'a> {
    bvh: CwBvh,
    triangles: Vec<Triangle>,
    texels: &'a TexelData,
    lightmaps: Vec<LightmapInfo>,
    /// Offset of ray origins along the geometric normal.
    epsilon: f32,
}

struct Hit {
    triangle: usize,
    point: Vec3,
}

impl<'a> SceneBvh<'a> {
    fn new(texels: &'a TexelData) -> Self {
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

    fn first_hit(&self, origin: Vec3, direction: Vec3, max: f32) -> Option<Hit> {
        let ray = Ray::new(origin.into(), direction.into(), 0.0, max);
        let mut hit = RayHit::none();
        if self.triangles.is_empty()
            || !self.bvh.ray_traverse(ray, &mut hit, |ray, id| {
                self.triangles[self.bvh.primitive_indices[id] as usize].intersect(ray)
            })
        {
            return None;
        }
        Some(Hit {
            triangle: self.bvh.primitive_indices[hit.primitive_id as usize] as usize,
            point: origin + direction * hit.t,
        })
    }

    fn visible(&self, origin: Vec3, direction: Vec3, max: f32) -> bool {
        self.first_hit(origin, direction, max).is_none()
    }

    fn face_normal(&self, triangle: usize) -> Vec3 {
        let t = &self.triangles[triangle];
        Vec3::from((t.v1 - t.v0).cross(t.v2 - t.v0)).normalize_or_zero()
    }

    fn barycentric(&self, triangle: usize, p: Vec3) -> [f32; 3] {
        let t = &self.triangles[triangle];
        let (a, b, c) = (Vec3::from(t.v0), Vec3::from(t.v1), Vec3::from(t.v2));
        let n = (b - a).cross(c - a);
        let area = n.length_squared().max(1e-30);
        let w0 = (c - b).cross(p - b).dot(n) / area;
        let w1 = (a - c).cross(p - c).dot(n) / area;
        [w0, w1, 1.0 - w0 - w1]
    }

    /// The outgoing radiance the cache holds at a hit, as the bundle
    /// fragment shader computes it; `None` for the back of a one-sided face.
    fn hit_radiance(&self, hit: &Hit, direction: Vec3, cache: &[[f32; 4]]) -> Option<Vec3> {
        let corners = &self.texels.indices[hit.triangle * 3..hit.triangle * 3 + 3];
        let first = &self.texels.vertices[corners[0] as usize];
        let two_sided = first.flags & shared::VERTEX_FLAG_TWO_SIDED != 0;
        if !two_sided && self.face_normal(hit.triangle).dot(direction) > 0.0 {
            return None;
        }
        let b = self.barycentric(hit.triangle, hit.point);
        let entry = |e: u32| Vec3::from_slice(&cache[e as usize][..3]);
        if first.flags & shared::VERTEX_FLAG_PER_VERTEX_RADIANCE != 0 {
            return Some(
                corners.iter().zip(b).map(|(&v, w)| entry(self.texels.vertices[v as usize].radiance_source) * w).sum(),
            );
        }
        let uv: Vec2 =
            corners.iter().zip(b).map(|(&v, w)| Vec2::from(self.texels.vertices[v as usize].lightmap_uv) * w).sum();
        let info = self.lightmaps[first.radiance_source as usize];
        let p = uv * Vec2::new(info.width as f32, info.height as f32) - 0.5;
        let base = p.floor();
        let f = p - base;
        let texel = |x: i32, y: i32| {
            let x = x.clamp(0, info.width as i32 - 1) as u32;
            let y = y.clamp(0, info.height as i32 - 1) as u32;
            entry(info.cache_offset + y * info.width + x)
        };
        let (x, y) = (base.x as i32, base.y as i32);
        let top = texel(x, y).lerp(texel(x + 1, y), f.x);
        let bottom = texel(x, y + 1).lerp(texel(x + 1, y + 1), f.x);
        Some(top.lerp(bottom, f.y))
    }
}

fn cosine_direction(n: Vec3, rng: &mut Pcg64) -> Vec3 {
    let (u1, u2): (f32, f32) = (rng.random(), rng.random());
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (t, b) = n.any_orthonormal_pair();
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - u1).max(0.0).sqrt()).normalize()
}

fn sample_vectors(s: &TexelSample) -> (Vec3, Vec3, Vec3) {
    (
        Vec3::from_slice(&s.position[..3]),
        Vec3::from_slice(&s.shading_normal[..3]),
        Vec3::from_slice(&s.geometric_normal[..3]),
    )
}

/// Direct light at one sample point from every punctual light.
fn direct_at(tracer: &SceneBvh, s: &TexelSample, lights: &[PunctualLight], settings: &BakeSettings) -> Vec3 {
    let (p, ns, ng) = sample_vectors(s);
    let origin = p + ng * tracer.epsilon;
    let mut e = Vec3::ZERO;
    for light in lights {
        match light.kind {
            LightKind::Directional => {
                let cone = sun_directions(light, settings);
                let weight = 1.0 / cone.len() as f32;
                for d in cone {
                    if d.dot(ng) > 0.0 && d.dot(ns) > 0.0 && tracer.visible(origin, d, f32::INFINITY) {
                        e += light.intensity * (d.dot(ns) * weight);
                    }
                }
            }
            LightKind::Point | LightKind::Spot { .. } => {
                let to_point = p - light.position;
                let distance = to_point.length();
                let to_light = -to_point / distance.max(1e-12);
                if to_light.dot(ng) <= 0.0
                    || to_light.dot(ns) <= 0.0
                    || !tracer.visible(origin, to_light, distance * (1.0 - 1e-5))
                {
                    continue;
                }
                let window = light.range.map_or(1.0, |r| (1.0 - (distance / r).powi(4)).clamp(0.0, 1.0));
                let cone = match light.kind {
                    LightKind::Spot { inner_cone_angle, outer_cone_angle } => {
                        let cd = light.direction.dot(-to_light);
                        let (ci, co) = (inner_cone_angle.cos(), outer_cone_angle.cos());
                        let t = ((cd - co) / (ci - co).max(1e-3)).clamp(0.0, 1.0);
                        t * t
                    }
                    _ => 1.0,
                };
                e += light.intensity * (to_light.dot(ns) * window * cone / (distance * distance));
            }
        }
    }
    e
}

/// The Vulkan-free backend.
pub struct CpuTracer<'a> {
    bvh: SceneBvh<'a>,
    lights: &'a [PunctualLight],
    settings: &'a BakeSettings,
}

impl<'a> CpuTracer<'a> {
    /// Builds the BVH of the bundle geometry.
    pub fn new(texels: &'a TexelData, lights: &'a [PunctualLight], settings: &'a BakeSettings) -> Self {
        CpuTracer { bvh: SceneBvh::new(texels), lights, settings }
    }

    fn samples_of(&self, receiver: usize) -> &'a [TexelSample] {
        &self.bvh.texels.receivers.samples[receiver * 4..receiver * 4 + 4]
    }
}

impl Tracer for CpuTracer<'_> {
    fn direct_light(&mut self, timings: &mut StageTimings) -> Result<Vec<Vec3>> {
        let start = Instant::now();
        let direct = (0..self.bvh.texels.receivers.len())
            .into_par_iter()
            .map(|r| {
                self.samples_of(r).iter().map(|s| direct_at(&self.bvh, s, self.lights, self.settings)).sum::<Vec3>()
                    / 4.0
            })
            .collect();
        timings.trace_and_gather += start.elapsed().as_secs_f64();
        Ok(direct)
    }

    fn trace_pass(
        &mut self,
        request: &PassRequest<'_>,
        timings: &mut StageTimings,
        progress: &mut dyn FnMut(u64),
    ) -> Result<PassSums> {
        let start = Instant::now();
        let (n, seed, pass) = (request.directions, self.settings.seed, request.pass);
        let bvh = &self.bvh;
        let sums: Vec<[f32; 4]> = (0..bvh.texels.receivers.len())
            .into_par_iter()
            .map(|r| {
                let mut rng =
                    Pcg64::seed_from_u64(seed ^ ((pass as u64) << 40) ^ (r as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                let (mut sum, mut back) = (Vec3::ZERO, 0u32);
                for k in 0..n {
                    let (p, ns, ng) = sample_vectors(&self.samples_of(r)[k as usize % 4]);
                    let d = cosine_direction(ns, &mut rng);
                    if d.dot(ng) <= 0.0 {
                        continue;
                    }
                    match bvh.first_hit(p + ng * bvh.epsilon, d, f32::INFINITY) {
                        None => sum += request.sky.radiance(d, 0.0),
                        Some(hit) => match bvh.hit_radiance(&hit, d, request.cache) {
                            Some(l) => sum += l,
                            None => back += 1,
                        },
                    }
                }
                [sum.x, sum.y, sum.z, back as f32]
            })
            .collect();
        timings.trace_and_gather += start.elapsed().as_secs_f64();
        progress(u64::from(n));
        Ok(PassSums { sums, weight: std::f32::consts::PI / n as f32, cosine_weights: None, samples: n })
    }

    fn volume(&mut self) -> Result<Option<IrradianceVolume>> {
        Ok(None)
    }

    fn finish(self: Box<Self>, _timings: &mut StageTimings) -> Result<TracerReport> {
        Ok(TracerReport {
            device: format!("CPU, {} threads", rayon::current_num_threads()),
            device_type: "CPU".into(),
            driver: "obvhs CWBVH, texel-major".into(),
            bundles: BundleStats::default(),
            memory: MemoryPlan::empty(),
            warnings: Vec::new(),
            validation_messages: Vec::new(),
        })
    }
}
