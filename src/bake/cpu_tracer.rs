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
//! through the [`SceneBvh`] on all cores with rayon, instead of shared
//! bundles. At a glossy surface one more ray, drawn from its lobe, follows
//! the light it reflects. A directional bake samples the hemisphere
//! uniformly instead,
//! as the bundles do, so that the radiance's moments are estimated by the
//! same weights as the irradiance.

use std::time::Instant;

use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;

use crate::bake::glossy::{direct_light_direction, glossy_brdf, sample_lobe};
use crate::bake::lights::{light_irradiance_vector, point_lights, sun_directions};
use crate::bake::memory::MemoryPlan;
use crate::bake::resolve::{DirectLight, PassSums, RadianceMoments};
use crate::bake::scene_bvh::{cosine_direction, uniform_hemisphere_direction, Hit, SceneBvh};
use crate::bake::settings::{BakeSettings, Directional};
use crate::bake::stats::{BundleStats, StageTimings, TracerReport};
use crate::bake::texels::TexelData;
use crate::bake::tracer::{PassCheckpoints, PassRequest, PassState, Tracer};
use crate::error::Result;
use crate::gpu::interface::{GlossyReceiver, TexelSample};
use crate::gpu::shared;
use crate::scene::{LightKind, PunctualLight};
use crate::volume::IrradianceVolume;

/// The CPU tracer's reading of the radiance cache.
impl SceneBvh<'_> {
    /// The outgoing radiance the cache holds at a hit, as the bundle
    /// fragment shader computes it; `None` for the back of a one-sided face.
    fn hit_radiance(&self, hit: &Hit, direction: Vec3, cache: &[[f32; 4]]) -> Option<Vec3> {
        if !self.meets_surface(hit.triangle, direction) {
            return None;
        }
        let corners = &self.texels.indices[hit.triangle * 3..hit.triangle * 3 + 3];
        let first = &self.texels.vertices[corners[0] as usize];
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

fn sample_vectors(s: &TexelSample) -> (Vec3, Vec3, Vec3) {
    (
        Vec3::from_slice(&s.position[..3]),
        Vec3::from_slice(&s.shading_normal[..3]),
        Vec3::from_slice(&s.geometric_normal[..3]),
    )
}

/// Direct light at one sample point from one punctual light, and its
/// moments.
fn direct_at(
    tracer: &SceneBvh,
    s: &TexelSample,
    light: &PunctualLight,
    settings: &BakeSettings,
) -> (Vec3, RadianceMoments) {
    let (p, ns, ng) = sample_vectors(s);
    let origin = p + ng * tracer.epsilon;
    let mut e = Vec3::ZERO;
    let mut moments = RadianceMoments::default();
    match light.kind {
        LightKind::Directional => {
            let cone = sun_directions(light, settings);
            let weight = 1.0 / cone.len() as f32;
            for d in cone {
                if d.dot(ng) > 0.0 && d.dot(ns) > 0.0 && tracer.visible(origin, d, f32::INFINITY) {
                    e += light.intensity * (d.dot(ns) * weight);
                    moments = moments + RadianceMoments::of(light.intensity * weight, d);
                }
            }
        }
        LightKind::Point | LightKind::Spot { .. } | LightKind::EmitterSample { .. } => {
            let to_point = p - light.position;
            let distance = to_point.length();
            let to_light = -to_point / distance.max(1e-12);
            // An emitter sample only probes the visibility of its patch,
            // which may lie in the shading hemisphere where the sample
            // itself does not.
            let emitter = matches!(light.kind, LightKind::EmitterSample { .. });
            if to_light.dot(ng) > 0.0
                && (to_light.dot(ns) > 0.0 || emitter)
                && tracer.visible(origin, to_light, distance * (1.0 - 1e-5))
            {
                let vector = light_irradiance_vector(light, p, ns);
                e += light.intensity * vector.dot(ns).max(0.0);
                moments = moments + RadianceMoments::of(light.intensity, vector);
            }
        }
    }
    (e, moments)
}

/// The glossy surfaces as the CPU tracer reflects them (see
/// [`crate::bake::glossy`]): per receiver its lobe, and per radiance-cache
/// entry its receiver.
struct GlossySurfaces<'a> {
    lobes: &'a [GlossyReceiver],
    entry_receiver: Vec<u32>,
    /// The light passes' moments per receiver, once direct light is known.
    direct: Vec<RadianceMoments>,
}

