//! The punctual lights of a bake and how each backend traces them.
//!
//! Directional lights are traced as `sun_samples` bundles, spread over the
//! light's disc when it has an angle, all toward it when it has none; each
//! bundle carries its share of the illuminance, and the ray-bundle tracer
//! turns each one's ray grid and moves it by a random sub-ray offset, as it
//! does the directions', so that a shadow edge is the average of that many
//! grids (antialiased) rather than the steps of one. The CPU tracer's
//! shadow rays start at the samples themselves, so a sharp sun takes one
//! ray there. Point and spot lights are
//! cubes of six perspective bundles, one per face from the light:
//! `point_light_samples` cubes each, every one turned by its own random
//! rotation and carrying its share of the intensity, so that a hard
//! shadow edge is the average of that many ray grids rather than the
//! steps of one grid held square to the scene's axes ([`light_cubes`]).
//! Emitter samples ([`crate::bake::emitters`]) are one cube each, turned
//! about the cube axis nearest their surface's normal (their many
//! positions already spread the grids), less the faces wholly behind
//! their surface. The ray-bundle tracer turns these into pass templates
//! ([`light_templates`]); the CPU tracer casts shadow rays along the same
//! cone directions, and to the point lights themselves.

use glam::{Quat, Vec2, Vec3};

use crate::bake::screen::windowed_to;
use crate::bake::settings::BakeSettings;
use crate::bake::texels::TexelData;
use crate::directions::{cone_directions, light_cube_rotations, screen_basis};
use crate::gpu::interface::{BundlePush, LightParams};
use crate::gpu::shared;
use crate::scene::{EmitterPatch, LightKind, PunctualLight, Scene};

/// The six cube faces of a point light, in the order the shaders number
/// them: +X, −X, +Y, −Y, +Z, −Z.
const CUBE_FACES: [Vec3; 6] = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z];

/// The scene's lights, the `--sun`s and the emitter samples, in that
/// order.
pub fn bake_lights(scene: &Scene, settings: &BakeSettings, emitter_samples: Vec<PunctualLight>) -> Vec<PunctualLight> {
    let mut lights = scene.lights.clone();
    lights.extend(settings.suns.iter().cloned());
    lights.extend(emitter_samples);
    lights
}

/// The irradiance per unit intensity that a point, spot or emitter-sample
/// light gives, unshadowed, at `point` with normal `normal`: the normal's
/// dot product with [`light_irradiance_vector`].
pub fn light_irradiance(light: &PunctualLight, point: Vec3, normal: Vec3) -> f32 {
    light_irradiance_vector(light, point, normal).dot(normal).max(0.0)
}

/// The irradiance vector per unit intensity of a point, spot or
/// emitter-sample light, unshadowed, at `point` whose hemisphere is that of
/// `normal` (as `light_irradiance_vector` in `glsl/lights.glsl`): toward
/// the light, the glTF inverse square, range window and spot cone; for an
/// emitter sample, its weight times its patch's irradiance vector (that of
/// its one or two triangles), clipped to the receiver's hemisphere
/// ([`triangle_irradiance_vector`]).
pub fn light_irradiance_vector(light: &PunctualLight, point: Vec3, normal: Vec3) -> Vec3 {
    let to_point = point - light.position;
    let distance_squared = to_point.length_squared();
    if let LightKind::EmitterSample { patch, weight } = light.kind {
        // In front of the sample, which sits just off its patch's plane:
        // a receiver on that plane gets nothing.
        if light.direction.dot(to_point) <= 0.0 {
            return Vec3::ZERO;
        }
        return weight * patch.triangles().map(|t| triangle_irradiance_vector(point, normal, t)).sum::<Vec3>();
    }
    let window = light.range.map_or(1.0, |r| (1.0 - (distance_squared / (r * r)).powi(2)).clamp(0.0, 1.0));
    let cone = match light.kind {
        LightKind::Spot { inner_cone_angle, outer_cone_angle } => {
            let cd = light.direction.dot(to_point) / distance_squared.sqrt();
            let (ci, co) = (inner_cone_angle.cos(), outer_cone_angle.cos());
            let t = ((cd - co) / (ci - co).max(1e-3)).clamp(0.0, 1.0);
            t * t
        }
        _ => 1.0,
    };
    -to_point / distance_squared.sqrt() * (window * cone / distance_squared)
}

