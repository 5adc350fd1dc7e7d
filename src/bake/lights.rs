//! The punctual lights of a bake and how each backend traces them.
//!
//! Directional lights are traced as one bundle toward the light, or
//! `sun_samples` bundles spread over its disc when it has an angle; each
//! bundle carries its share of the illuminance. Point and spot lights are
//! six perspective bundles each, one per cube face from the light. The
//! ray-bundle tracer turns these into pass templates ([`light_templates`]);
//! the CPU tracer casts shadow rays along the same cone directions.

use glam::Vec3;

use crate::bake::settings::BakeSettings;
use crate::bake::texels::TexelData;
use crate::directions::{cone_directions, screen_basis};
use crate::gpu::interface::{BundlePush, LightParams};
use crate::gpu::shared;
use crate::scene::{LightKind, PunctualLight, Scene};

/// The six cube faces of a point light, in the order the shaders number
/// them: +X, −X, +Y, −Y, +Z, −Z.
const CUBE_FACES: [Vec3; 6] = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z];

/// The scene's lights and the `--sun`s, in that order.
pub fn bake_lights(scene: &Scene, settings: &BakeSettings) -> Vec<PunctualLight> {
    let mut lights = scene.lights.clone();
    lights.extend(settings.suns.iter().cloned());
    lights
}

/// The directions toward a directional light that its bundles (or shadow
/// rays) take: its centre, or samples over its disc.
pub fn sun_directions(light: &PunctualLight, settings: &BakeSettings) -> Vec<Vec3> {
    let samples = if settings.sun_angle > 0.0 { settings.sun_samples } else { 1 };
    cone_directions(-light.direction, 0.5 * settings.sun_angle.to_radians(), samples)
}

/// A point or spot light as the gathers read it.
pub fn light_params(light: &PunctualLight) -> LightParams {
    let (cos_outer, cos_inner) = match light.kind {
        LightKind::Spot { inner_cone_angle, outer_cone_angle } => (outer_cone_angle.cos(), inner_cone_angle.cos()),
        _ => (-2.0, -2.0),
    };
    LightParams {
        position_range: light.position.extend(light.range.unwrap_or(0.0)).to_array(),
        direction_cos_outer: light.direction.extend(cos_outer).to_array(),
        intensity_cos_inner: light.intensity.extend(cos_inner).to_array(),
    }
}

/// The point and spot lights, in the order the lights buffer holds them.
pub fn point_lights(lights: &[PunctualLight]) -> Vec<&PunctualLight> {
    lights.iter().filter(|l| l.kind != LightKind::Directional).collect()
}

/// `push` turned to look along `d`.
pub fn oriented(d: Vec3, push: BundlePush) -> BundlePush {
    let (u, v) = screen_basis(d);
    BundlePush {
        axis_u: u.extend(0.0).to_array(),
        axis_v: v.extend(0.0).to_array(),
        axis_d: d.extend(0.0).to_array(),
        ..push
    }
}

/// The bundle passes of direct light: one per directional-light sample,
/// then six cube faces per point light, each from `template`.
pub fn light_templates(
    lights: &[PunctualLight],
    texels: &TexelData,
    settings: &BakeSettings,
    template: BundlePush,
) -> Vec<BundlePush> {
    // Probes weigh every pass by 2π/N at resolve; light.w undoes that.
    let probe_scale = settings.directions as f32 / std::f32::consts::TAU;
    let mut templates = Vec::new();
    for light in lights.iter().filter(|l| l.kind == LightKind::Directional) {
        let cone = sun_directions(light, settings);
        let weight = 1.0 / cone.len() as f32;
        for d in cone {
            let light = (light.intensity * weight).extend(probe_scale).to_array();
            templates.push(oriented(d, BundlePush { light, mode: shared::MODE_DIRECTIONAL, ..template }));
        }
    }
    for (index, light) in point_lights(lights).iter().enumerate() {
        let far = (light.position - texels.center).length() + texels.radius;
        for (face, &d) in CUBE_FACES.iter().enumerate() {
            templates.push(oriented(
                d,
                BundlePush {
                    center_radius: light.position.extend(far).to_array(),
                    light: [1.0, 1.0, 1.0, probe_scale],
                    direction_index: (index * 6 + face) as u32,
                    mode: shared::MODE_POINT_FACE,
                    ..template
                },
            ));
        }
    }
    templates
}