/// Glossy chains longer than this are cut: each link reflects at most its
/// directional albedo (a white metal room loses 0.9^32 ≈ 3% of its light).
const GLOSSY_DEPTH: u32 = 32;

/// The Vulkan-free backend.
pub struct CpuTracer<'a> {
    bvh: SceneBvh<'a>,
    lights: Vec<PunctualLight>,
    settings: &'a BakeSettings,
    glossy: Option<GlossySurfaces<'a>>,
}

/// The checkpoint buffer of a texel-major pass: its sums.
const SUMS: &str = "pass sums";

impl<'a> CpuTracer<'a> {
    /// Builds the BVH of the bundle geometry.
    pub fn new(texels: &'a TexelData, lights: &'a [PunctualLight], settings: &'a BakeSettings) -> Self {
        let glossy = texels.glossy_lobes.as_deref().map(|lobes| {
            let mut entry_receiver = vec![u32::MAX; texels.cache_len as usize];
            for (r, &entry) in texels.receivers.cache_index.iter().enumerate() {
                entry_receiver[entry as usize] = r as u32;
            }
            GlossySurfaces { lobes, entry_receiver, direct: vec![RadianceMoments::default(); texels.receivers.len()] }
        });
        CpuTracer { bvh: SceneBvh::new(texels), lights: lights.to_vec(), settings, glossy }
    }

    /// The receiver whose texel (nearest) or vertex (nearest corner) a hit
    /// lands on.
    fn hit_receiver(&self, glossy: &GlossySurfaces<'_>, hit: &Hit) -> Option<usize> {
        let texels = self.bvh.texels;
        let corners = &texels.indices[hit.triangle * 3..hit.triangle * 3 + 3];
        let first = &texels.vertices[corners[0] as usize];
        let b = self.bvh.barycentric(hit.triangle, hit.point);
        let entry = if first.flags & shared::VERTEX_FLAG_PER_VERTEX_RADIANCE != 0 {
            let nearest = (0..3).max_by(|&i, &j| b[i].total_cmp(&b[j])).unwrap_or(0);
            texels.vertices[corners[nearest] as usize].radiance_source
        } else {
            let uv: Vec2 =
                corners.iter().zip(b).map(|(&v, w)| Vec2::from(texels.vertices[v as usize].lightmap_uv) * w).sum();
            let info = self.bvh.lightmaps[first.radiance_source as usize];
            let x = ((uv.x * info.width as f32) as i64).clamp(0, i64::from(info.width) - 1) as u32;
            let y = ((uv.y * info.height as f32) as i64).clamp(0, i64::from(info.height) - 1) as u32;
            info.cache_offset + y * info.width + x
        };
        let r = glossy.entry_receiver[entry as usize];
        (r != u32::MAX).then_some(r as usize)
    }