/// ∫ cos θ_e cos θ_r / r² dA over the triangle `corners`, seen from `point`
/// with normal `normal`: the irradiance a unit-radiance triangle gives,
/// unshadowed, `normal` · [`triangle_irradiance_vector`].
pub fn triangle_irradiance(point: Vec3, normal: Vec3, corners: [Vec3; 3]) -> f32 {
    triangle_irradiance_vector(point, normal, corners).dot(normal)
}

/// The irradiance vector ∫ ω cos θ_e / r² dA of a unit-radiance triangle
/// seen from `point`, its part in the hemisphere of `normal`: Lambert's
/// formula, ½ Σ γ_k ĉ_k over the edges of the triangle clipped to the
/// hemisphere, exact however near, oriented so that its irradiance
/// `normal` · Φ is positive.
pub fn triangle_irradiance_vector(point: Vec3, normal: Vec3, corners: [Vec3; 3]) -> Vec3 {
    let mut clipped = [Vec3::ZERO; 4];
    let mut count = 0;
    for k in 0..3 {
        let (a, b) = (corners[k] - point, corners[(k + 1) % 3] - point);
        let (da, db) = (a.dot(normal), b.dot(normal));
        if da >= 0.0 {
            clipped[count] = a;
            count += 1;
        }
        if (da >= 0.0) != (db >= 0.0) {
            clipped[count] = a + (b - a) * (da / (da - db));
            count += 1;
        }
    }
    let mut sum = Vec3::ZERO;
    for k in 0..count {
        let (a, b) = (clipped[k].normalize_or_zero(), clipped[(k + 1) % count].normalize_or_zero());
        let c = a.cross(b);
        let length = c.length();
        if length > 1e-7 {
            sum += c * (length.atan2(a.dot(b)) / length);
        }
    }
    if sum.dot(normal) < 0.0 {
        -0.5 * sum
    } else {
        0.5 * sum
    }
}

/// Whether any direction of the cube face with screen axes `u`, `v` and
/// view axis `d` leaves the light on the side it shines to: all do for a
/// point light; for a spot light, those within its outer cone, where the
/// cone reaches within a face's half-diagonal (54.7°) of the face's axis;
/// for an emitter sample, those in front of its surface.
fn face_lit(light: &PunctualLight, [u, v, d]: [Vec3; 3]) -> bool {
    let n = light.direction;
    match light.kind {
        LightKind::Spot { outer_cone_angle, .. } => {
            let half_diagonal = (1.0f32 / 3f32.sqrt()).acos();
            n.dot(d).clamp(-1.0, 1.0).acos() < outer_cone_angle + half_diagonal + 1e-3
        }
        LightKind::EmitterSample { .. } => n.dot(d) + n.dot(u).abs() + n.dot(v).abs() > 0.0,
        _ => true,
    }
}

/// One cube of light passes of a point light: the axes its faces look
/// along (±x, ±y, ±z), and the share of the light's intensity it carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightCube {
    pub axes: [Vec3; 3],
    pub share: f32,
}

impl LightCube {
    pub fn turned(rotation: Quat, share: f32) -> LightCube {
        let (x, y) = (rotation * Vec3::X, rotation * Vec3::Y);
        LightCube { axes: [x, y, x.cross(y)], share }
    }

    /// Face `face`'s screen axes and view axis: those of the unturned face
    /// ([`oriented`]), each a signed unit axis, turned with the cube. So
    /// that every face of the cube meets its neighbours exactly, each is
    /// one of the cube's axes with its sign flipped at most (no rounding),
    /// as the gathers' `light_cube_face` reads them.
    pub fn face_axes(&self, face: usize) -> [Vec3; 3] {
        let d = CUBE_FACES[face];
        let (u, v) = screen_basis(d);
        [u, v, d].map(|w| self.axes[0] * w.x + self.axes[1] * w.y + self.axes[2] * w.z)
    }

