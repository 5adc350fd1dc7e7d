//! What escaped rays see: a uniform sky, or an equirectangular environment
//! map.
//!
//! **Equirectangular convention** (+Y up, as glTF): longitude 0 at −Z,
//! growing towards +X; a direction `d` maps to `u = ½ + atan2(d.x, −d.z) /
//! 2π`, `v = acos(d.y) / π`, so row 0 of the image is straight up. The
//! rotation turns the map about +Y (positive: counter-clockwise seen from
//! above), and the intensity scales it.
//!
//! **Filtering.** One bundle direction stands for a solid angle of 2π/N of
//! each hemisphere, so the radiance it carries is the map averaged over a
//! cap of that solid angle around it (a fixed, stratified set of points in
//! the cap), not a point sample that could alias a small bright sun in the
//! map into a few texels.

use std::path::Path;

use glam::{Quat, Vec3};

use crate::directions::cone_directions;
use crate::error::{BakeError, Result};

/// An environment map decoded to linear RGB.
#[derive(Debug, Clone)]
pub struct EnvironmentMap {
    pub width: usize,
    pub height: usize,
    pub texels: Vec<Vec3>,
    /// Radians about +Y.
    pub rotation: f32,
    pub intensity: f32,
}

/// The sky of a bake.
#[derive(Debug, Clone)]
pub enum Sky {
    Uniform(Vec3),
    Map(EnvironmentMap),
}

impl EnvironmentMap {
    /// Reads an equirectangular OpenEXR (its first RGB(A) layer).
    pub fn load(path: &Path, rotation_degrees: f32, intensity: f32) -> Result<Self> {
        let image = exr::prelude::read_first_rgba_layer_from_file(
            path,
            |resolution, _| {
                (resolution.width(), resolution.height(), vec![Vec3::ZERO; resolution.width() * resolution.height()])
            },
            |(width, _, texels), position, (r, g, b, _a): (f32, f32, f32, f32)| {
                texels[position.y() * *width + position.x()] = Vec3::new(r, g, b);
            },
        )
        .map_err(|e| BakeError::InvalidSetting { setting: "--sky-map", problem: format!("{}: {e}", path.display()) })?;
        let (width, height, texels) = image.layer_data.channel_data.pixels;
        if texels.iter().any(|t| !t.is_finite() || t.min_element() < 0.0) {
            return Err(BakeError::InvalidSetting {
                setting: "--sky-map",
                problem: format!("{}: has negative or non-finite texels", path.display()),
            });
        }
        if !(intensity.is_finite() && intensity >= 0.0 && rotation_degrees.is_finite()) {
            return Err(BakeError::InvalidSetting {
                setting: "--sky-intensity",
                problem: "must be finite and non-negative".into(),
            });
        }
        Ok(EnvironmentMap { width, height, texels, rotation: rotation_degrees.to_radians(), intensity })
    }

    /// Bilinear lookup in direction `d` (unit).
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        let d = Quat::from_rotation_y(-self.rotation) * d;
        let u = 0.5 + d.x.atan2(-d.z) / std::f32::consts::TAU;
        let v = d.y.clamp(-1.0, 1.0).acos() / std::f32::consts::PI;
        let x = u * self.width as f32 - 0.5;
        let y = (v * self.height as f32 - 0.5).clamp(0.0, (self.height - 1) as f32);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let texel = |xi: i64, yi: i64| {
            let xi = xi.rem_euclid(self.width as i64) as usize;
            let yi = (yi.max(0) as usize).min(self.height - 1);
            self.texels[yi * self.width + xi]
        };
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = texel(x0, y0).lerp(texel(x0 + 1, y0), fx);
        let bottom = texel(x0, y0 + 1).lerp(texel(x0 + 1, y0 + 1), fx);
        top.lerp(bottom, fy) * self.intensity
    }
}

const CAP_SAMPLES: u32 = 64;

impl Sky {
    /// The radiance seen along `d`, averaged over the cap of `solid_angle`
    /// steradians around it (a point lookup for 0).
    pub fn radiance(&self, d: Vec3, solid_angle: f32) -> Vec3 {
        match self {
            Sky::Uniform(l) => *l,
            Sky::Map(map) if solid_angle <= 0.0 => map.lookup(d),
            Sky::Map(map) => {
                let cos_max = (1.0 - solid_angle / std::f32::consts::TAU).clamp(-1.0, 1.0);
                cone_directions(d, cos_max.acos(), CAP_SAMPLES).into_iter().map(|s| map.lookup(s)).sum::<Vec3>()
                    / CAP_SAMPLES as f32
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equirect_convention_puts_row_zero_up_and_minus_z_at_the_centre() {
        let (width, height) = (8, 4);
        let texels = (0..width * height).map(|i| Vec3::new((i % width) as f32, (i / width) as f32, 0.0)).collect();
        let map = EnvironmentMap { width, height, texels, rotation: 0.0, intensity: 1.0 };
        assert!(map.lookup(Vec3::Y).y < 0.01, "up is row 0");
        assert!(map.lookup(Vec3::NEG_Y).y > 2.99, "down is the last row");
        assert!((map.lookup(Vec3::NEG_Z).x - 3.5).abs() < 1e-4, "−Z is the middle column");
        let rotated = EnvironmentMap { rotation: std::f32::consts::FRAC_PI_2, ..map.clone() };
        assert!((rotated.lookup(Vec3::NEG_X).x - map.lookup(Vec3::NEG_Z).x).abs() < 1e-3);
    }
}