    /// The radiance a ray along `d` meets at `hit`: the radiance cache's,
    /// plus what a glossy surface's lobe reflects back along the ray, from
    /// one more ray drawn from the lobe (and the direct light, in passes of
    /// the whole light); `None` for the back of a one-sided face.
    fn radiance_at(&self, hit: &Hit, d: Vec3, request: &PassRequest<'_>, rng: &mut Pcg64, depth: u32) -> Option<Vec3> {
        let diffuse = self.bvh.hit_radiance(hit, d, request.cache)?;
        let Some(glossy) = &self.glossy else {
            return Some(diffuse);
        };
        if depth == 0 || self.bvh.face_normal(hit.triangle).dot(d) >= 0.0 {
            return Some(diffuse);
        }
        let Some(r) = self.hit_receiver(glossy, hit) else {
            return Some(diffuse);
        };
        let lobe = &glossy.lobes[r];
        if lobe.model == shared::GLOSSY_NONE {
            return Some(diffuse);
        }
        let (_, ns, ng) = sample_vectors(&self.samples_of(r)[0]);
        let wo = -d;
        let mut transfer = Vec3::ZERO;
        if let Some((wi, weight)) = sample_lobe(lobe, ns, ng, wo, (rng.random(), rng.random())) {
            let incoming = match self.bvh.first_hit(hit.point + ng * self.bvh.epsilon, wi, f32::INFINITY) {
                None => request.sky.radiance(wi, 0.0),
                Some(next) => self.radiance_at(&next, wi, request, rng, depth - 1).unwrap_or(Vec3::ZERO),
            };
            transfer += weight * incoming;
        }
        if request.whole_light {
            if let Some((irradiance, l)) = direct_light_direction(&glossy.direct[r]) {
                transfer += glossy_brdf(lobe, ns, l, wo) * irradiance * l.dot(ns).max(0.0);
            }
        }
        Some(diffuse + transfer)
    }

    /// The light of `lights` at every receiver, the first of their point
    /// lights the `first`-th of the bake's (which sets its turn among a
    /// texel's footprint samples). As in the ray-bundle gather: an emitter
    /// sample that carries at most 1/ROTATED_EMITTER_SAMPLES of its patch
    /// lights one footprint sample of each receiver, in turn by its index
    /// among the point lights; every other light lights all four.
    fn light_at_receivers(&self, lights: &[PunctualLight], first: usize) -> Vec<(Vec3, RadianceMoments)> {
        let mut point_index = first;
        let rotation: Vec<Option<usize>> = lights
            .iter()
            .map(|light| {
                let index = point_index;
                point_index += usize::from(light.kind != LightKind::Directional);
                let rotated = matches!(light.kind, LightKind::EmitterSample { weight, .. }
                    if weight * shared::ROTATED_EMITTER_SAMPLES as f32 <= 1.0);
                rotated.then_some(index)
            })
            .collect();
        (0..self.bvh.texels.receivers.len())
            .into_par_iter()
            .map(|r| {
                let samples = self.samples_of(r);
                let mut sum = (Vec3::ZERO, RadianceMoments::default());
                for (light, rotation) in lights.iter().zip(&rotation) {
                    let (e, m) = match rotation {
                        Some(index) => direct_at(&self.bvh, &samples[(index + r) % 4], light, self.settings),
                        None => samples
                            .iter()
                            .map(|s| direct_at(&self.bvh, s, light, self.settings))
                            .fold((Vec3::ZERO, RadianceMoments::default()), |(e, m), (de, dm)| {
                                (e + de * 0.25, m + dm * 0.25)
                            }),
                    };
                    sum = (sum.0 + e, sum.1 + m);
                }
                sum
            })
            .collect()
    }

    /// `direct` as the stage returns it; glossy surfaces add its moments
    /// to those they reflect (from none, before the first light stage).
    fn keep_direct(&mut self, direct: Vec<(Vec3, RadianceMoments)>) -> DirectLight {
        if let Some(glossy) = &mut self.glossy {
            for (kept, d) in glossy.direct.iter_mut().zip(&direct) {
                *kept = *kept + d.1;
            }
        }
        DirectLight {
            irradiance: direct.iter().map(|d| d.0).collect(),
            moments: (self.settings.directional == Directional::Sh1).then(|| direct.iter().map(|d| d.1).collect()),
        }
    }

    fn samples_of(&self, receiver: usize) -> &'a [TexelSample] {
        &self.bvh.texels.receivers.samples[receiver * 4..receiver * 4 + 4]
    }
}