    /// The face that the offset `rel` from the light falls in, as
    /// `light_cube_face` in glsl/lights.glsl reads it.
    #[cfg(test)]
    pub fn face_of(&self, rel: Vec3) -> usize {
        let q = Vec3::new(rel.dot(self.axes[0]), rel.dot(self.axes[1]), rel.dot(self.axes[0].cross(self.axes[1])));
        let a = q.abs();
        let (axis, positive) = if a.x >= a.y && a.x >= a.z {
            (0, q.x >= 0.0)
        } else if a.y >= a.z {
            (1, q.y >= 0.0)
        } else {
            (2, q.z >= 0.0)
        };
        2 * axis + usize::from(!positive)
    }
}

/// The cubes of each of `lights`' point and spot lights and emitter
/// samples, in the order the lights buffer holds them: the first of them
/// the `first`-th light the buffer holds. Without grid jitter, one square
/// cube each.
pub fn light_cubes<'l>(
    lights: &'l [PunctualLight],
    settings: &BakeSettings,
    first: usize,
) -> Vec<(&'l PunctualLight, LightCube)> {
    let mut cubes = Vec::new();
    for (index, light) in point_lights(lights).into_iter().enumerate() {
        if !settings.jittered_grids {
            cubes.push((light, LightCube::turned(Quat::IDENTITY, 1.0)));
            continue;
        }
        let (count, about) = match light.kind {
            LightKind::EmitterSample { .. } => (1, Some(light.direction)),
            _ => (settings.point_light_samples, None),
        };
        let share = 1.0 / count as f32;
        let rotations = light_cube_rotations(count, settings.seed, (first + index) as u32, about);
        cubes.extend(rotations.into_iter().map(|r| (light, LightCube::turned(r, share))));
    }
    cubes
}

/// The directions toward a directional light that its shadow rays take:
/// its centre, or samples over its disc.
pub fn sun_directions(light: &PunctualLight, settings: &BakeSettings) -> Vec<Vec3> {
    let samples = if settings.sun_angle > 0.0 { settings.sun_samples } else { 1 };
    cone_directions(-light.direction, 0.5 * settings.sun_angle.to_radians(), samples)
}

/// The directions of a directional light's bundles: `sun_samples` of them,
/// over its disc, or all its centre when it has no angle.
pub fn sun_bundle_directions(light: &PunctualLight, settings: &BakeSettings) -> Vec<Vec3> {
    let cone = sun_directions(light, settings);
    cone.iter().copied().cycle().take(cone.len().max(settings.sun_samples as usize)).collect()
}

/// One cube of a point or spot light as the gathers read it.
pub fn light_params(light: &PunctualLight, cube: &LightCube) -> LightParams {
    let (cos_outer, cos_inner) = match light.kind {
        LightKind::Spot { inner_cone_angle, outer_cone_angle } => (outer_cone_angle.cos(), inner_cone_angle.cos()),
        _ => (-2.0, -2.0),
    };
    // A punctual light has no patch: weight 0 tells the shaders.
    let (patch, weight) = match light.kind {
        LightKind::EmitterSample { patch, weight } => (patch, weight),
        _ => (EmitterPatch::triangle([Vec3::ZERO; 3]), 0.0),
    };
    let corners = patch.corners;
    LightParams {
        position_range: light.position.extend(light.range.unwrap_or(0.0)).to_array(),
        direction_cos_outer: light.direction.extend(cos_outer).to_array(),
        intensity_cos_inner: (light.intensity * cube.share).extend(cos_inner).to_array(),
        emitter_corner_weight: corners[0].extend(weight).to_array(),
        emitter_corner_area: corners[1].extend(weight * patch.area()).to_array(),
        emitter_corner: corners[2].extend(if patch.parallelogram { 1.0 } else { 0.0 }).to_array(),
        cube_x: cube.axes[0].extend(0.0).to_array(),
        cube_y: cube.axes[1].extend(0.0).to_array(),
    }
}

