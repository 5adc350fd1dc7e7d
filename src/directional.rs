//! Directional lightmaps (`--directional sh1`): besides irradiance, each
//! lightmap texel keeps the L0 and L1 real spherical-harmonic coefficients
//! of the radiance arriving over its geometric hemisphere (zero below it),
//! so that a runtime can light a normal-mapped surface with the baked light.
//!
//! Ray bundles give them almost free: every direction of a pass is known,
//! so each receiver sums the radiance it meets and that radiance times its
//! direction ([`crate::bake::resolve::RadianceMoments`]), normalized as its
//! irradiance is. The light passes add each light's irradiance vector.
//!
//! `docs/directional.md` is the convention a runtime mirrors: channels,
//! basis, and the two decodes below in GLSL.

use glam::Vec3;

use crate::bake::resolve::{lightmap_images, RadianceMoments, Resolved};
use crate::bake::texels::TexelData;
use crate::bake::LightmapImage;

/// Y₀₀, the constant real SH basis function.
pub const SH_Y00: f32 = 0.282_094_8;
/// The L1 basis functions' factor: Y₁₋₁ = y·c, Y₁₀ = z·c, Y₁₁ = x·c.
pub const SH_Y1: f32 = 0.488_602_5;
/// The EXR layers of a directional lightmap, in [`Sh1`] order.
pub const SH1_LAYERS: [&str; 4] = ["L0.", "L1x.", "L1y.", "L1z."];

/// One texel's coefficients per colour channel: `l0` = ∫ L Y₀₀ dω and
/// `l1` = ∫ L Y₁ dω for the world axes x, y, z (that is Y₁₁, Y₁₋₁, Y₁₀).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sh1 {
    pub l0: Vec3,
    pub l1: [Vec3; 3],
}

impl Sh1 {
    pub fn from_moments(m: &RadianceMoments) -> Self {
        Sh1 { l0: m.total * SH_Y00, l1: [m.x * SH_Y1, m.y * SH_Y1, m.z * SH_Y1] }
    }

    fn moments(&self) -> (Vec3, [Vec3; 3]) {
        (self.l0 / SH_Y00, self.l1.map(|c| c / SH_Y1))
    }

    /// The standard decode, for any normal: the SH irradiance
    /// π·L₀·Y₀₀ + (2π/3)·Σ L₁ₘ·Y₁ₘ(n). Exact for light spread evenly over
    /// the hemisphere, it reads a sun 25% low along its direction.
    pub fn irradiance_linear(&self, n: Vec3) -> Vec3 {
        let dot = self.l1[0] * n.x + self.l1[1] * n.y + self.l1[2] * n.z;
        self.l0 * (std::f32::consts::PI * SH_Y00) + dot * (std::f32::consts::TAU / 3.0 * SH_Y1)
    }

    /// The hemisphere decode, for a normal `n` tilted from the geometric
    /// normal `geometric` the texel was baked with: per channel
    /// E(n) = n·V + (A − |V|)·(1 − n·n_g)/2, with A = L₀/Y₀₀ and
    /// V = L₁/Y₁ the radiance's total and irradiance vector. n·V is exact
    /// for all light above both horizons (a sun, say); the second term
    /// adds back what a tilt gains near the horizon, the light that is not
    /// in V's direction (exact for an even sky).
    pub fn irradiance_hemisphere(&self, n: Vec3, geometric: Vec3) -> Vec3 {
        let (total, vector) = self.moments();
        let along = vector[0] * n.x + vector[1] * n.y + vector[2] * n.z;
        let length = (vector[0] * vector[0] + vector[1] * vector[1] + vector[2] * vector[2]).map(f32::sqrt);
        let spread = (total - length).max(Vec3::ZERO);
        (along + spread * (0.5 * (1.0 - n.dot(geometric)))).max(Vec3::ZERO)
    }
}

/// The SH coefficients per receiver.
pub fn receiver_sh1(moments: &[RadianceMoments]) -> Vec<Sh1> {
    moments.iter().map(Sh1::from_moments).collect()
}

/// The four layers of every directional lightmap (L0, L1x, L1y, L1z),
/// dilated as the irradiance is; `None` when the bake is not directional.
pub fn sh1_lightmaps(texels: &TexelData, resolved: &Resolved) -> Option<Vec<[LightmapImage; 4]>> {
    let sh = receiver_sh1(resolved.moments.as_ref()?);
    let layer = |k: usize| {
        let irradiance = sh.iter().map(|c| if k == 0 { c.l0 } else { c.l1[k - 1] }).collect();
        lightmap_images(texels, &Resolved { irradiance, moments: None, ..resolved.clone() })
    };
    let [l0, x, y, z] = [0, 1, 2, 3].map(layer);
    Some(l0.into_iter().zip(x).zip(y).zip(z).map(|(((l0, x), y), z)| [l0, x, y, z]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A uniform sky L over the hemisphere of +z plus a sun of E⊥ along
    /// `sun`: the exact irradiance at a tilted normal, whose hemisphere
    /// is cut by the plane's (quadrature over the sphere).
    fn exact(sky: f32, sun_lux: f32, sun: Vec3, n: Vec3) -> f32 {
        let e = crate::directions::hemisphere_quadrature(400, |w| sky * n.dot(w).max(0.0)) as f32;
        e + sun_lux * n.dot(sun).max(0.0)
    }

    #[test]
    fn the_hemisphere_decode_reconstructs_sun_and_sky_at_a_30_degree_tilt() {
        let (sky, sun_lux) = (1.0, std::f32::consts::PI);
        let sun = Vec3::new(0.5, 0.3, 0.8).normalize();
        let moments = RadianceMoments::of(Vec3::splat(sun_lux), sun)
            + RadianceMoments {
                total: Vec3::splat(sky * std::f32::consts::TAU),
                z: Vec3::splat(sky * std::f32::consts::PI),
                ..RadianceMoments::default()
            };
        let sh = Sh1::from_moments(&moments);
        let up = Vec3::Z;
        assert!((sh.irradiance_hemisphere(up, up).x - exact(sky, sun_lux, sun, up)).abs() < 1e-3);
        for azimuth in [0.0f32, 90.0, 180.0, 270.0] {
            let (t, a) = (30f32.to_radians(), azimuth.to_radians());
            let n = Vec3::new(t.sin() * a.cos(), t.sin() * a.sin(), t.cos());
            let e = exact(sky, sun_lux, sun, n);
            let hemisphere = sh.irradiance_hemisphere(n, up).x;
            assert!((hemisphere / e - 1.0).abs() < 0.015, "azimuth {azimuth}: {hemisphere} against {e}");
        }
        // The linear decode is exact for the sky alone.
        let sky_only = Sh1::from_moments(&RadianceMoments {
            total: Vec3::splat(std::f32::consts::TAU),
            z: Vec3::splat(std::f32::consts::PI),
            ..RadianceMoments::default()
        });
        let n = Vec3::new(0.5, 0.0, 0.75f32.sqrt());
        assert!((sky_only.irradiance_linear(n).x / exact(1.0, 0.0, sun, n) - 1.0).abs() < 1e-3);
    }
}
