//! Bake stage "resolve": a pass's sums to irradiance, and irradiance to the
//! radiance cache that the next bounce pass rasterizes.
//!
//! A receiver's estimate is E = Σ L·cos θ / Σ (cos θ / C) over its N
//! hemisphere samples (C the cosine's integral over the hemisphere), which
//! is 2π/N · Σ L·cos θ with the direction set's error in integrating the
//! cosine divided out. A receiver whose rays mostly met back faces sits inside
//! geometry: it is flagged invalid and, like texels outside every chart,
//! takes the average of its valid neighbours (dilation), so that bilinear
//! filtering at chart borders never pulls in black.

use glam::Vec3;

use crate::bake::settings::Directional;
use crate::bake::texels::{ReceiverKind, TexelData};

/// A receiver is invalid when more than this fraction of its rays hit back
/// faces of one-sided surfaces.
pub const INVALID_BACK_FACE_FRACTION: f32 = 0.5;

/// Irradiance per receiver after one pass.
#[derive(Debug, Clone)]
pub struct Resolved {
    pub irradiance: Vec<Vec3>,
    pub back_face_fraction: Vec<f32>,
    pub invalid: Vec<bool>,
    /// With `--directional sh1`: the radiance's moments per receiver.
    pub moments: Option<Vec<RadianceMoments>>,
}

/// The L0 and L1 moments of the radiance that reaches a receiver over its
/// geometric hemisphere, per colour channel: `total` = ∫ L dω and
/// (`x`, `y`, `z`) = ∫ L ω dω, the irradiance vector. Directional lightmaps
/// are their SH projection (docs/directional.md); a normal n receives
/// n · vector where all the light is above both horizons.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RadianceMoments {
    pub total: Vec3,
    pub x: Vec3,
    pub y: Vec3,
    pub z: Vec3,
}

impl RadianceMoments {
    /// `[total, x, y, z]` as vec4 accumulators (w unused) read them.
    pub fn from_accumulators(a: &[[f32; 4]]) -> Self {
        let v = |k: usize| Vec3::new(a[k][0], a[k][1], a[k][2]);
        RadianceMoments { total: v(0), x: v(1), y: v(2), z: v(3) }
    }

    /// Light `rgb` from the direction `w`: a unit direction, or an
    /// irradiance vector whose length scales `rgb`.
    pub fn of(rgb: Vec3, w: Vec3) -> Self {
        RadianceMoments { total: rgb * w.length(), x: rgb * w.x, y: rgb * w.y, z: rgb * w.z }
    }

    pub fn components(&self) -> [Vec3; 4] {
        [self.total, self.x, self.y, self.z]
    }
}

impl std::ops::Add for RadianceMoments {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        RadianceMoments { total: self.total + o.total, x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
}

impl std::ops::Sub for RadianceMoments {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        RadianceMoments { total: self.total - o.total, x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
}

impl std::ops::Mul<f32> for RadianceMoments {
    type Output = Self;
    fn mul(self, k: f32) -> Self {
        RadianceMoments { total: self.total * k, x: self.x * k, y: self.y * k, z: self.z * k }
    }
}

impl std::iter::Sum for RadianceMoments {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(RadianceMoments::default(), |a, b| a + b)
    }
}

/// What a tracer's direct-light stage returns: irradiance per receiver,
/// and its moments when the bake is directional.
#[derive(Debug, Clone)]
pub struct DirectLight {
    pub irradiance: Vec<Vec3>,
    pub moments: Option<Vec<RadianceMoments>>,
}

impl DirectLight {
    /// No direct light at any of `receivers`.
    pub fn dark(receivers: usize, directional: Directional) -> Self {
        DirectLight {
            irradiance: vec![Vec3::ZERO; receivers],
            moments: (directional == Directional::Sh1).then(|| vec![RadianceMoments::default(); receivers]),
        }
    }

    /// This light less `before`, the part of it that came after.
    pub fn since(&self, before: &DirectLight) -> DirectLight {
        DirectLight {
            irradiance: self.irradiance.iter().zip(&before.irradiance).map(|(a, b)| *a - *b).collect(),
            moments: self
                .moments
                .as_ref()
                .zip(before.moments.as_ref())
                .map(|(a, b)| a.iter().zip(b).map(|(a, b)| *a - *b).collect()),
        }
    }
}

impl Resolved {
    /// `receivers` receivers in darkness, none inside geometry.
    pub fn dark(receivers: usize) -> Resolved {
        Resolved {
            irradiance: vec![Vec3::ZERO; receivers],
            back_face_fraction: vec![0.0; receivers],
            invalid: vec![false; receivers],
            moments: None,
        }
    }