/// The point and spot lights and emitter samples, in the order the
/// lights buffer holds them.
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

/// Whether the emitter samples among `lights` trace at the light bundles'
/// resolution: where their count times `light_resolution_scale`² is at
/// most the bake's `directions`: the rays of their passes (five faces
/// each) then come to at most five times those of a bounce's direction
/// passes (a light pass keeps one depth per ray, and no list). Emitter
/// samples may be many and their shadows are soft, and a light pass costs
/// its rays: the Cornell box's lamp (48 samples, 240 passes, 432 against the
/// default 512 directions) is sharper for it at no cost to measure;
/// `vr-gallery`'s strips (320 samples, 2 880) took 299 s to bake against
/// 175 s, and came no nearer the texel-major baker (BENCHMARKS, rounds
/// twenty-two and twenty-three).
pub fn fine_emitter_samples(lights: &[PunctualLight], settings: &BakeSettings) -> bool {
    let samples = lights.iter().filter(|l| matches!(l.kind, LightKind::EmitterSample { .. })).count() as u64;
    samples > 0 && samples * u64::from(settings.light_resolution_scale).pow(2) <= u64::from(settings.directions)
}

/// The rays on a side of the passes of `lights`' emitter samples: the light
/// bundles' `fine_resolution` where [`fine_emitter_samples`] says, else the
/// directions' `resolution`; 0 where there are none. [`light_templates`]
/// traces them so, and `bake.json` reports it.
pub fn emitter_bundle_resolution(
    lights: &[PunctualLight],
    settings: &BakeSettings,
    resolution: u32,
    fine_resolution: u32,
) -> u32 {
    if !lights.iter().any(|l| matches!(l.kind, LightKind::EmitterSample { .. })) {
        0
    } else if fine_emitter_samples(lights, settings) {
        fine_resolution
    } else {
        resolution
    }
}

/// Whether any of `lights` traces its passes at the light bundles'
/// resolution ([`light_templates`]): suns, point and spot lights, and
/// emitter samples where [`fine_emitter_samples`] says.
pub fn fine_light_passes(lights: &[PunctualLight], settings: &BakeSettings) -> bool {
    lights.iter().any(|l| matches!(l.kind, LightKind::Directional | LightKind::Point | LightKind::Spot { .. }))
        || fine_emitter_samples(lights, settings)
}

/// The bundle passes of direct light: one per directional-light bundle
/// (not yet turned), then the lit faces of each point light's cubes, each
/// from `template`, their lights named from the `first`-th light the
/// lights buffer holds ([`light_cubes`]). Suns' bundles and point and spot
/// lights' faces have `fine_resolution` rays on a side, emitter samples'
/// too where [`fine_emitter_samples`] says, else `template`'s.
pub fn light_templates(
    lights: &[PunctualLight],
    texels: &TexelData,
    settings: &BakeSettings,
    template: BundlePush,
    fine_resolution: u32,
    first: usize,
) -> Vec<BundlePush> {
    // Suns and point and spot lights cast hard shadows, whose edges show
    // the rays of their bundles; an emitter's samples spread over its
    // area, and may be many.
    let at = |resolution: u32| BundlePush { virtual_resolution: resolution, tile_extent: [resolution; 2], ..template };
    let fine = at(fine_resolution);
    let emitter_template =
        at(emitter_bundle_resolution(lights, settings, template.virtual_resolution, fine_resolution));
    // Probes weigh every pass by 2π/N at resolve; light.w undoes that.
    let probe_scale = settings.directions as f32 / std::f32::consts::TAU;
    let mut templates = Vec::new();
    for light in lights.iter().filter(|l| l.kind == LightKind::Directional) {
        let cone = sun_bundle_directions(light, settings);
        let weight = 1.0 / cone.len() as f32;
        for d in cone {
            let light = (light.intensity * weight).extend(probe_scale).to_array();
            templates.push(oriented(
                d,
                BundlePush {
                    light,
                    mode: shared::MODE_DIRECTIONAL | template.mode & shared::MODE_FLAG_DIRECTIONAL,
                    ..fine
                },
            ));
        }
    }
    for (index, (light, cube)) in light_cubes(lights, settings, first).into_iter().enumerate() {
        let far = (light.position - texels.center).length() + texels.radius;
        let emitter = matches!(light.kind, LightKind::EmitterSample { .. });
        for (face, [u, v, d]) in (0..6).map(|f| (f, cube.face_axes(f))).filter(|(_, axes)| face_lit(light, *axes)) {
            let face = BundlePush {
                axis_u: u.extend(0.0).to_array(),
                axis_v: v.extend(0.0).to_array(),
                axis_d: d.extend(0.0).to_array(),
                center_radius: light.position.extend(far).to_array(),
                light: [1.0, 1.0, 1.0, probe_scale],
                direction_index: ((first + index) * 6 + face) as u32,
                mode: shared::MODE_POINT_FACE | template.mode & shared::MODE_FLAG_DIRECTIONAL,
                ..if emitter { emitter_template } else { fine }
            };
            templates.push(if emitter { in_front_window(light.direction, face) } else { face });
        }
    }
    templates
}