impl Tracer for CpuTracer<'_> {
    fn direct_light(&mut self, timings: &mut StageTimings) -> Result<DirectLight> {
        let start = Instant::now();
        let direct = self.light_at_receivers(&self.lights, 0);
        timings.trace_and_gather += start.elapsed().as_secs_f64();
        Ok(self.keep_direct(direct))
    }

    fn add_lights(
        &mut self,
        _texels: &TexelData,
        lights: &[PunctualLight],
        timings: &mut StageTimings,
    ) -> Result<DirectLight> {
        let start = Instant::now();
        let first = point_lights(&self.lights).len();
        let added = self.light_at_receivers(lights, first);
        self.lights.extend_from_slice(lights);
        timings.trace_and_gather += start.elapsed().as_secs_f64();
        Ok(self.keep_direct(added))
    }

    fn trace_pass(
        &mut self,
        request: &PassRequest<'_>,
        timings: &mut StageTimings,
        checkpoints: &mut dyn PassCheckpoints,
        progress: &mut dyn FnMut(u64),
    ) -> Result<PassSums> {
        let start = Instant::now();
        let (n, seed, pass) = (request.directions, self.settings.seed, request.pass);
        // The texel-major pass is saved whole: a pass cut short is traced
        // again from its start.
        if let Some(state) = checkpoints.resume()?.filter(|s| s.directions_done >= n) {
            progress(u64::from(n));
            return state.decode(SUMS);
        }
        let bvh = &self.bvh;
        let directional = self.settings.directional == Directional::Sh1;
        let gathered: Vec<([f32; 4], RadianceMoments)> = (0..bvh.texels.receivers.len())
            .into_par_iter()
            .map(|r| {
                let mut rng =
                    Pcg64::seed_from_u64(seed ^ ((pass as u64) << 40) ^ (r as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                let (mut sum, mut back, mut moments) = (Vec3::ZERO, 0u32, RadianceMoments::default());
                for k in 0..n {
                    let (p, ns, ng) = sample_vectors(&self.samples_of(r)[k as usize % 4]);
                    let d = if directional {
                        uniform_hemisphere_direction(ng, &mut rng)
                    } else {
                        cosine_direction(ns, &mut rng)
                    };
                    if d.dot(ng) <= 0.0 {
                        continue;
                    }
                    let radiance = match bvh.first_hit(p + ng * bvh.epsilon, d, f32::INFINITY) {
                        None => request.sky.radiance(d, 0.0),
                        Some(hit) => match self.radiance_at(&hit, d, request, &mut rng, GLOSSY_DEPTH) {
                            Some(l) => l,
                            None => {
                                back += 1;
                                continue;
                            }
                        },
                    };
                    if directional {
                        sum += radiance * d.dot(ns).max(0.0);
                        moments = moments + RadianceMoments::of(radiance, d);
                    } else {
                        sum += radiance;
                    }
                }
                ([sum.x, sum.y, sum.z, back as f32], moments)
            })
            .collect();
        timings.trace_and_gather += start.elapsed().as_secs_f64();
        progress(u64::from(n));
        // Cosine-distributed samples weigh π/N each, uniform ones 2π/N
        // times their cosine.
        let weight = if directional { std::f32::consts::TAU } else { std::f32::consts::PI } / n as f32;
        let sums = PassSums {
            sums: gathered.iter().map(|g| g.0).collect(),
            weight,
            cosine_weights: None,
            samples: n,
            moments: directional.then(|| gathered.iter().map(|g| g.1).collect()),
        };
        if checkpoints.wants(n) {
            let mut state = PassState { directions_done: n, buffers: Vec::new() };
            state.encode(SUMS, &sums)?;
            checkpoints.save(state)?;
        }
        Ok(sums)
    }

    fn volume(&mut self) -> Result<Option<IrradianceVolume>> {
        Ok(None)
    }

    fn finish(self: Box<Self>, _timings: &mut StageTimings) -> Result<TracerReport> {
        Ok(TracerReport {
            tessellation_difference: None,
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