    /// Bundle-gathered irradiance plus the direct light of the punctual lights.
    pub fn with_direct(&self, direct: &[Vec3]) -> Resolved {
        let mut total = self.clone();
        for (e, d) in total.irradiance.iter_mut().zip(direct) {
            *e += *d;
        }
        total
    }

    /// The finished light: this plus the direct light, moments included.
    pub fn with_direct_light(&self, direct: &DirectLight) -> Resolved {
        let mut total = self.with_direct(&direct.irradiance);
        if let (Some(moments), Some(direct)) = (&mut total.moments, &direct.moments) {
            for (m, d) in moments.iter_mut().zip(direct) {
                *m = *m + *d;
            }
        }
        total
    }
}

/// What one pass of a tracer returns: per receiver, the sum over its
/// samples of the radiance each met (cosine-weighted where the sampling
/// is not) in xyz, and the back-face hits in w.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PassSums {
    pub sums: Vec<[f32; 4]>,
    /// Turns a radiance sum into irradiance: 2π/N for N uniform hemisphere
    /// samples weighted by the cosine, π/N for N cosine-distributed ones.
    pub weight: f32,
    /// Per receiver, Σ cos θ / C over its cosine-weighted samples, C the
    /// cosine's integral over the sampled hemisphere (π for a flat
    /// receiver). Its expectation is N/2π, so sum / weight is the same
    /// estimate with the samples' own error in integrating the cosine
    /// divided out: a uniform radiance field gives exactly L·C, however
    /// few the samples. Where present, it replaces `weight`.
    pub cosine_weights: Option<Vec<f32>>,
    /// Samples per receiver, to turn back-face hits into a fraction.
    pub samples: u32,
    /// With `--directional sh1`: per receiver, the sums of L and L·ω over
    /// its samples, normalized as the irradiance is (so the samples must
    /// be uniform over the hemisphere).
    pub moments: Option<Vec<RadianceMoments>>,
}

impl PassSums {
    /// The pass's irradiance, and which receivers lie inside geometry.
    pub fn resolve(&self) -> Resolved {
        let samples = self.samples.max(1) as f32;
        let back_face_fraction: Vec<f32> = self.sums.iter().map(|a| a[3] / samples).collect();
        let scale = |r: usize| match self.cosine_weights.as_ref().map(|w| w[r]) {
            Some(w) if w > 0.0 => 1.0 / w,
            _ => self.weight,
        };
        let irradiance = self.sums.iter().enumerate().map(|(r, a)| Vec3::new(a[0], a[1], a[2]) * scale(r)).collect();
        Resolved {
            moments: self.moments.as_ref().map(|sums| sums.iter().enumerate().map(|(r, &m)| m * scale(r)).collect()),
            irradiance,
            invalid: back_face_fraction.iter().map(|&f| f > INVALID_BACK_FACE_FRACTION).collect(),
            back_face_fraction,
        }
    }
}

/// Fills every unknown cell of a grid with the mean of its known
/// 8-neighbours, ring by ring, until all are filled. A grid with no known
/// cell becomes zero.
pub fn dilate(width: usize, height: usize, values: &mut [Vec3], known: &mut [bool]) {
    if !known.iter().any(|&k| k) {
        values.iter_mut().for_each(|v| *v = Vec3::ZERO);
        return;
    }
    loop {
        let mut filled = Vec::new();
        for y in 0..height {
            for x in 0..width {
                if known[y * width + x] {
                    continue;
                }
                let mut sum = Vec3::ZERO;
                let mut count = 0;
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                            continue;
                        }
                        let n = ny as usize * width + nx as usize;
                        if known[n] {
                            sum += values[n];
                            count += 1;
                        }
                    }
                }
                if count > 0 {
                    filled.push((y * width + x, sum / count as f32));
                }
            }
        }
        if filled.is_empty() {
            return;
        }
        for (cell, value) in filled {
            values[cell] = value;
            known[cell] = true;
        }
    }
}

/// Per-receiver values spread over the cache layout: each lightmap grid
/// dilated, vertex entries as they are.
fn spread_over_cache(texels: &TexelData, values: &[Vec3], valid: &[bool]) -> Vec<Vec3> {
    let mut cache = vec![Vec3::ZERO; texels.cache_len as usize];
    let mut known = vec![false; texels.cache_len as usize];
    for (r, &entry) in texels.receivers.cache_index.iter().enumerate() {
        if valid[r] || matches!(texels.receivers.kinds[r], ReceiverKind::Vertex { .. }) {
            cache[entry as usize] = values[r];
            known[entry as usize] = true;
        }
    }
    for lightmap in &texels.lightmaps {
        let range = lightmap.cache_offset as usize..(lightmap.cache_offset + lightmap.width * lightmap.height) as usize;
        dilate(lightmap.width as usize, lightmap.height as usize, &mut cache[range.clone()], &mut known[range]);
    }
    cache
}