/// The cube face `face` (its whole virtual screen) narrowed to the window
/// of the rays x·u + y·v + d, (x, y) ∈ [−1, 1]², that leave an emitter
/// sample in front of its surface (normal · ray > 0), with a margin: the
/// bounds of the square clipped by that half-plane (`windowed_to`). The
/// others meet only what lies behind the sample's surface, which it does
/// not light, so the face's raster and gather skip them and light every
/// receiver as before.
fn in_front_window(normal: Vec3, face: BundlePush) -> BundlePush {
    let axis = |a: [f32; 4]| normal.dot(Vec3::from_slice(&a[..3]));
    let (a, b, c) = (axis(face.axis_u), axis(face.axis_v), axis(face.axis_d));
    let side = |p: Vec2| a * p.x + b * p.y + c;
    let corners = [Vec2::new(-1.0, -1.0), Vec2::new(1.0, -1.0), Vec2::new(1.0, 1.0), Vec2::new(-1.0, 1.0)];
    let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
    for k in 0..4 {
        let (p, q) = (corners[k], corners[(k + 1) % 4]);
        let (sp, sq) = (side(p), side(q));
        let mut take = |x: Vec2| (lo, hi) = (lo.min(x), hi.max(x));
        if sp > 0.0 {
            take(p);
        }
        if (sp > 0.0) != (sq > 0.0) {
            take(p + (q - p) * (sp / (sp - sq)));
        }
    }
    if lo.x > hi.x {
        return face;
    }
    // As point_face_screen (glsl/projection.glsl) maps a ray to the screen.
    windowed_to(face, lo * 0.5 + 0.5, hi * 0.5 + 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    #[test]
    fn emitter_samples_trace_finer_while_their_rays_stay_within_five_bounces_of_directions() {
        let sample = PunctualLight {
            name: "emitter sample".into(),
            kind: LightKind::EmitterSample { patch: EmitterPatch::triangle([Vec3::X, Vec3::Y, Vec3::Z]), weight: 1.0 },
            intensity: Vec3::ONE,
            range: None,
            position: Vec3::ZERO,
            direction: Vec3::Y,
        };
        let sun = PunctualLight { kind: LightKind::Directional, ..sample.clone() };
        let settings = BakeSettings { directions: 512, light_resolution_scale: 3, ..BakeSettings::default() };
        // The Cornell box's 48 samples: 48 · 3² = 432 rays' worth, within 512.
        let lamp = vec![sample.clone(); 48];
        assert!(fine_emitter_samples(&lamp, &settings) && fine_light_passes(&lamp, &settings));
        // 57 · 9 = 513: past it; at twice the rays, 57 · 4 = 228, within.
        let many = vec![sample; 57];
        assert!(!fine_emitter_samples(&many, &settings) && !fine_light_passes(&many, &settings));
        assert!(fine_emitter_samples(&many, &BakeSettings { light_resolution_scale: 2, ..settings.clone() }));
        // A sun traces finer whatever the samples.
        let with_sun: Vec<PunctualLight> = many.iter().cloned().chain([sun.clone()]).collect();
        assert!(!fine_emitter_samples(&with_sun, &settings) && fine_light_passes(&with_sun, &settings));
        assert!(!fine_emitter_samples(&[sun], &settings));
    }

    /// π times the corner view factor of the rectangle [0, a] × [0, b] at
    /// height h, from the foot of its corner.
    fn corner_rectangle(a: f32, b: f32, h: f32) -> f32 {
        let (ra, rb) = ((a * a + h * h).sqrt(), (b * b + h * h).sqrt());
        0.5 * (a / ra * (b / ra).atan() + b / rb * (a / rb).atan())
    }

    fn face(d: Vec3, resolution: u32) -> BundlePush {
        let push = BundlePush {
            virtual_resolution: resolution,
            tile_extent: [resolution; 2],
            mode: shared::MODE_POINT_FACE,
            ..bytemuck::Zeroable::zeroed()
        };
        oriented(d, push)
    }

    #[test]
    fn an_emitter_face_keeps_the_window_in_front_of_the_emitter() {
        // A lamp facing down: its downward face whole, a side face's lower
        // half with the margin.
        let down = in_front_window(Vec3::NEG_Y, face(Vec3::NEG_Y, 400));
        assert_eq!((down.tile_origin, down.tile_extent), ([0, 0], [400, 400]));
        let side = in_front_window(Vec3::NEG_Y, face(Vec3::X, 400));
        let extent = side.tile_extent;
        assert!(extent.contains(&400) && extent.contains(&202), "{:?} {:?}", side.tile_origin, extent);
        // Tilted: every ray in front of the surface lies in the window.
        let normal = Vec3::new(0.3, -0.8, 0.52).normalize();
        for d in CUBE_FACES {
            let (whole, window) = (face(d, 256), in_front_window(normal, face(d, 256)));
            let (u, v) = (Vec3::from_slice(&whole.axis_u[..3]), Vec3::from_slice(&whole.axis_v[..3]));
            for (i, j) in (0..256).flat_map(|i| (0..256).map(move |j| (i, j))) {
                let (x, y) = ((i as f32 + 0.5) / 128.0 - 1.0, (j as f32 + 0.5) / 128.0 - 1.0);
                if normal.dot(x * u + y * v + d) > 0.0 {
                    let inside = (0..2).all(|k| {
                        let p = [i, j][k];
                        p >= window.tile_origin[k] && p < window.tile_origin[k] + window.tile_extent[k]
                    });
                    assert!(inside, "face {d}: ray ({i}, {j}) in front of the surface, outside the window");
                }
            }
        }
    }

    #[test]
    fn a_turned_cube_s_faces_see_the_directions_the_gathers_give_them() {
        let mut turns = light_cube_rotations(4, 9, 2, None);
        turns.extend(light_cube_rotations(2, 9, 3, Some(Vec3::new(0.2, -0.9, 0.1))));
        let mut rng = Pcg64::seed_from_u64(5);
        for cube in turns.into_iter().map(|r| LightCube::turned(r, 1.0)) {
            for face in 0..6 {
                let [u, v, d] = cube.face_axes(face);
                assert!(
                    (u.cross(v) - d).length() < 1e-5 && u.dot(d).abs() < 1e-6,
                    "face {face} is not a right-handed frame"
                );
            }
            for _ in 0..2000 {
                let rel = Vec3::new(rng.random(), rng.random(), rng.random()) * 2.0 - 1.0;
                let [u, v, d] = cube.face_axes(cube.face_of(rel));
                let z = rel.dot(d);
                let (x, y) = (rel.dot(u) / z, rel.dot(v) / z);
                assert!(
                    z > 0.0 && x.abs() <= 1.0 + 1e-5 && y.abs() <= 1.0 + 1e-5,
                    "{rel} leaves its face's screen: {x}, {y}"
                );
            }
        }
    }

    #[test]
    fn a_spot_light_s_cubes_keep_the_faces_its_cone_reaches() {
        let direction = Vec3::new(0.3, -1.0, 0.2).normalize();
        let outer = 0.35f32;
        let spot = PunctualLight {
            name: "spot".into(),
            kind: LightKind::Spot { inner_cone_angle: 0.2, outer_cone_angle: outer },
            intensity: Vec3::ONE,
            range: None,
            position: Vec3::ZERO,
            direction,
        };
        let mut rng = Pcg64::seed_from_u64(8);
        let (mut kept, mut faces) = (0, 0);
        for cube in light_cube_rotations(16, 5, 0, None).into_iter().map(|r| LightCube::turned(r, 1.0)) {
            let lit: Vec<bool> = (0..6).map(|f| face_lit(&spot, cube.face_axes(f))).collect();
            (kept, faces) = (kept + lit.iter().filter(|&&l| l).count(), faces + 6);
            for _ in 0..500 {
                // A direction in the cone, in the face the gathers give it.
                let w = Vec3::new(rng.random(), rng.random(), rng.random()) * 2.0 - 1.0;
                let ray = (direction
                    + w.reject_from(direction).normalize_or_zero() * (outer * rng.random::<f32>()).tan())
                .normalize();
                assert!(lit[cube.face_of(ray)], "a ray in the cone falls in an unlit face");
            }
        }
        assert!(kept < faces / 2, "{kept} of {faces} faces kept");
    }

    #[test]
    fn an_emitter_sample_s_turned_cube_keeps_a_face_square_to_its_surface() {
        let normal = Vec3::new(0.1, -0.95, 0.2).normalize();
        for turn in light_cube_rotations(8, 4, 0, Some(normal)) {
            let cube = LightCube::turned(turn, 1.0);
            assert!((cube.face_axes(3)[2] - Vec3::NEG_Y).length() < 1e-6, "{:?}", cube.face_axes(3));
        }
    }

    #[test]
    fn triangle_irradiance_matches_the_rectangle_view_factor() {
        let (a, b, h) = (0.7f32, 0.4f32, 0.3f32);
        let c = [Vec3::new(0.0, h, 0.0), Vec3::new(a, h, 0.0), Vec3::new(a, h, b), Vec3::new(0.0, h, b)];
        let e = triangle_irradiance(Vec3::ZERO, Vec3::Y, [c[0], c[1], c[2]])
            + triangle_irradiance(Vec3::ZERO, Vec3::Y, [c[0], c[2], c[3]]);
        assert!((e - corner_rectangle(a, b, h)).abs() < 1e-5, "{e} vs {}", corner_rectangle(a, b, h));
    }

    #[test]
    fn triangle_irradiance_is_clipped_to_the_hemisphere_and_bounded_by_pi() {
        // A huge triangle through the receiver's plane, tilted: only the
        // half above the plane lights it, at most π·Le.
        let big = [Vec3::new(-1e4, -1e4, 1.0), Vec3::new(1e4, -1e4, 1.0), Vec3::new(0.0, 1e4, 1.0)];
        let e = triangle_irradiance(Vec3::ZERO, Vec3::Y, big);
        assert!((e - std::f32::consts::FRAC_PI_2).abs() < 1e-3, "a wall beside the receiver gives π/2, got {e}");
        let facing = [Vec3::new(-1e4, 1.0, -1e4), Vec3::new(1e4, 1.0, -1e4), Vec3::new(0.0, 1.0, 1e4)];
        assert!((triangle_irradiance(Vec3::ZERO, Vec3::Y, facing) - std::f32::consts::PI).abs() < 1e-3);
    }
}
