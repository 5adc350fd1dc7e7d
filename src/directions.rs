//! The global directions of the ray bundles.
//!
//! A bundle is a set of parallel lines, and each line serves a texel in the
//! orientation that points into its hemisphere, so what matters is the
//! distribution of *lines*: directions on one hemisphere, uniform in solid
//! angle. They come from a spherical Fibonacci lattice (low discrepancy:
//! the cosine integral converges far faster than with random directions),
//! turned by a random rotation and visited in a random order, both drawn
//! from the seed, so a bake is reproducible and different seeds give
//! independent estimates. Every bounce pass draws its own rotation, so the
//! passes' errors do not line up, and every direction its own turn of the
//! ray grid about its axis and sub-ray offset ([`bundle_frames`]).

use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// `count` unit directions on the hemisphere around a random axis, for
/// bounce pass `pass` of a bake seeded with `seed`.
pub fn bundle_directions(count: u32, seed: u64, pass: u32) -> Vec<Vec3> {
    let mut rng = Pcg64::seed_from_u64(seed ^ (u64::from(pass) + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let rotation = random_rotation(&mut rng);
    let golden_angle = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    let n = count.max(1) as f32;
    let mut directions: Vec<Vec3> = (0..count)
        .map(|i| {
            let z = 1.0 - (i as f32 + 0.5) / n;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden_angle * i as f32;
            rotation * Vec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect();
    for i in (1..directions.len()).rev() {
        let j = rng.random_range(0..=i);
        directions.swap(i, j);
    }
    directions
}

/// ∫ f(ω) dω over the hemisphere about +z by the midpoint rule on a
/// `steps` × `steps` grid uniform in cos θ and φ (equal solid angles): the
/// closed forms of tests that integrate a BRDF or a sky numerically.
pub fn hemisphere_quadrature(steps: u32, f: impl Fn(Vec3) -> f32) -> f64 {
    let mut sum = 0.0f64;
    for i in 0..steps {
        let cos = (i as f32 + 0.5) / steps as f32;
        let sin = (1.0 - cos * cos).sqrt();
        for j in 0..steps {
            let phi = std::f32::consts::TAU * (j as f32 + 0.5) / steps as f32;
            sum += f64::from(f(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos)));
        }
    }
    sum * std::f64::consts::TAU / f64::from(steps * steps)
}

/// Directions within a cone of half-angle `half_angle` around `axis`,
/// uniform in solid angle (a Fibonacci spiral on the cap).
pub fn cone_directions(axis: Vec3, half_angle: f32, count: u32) -> Vec<Vec3> {
    if half_angle <= 0.0 || count <= 1 {
        return vec![axis];
    }
    let (t, b) = axis.any_orthonormal_pair();
    let cos_max = half_angle.cos();
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..count)
        .map(|i| {
            let z = 1.0 - (1.0 - cos_max) * (i as f32 + 0.5) / count as f32;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f32;
            (t * (r * phi.cos()) + b * (r * phi.sin()) + axis * z).normalize()
        })
        .collect()
}

/// A rotation uniform over SO(3) (Shoemake's method).
fn random_rotation(rng: &mut Pcg64) -> Quat {
    let (u1, u2, u3): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
    let tau = std::f32::consts::TAU;
    let a = (1.0 - u1).sqrt();
    let b = u1.sqrt();
    Quat::from_xyzw(a * (tau * u2).sin(), a * (tau * u2).cos(), b * (tau * u3).sin(), b * (tau * u3).cos()).normalize()
}

/// A right-handed screen basis for direction `d`: `u × v = d`.
pub fn screen_basis(d: Vec3) -> (Vec3, Vec3) {
    let helper = if d.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
    let u = d.cross(helper).normalize();
    let v = d.cross(u);
    (u, v)
}

/// How one direction's bundle grid lies: its screen axes, turned about the
/// direction by a random angle, and a random offset of the grid in
/// [−½, ½)² ray spacings. Without them every bundle's ray grid keeps one
/// orientation and phase relative to the scene, and their aliasing with
/// the geometry adds up over the directions into moiré; with them it
/// averages out into noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BundleFrame {
    pub u: Vec3,
    pub v: Vec3,
    /// The grid's offset along u and v, in ray spacings.
    pub offset: [f32; 2],
}

/// The frame of each of `directions` for bounce pass `pass` of a bake
/// seeded with `seed`: reproducible, and independent of the directions'
/// own random draws.
pub fn bundle_frames(directions: &[Vec3], seed: u64, pass: u32) -> Vec<BundleFrame> {
    let mut rng = Pcg64::seed_from_u64(!seed ^ (u64::from(pass) + 1).wrapping_mul(0xD1B5_4A32_D192_ED03));
    directions
        .iter()
        .map(|&d| {
            let (u, v) = screen_basis(d);
            let (sin, cos) = (std::f32::consts::TAU * rng.random::<f32>()).sin_cos();
            let offset = [rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5];
            BundleFrame { u: u * cos + v * sin, v: v * cos - u * sin, offset }
        })
        .collect()
}

/// The turns of the `count` cubes of point light `light` (its index in
/// the lights buffer) in a bake seeded with `seed`: uniform over all
/// rotations, or, with `about` (an emitter sample's surface normal), about
/// the cube axis nearest it alone, so that one face still looks straight
/// out of the surface and the faces behind it stay wholly behind it.
/// Reproducible, and independent of the directions' draws.
pub fn light_cube_rotations(count: u32, seed: u64, light: u32, about: Option<Vec3>) -> Vec<Quat> {
    let mut rng =
        Pcg64::seed_from_u64(seed.rotate_left(17) ^ (u64::from(light) + 1).wrapping_mul(0xA24B_AED4_963E_E407));
    let axis = |n: Vec3| {
        let a = n.abs();
        if a.x >= a.y && a.x >= a.z {
            Vec3::X
        } else if a.y >= a.z {
            Vec3::Y
        } else {
            Vec3::Z
        }
    };
    (0..count)
        .map(|_| match about {
            Some(normal) => Quat::from_axis_angle(axis(normal), std::f32::consts::TAU * rng.random::<f32>()),
            None => random_rotation(&mut rng),
        })
        .collect()
}

/// The frames of a fixed grid: every bundle at its [`screen_basis`] with
/// no offset, so its rays keep one phase relative to the scene (the grid
/// before the frames were drawn; `--grid-jitter off` reproduces it for
/// comparison).
pub fn fixed_frames(directions: &[Vec3]) -> Vec<BundleFrame> {
    directions
        .iter()
        .map(|&d| {
            let (u, v) = screen_basis(d);
            BundleFrame { u, v, offset: [0.0, 0.0] }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_right_handed_and_orthonormal() {
        for d in bundle_directions(64, 7, 0) {
            let (u, v) = screen_basis(d);
            assert!((u.cross(v) - d).length() < 1e-5);
            assert!(u.dot(d).abs() < 1e-5 && v.dot(d).abs() < 1e-5);
        }
    }

    #[test]
    fn lines_cover_the_sphere_uniformly() {
        // Folded onto any hemisphere, the lines integrate cos exactly 1/2
        // on average (the Fibonacci lattice gets within a fraction of 1%).
        let directions = bundle_directions(256, 3, 1);
        for normal in [Vec3::Y, Vec3::new(1.0, 2.0, -3.0).normalize(), Vec3::Z] {
            let mean_cos: f32 = directions.iter().map(|d| d.dot(normal).abs()).sum::<f32>() / 256.0;
            assert!((mean_cos - 0.5).abs() < 0.005, "mean cos {mean_cos} for {normal}");
        }
    }

    #[test]
    fn frames_turn_the_grid_about_its_direction_and_offset_it_by_under_a_ray() {
        let directions = bundle_directions(512, 2, 0);
        let frames = bundle_frames(&directions, 2, 0);
        assert_eq!(frames, bundle_frames(&directions, 2, 0));
        assert_ne!(frames, bundle_frames(&directions, 2, 1));
        let mut quadrants = [0usize; 4];
        let mut angles = [0usize; 4];
        for (frame, d) in frames.iter().zip(&directions) {
            assert!((frame.u.cross(frame.v) - *d).length() < 1e-5, "still a right-handed basis about d");
            assert!(frame.offset.iter().all(|o| (-0.5..0.5).contains(o)));
            quadrants[usize::from(frame.offset[0] > 0.0) + 2 * usize::from(frame.offset[1] > 0.0)] += 1;
            // The angle between the turned u and the untouched one.
            let (u, v) = screen_basis(*d);
            let angle = frame.u.dot(v).atan2(frame.u.dot(u)).rem_euclid(std::f32::consts::TAU);
            angles[(angle / std::f32::consts::FRAC_PI_2) as usize % 4] += 1;
        }
        // Uniform: each quarter of offsets and of angles within 20% of 128.
        for count in quadrants.iter().chain(&angles) {
            assert!((*count as i32 - 128).abs() < 26, "{quadrants:?} {angles:?}");
        }
    }

    #[test]
    fn seeds_and_passes_are_reproducible_and_distinct() {
        assert_eq!(bundle_directions(32, 5, 0), bundle_directions(32, 5, 0));
        assert_ne!(bundle_directions(32, 5, 0), bundle_directions(32, 5, 1));
        assert_ne!(bundle_directions(32, 5, 0), bundle_directions(32, 6, 0));
    }
}