/// Which emission an outgoing-radiance cache holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Emission {
    /// None: one more bounce of reflected light.
    Without,
    /// What the direction bundles carry (emitters sampled as lights reach
    /// the receivers through the direct light instead).
    Bundled,
    /// All of it: the light a surface sends out, as a viewer shows it.
    All,
}

/// The radiance cache for the bundle pass: outgoing radiance
/// `Le + ρ/π · E` per entry (emission alone when `irradiance` is `None`),
/// Le being the emission the bundles carry.
pub fn radiance_cache(texels: &TexelData, irradiance: Option<&Resolved>) -> Vec<[f32; 4]> {
    outgoing_cache(texels, Emission::Bundled, irradiance)
}

/// The radiance cache of one bounce: the reflected part `ρ/π · E` alone,
/// for passes that carry the light of a single bounce.
pub fn reflected_cache(texels: &TexelData, irradiance: &Resolved) -> Vec<[f32; 4]> {
    outgoing_cache(texels, Emission::Without, Some(irradiance))
}

/// The outgoing radiance `Le + ρ/π · E` per entry with all of Le, sampled
/// emitters included: what the baked glTF shows.
pub fn outgoing_radiance(texels: &TexelData, irradiance: &Resolved) -> Vec<[f32; 4]> {
    outgoing_cache(texels, Emission::All, Some(irradiance))
}

fn outgoing_cache(texels: &TexelData, emission: Emission, irradiance: Option<&Resolved>) -> Vec<[f32; 4]> {
    let receivers = &texels.receivers;
    // The atlas check carries diffuse reflection in the atlas instead.
    let reflects = !texels.diffuse_through_atlas || matches!(emission, Emission::All);
    let outgoing: Vec<Vec3> = (0..receivers.len())
        .map(|r| {
            let reflected = irradiance
                .filter(|_| reflects)
                .map_or(Vec3::ZERO, |e| receivers.albedo[r] * e.irradiance[r] / std::f32::consts::PI);
            reflected
                + match emission {
                    Emission::Without => Vec3::ZERO,
                    Emission::Bundled => receivers.bundled_emission[r],
                    Emission::All => receivers.emission[r],
                }
        })
        .collect();
    let valid: Vec<bool> = match irradiance {
        Some(e) => e.invalid.iter().map(|&i| !i).collect(),
        None => vec![true; receivers.len()],
    };
    spread_over_cache(texels, &outgoing, &valid).into_iter().map(|v| v.extend(0.0).to_array()).collect()
}

/// The final lightmaps: irradiance per texel, row-major, dilated past the
/// charts and over invalid texels.
pub fn lightmap_images(texels: &TexelData, resolved: &Resolved) -> Vec<Vec<Vec3>> {
    let valid: Vec<bool> = resolved.invalid.iter().map(|&i| !i).collect();
    let cache = spread_over_cache(texels, &resolved.irradiance, &valid);
    texels
        .lightmaps
        .iter()
        .map(|l| cache[l.cache_offset as usize..(l.cache_offset + l.width * l.height) as usize].to_vec())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dilation_fills_from_known_neighbours() {
        let mut values = vec![Vec3::ZERO; 9];
        let mut known = vec![false; 9];
        values[0] = Vec3::splat(2.0);
        known[0] = true;
        values[8] = Vec3::splat(4.0);
        known[8] = true;
        dilate(3, 3, &mut values, &mut known);
        assert!(known.iter().all(|&k| k));
        assert_eq!(values[4], Vec3::splat(3.0));
        assert_eq!(values[1], Vec3::splat(2.0));
    }

    #[test]
    fn resolve_weights_sums_and_counts_back_faces() {
        let sums = PassSums {
            sums: vec![[1.0, 2.0, 0.0, 3.0], [1.0, 2.0, 0.0, 0.0]],
            weight: std::f32::consts::TAU / 4.0,
            cosine_weights: Some(vec![0.0, 0.5]),
            samples: 4,
            moments: None,
        };
        let resolved = sums.resolve();
        assert!((resolved.irradiance[0].x - std::f32::consts::TAU / 4.0).abs() < 1e-6, "no weight: 2π/N");
        assert_eq!(resolved.irradiance[1], Vec3::new(2.0, 4.0, 0.0), "sum over the cosine weight");
        assert!(resolved.invalid[0] && !resolved.invalid[1]);
    }
}
