//! Coarser rays far from a split bake's region.
//!
//! A split bake ([`crate::bake::regions`]) bakes its region's lightmaps at
//! full resolution and carries the rest of the scene as proxies, by
//! default four times coarser per side. Tracing every proxy texel at the
//! region's ray spacing would spend most of each direction on texels the
//! bake throws away, so each orthographic pass of such a bake is two:
//!
//! - **fine**: the region's spacing, over only the window of the screen
//!   that the fine receivers (the region's texels, its neighbours', the
//!   vertex receivers inside its box, and the probes) project into. In an
//!   orthographic bundle a receiver's ray is the pixel it projects to, so
//!   that window holds the whole line of every fine receiver through the
//!   whole scene: the region sees the scene as an unsplit bake at its
//!   spacing would.
//! - **coarse**: the whole screen at the spacing divided by the proxy
//!   scale (so that a proxy texel gets as many rays as a region texel),
//!   gathered by the coarse receivers only (proxies, frozen texels,
//!   vertex receivers outside the region's box).
//!
//! Each receiver gathers every direction from exactly one of the two, so
//! nothing is counted twice and each estimate stays what it was; only the
//! proxies' rays are coarser. Point-light faces are perspective and stay
//! one pass that every receiver gathers from. The receiver's class rides
//! in `TexelSample.position.w`, the pass's in `BundlePush.mode`.

use glam::Vec3;
use serde::Serialize;

use crate::bake::regions::LightmapRole;
use crate::bake::screen::{ortho_screen_box, windowed_to, MIN_AUTO_RESOLUTION};
use crate::bake::texels::{Lightmap, ReceiverKind, Receivers, SAMPLES_PER_TEXEL};
use crate::gpu::interface::{BundlePush, TexelSample};
use crate::gpu::shared;

/// Marks each receiver fine or coarse, when the layout has proxies or
/// frozen lightmaps, and returns the box around the fine receivers (`None`
/// for a layout without: every receiver stays fine).
pub fn classify(receivers: &mut Receivers, lightmaps: &[Lightmap]) -> Option<(Vec3, Vec3)> {
    let far = |role: LightmapRole| matches!(role, LightmapRole::Proxy | LightmapRole::Frozen);
    if !lightmaps.iter().any(|l| far(l.role)) {
        return None;
    }
    let fine_texel = |kind: &ReceiverKind| match kind {
        ReceiverKind::Texel { lightmap, .. } => Some(!far(lightmaps[*lightmap as usize].role)),
        ReceiverKind::Vertex { .. } => None,
    };
    let samples_of = |r: usize| r * SAMPLES_PER_TEXEL..(r + 1) * SAMPLES_PER_TEXEL;
    let position = |s: &TexelSample| Vec3::from_slice(&s.position[..3]);
    let (lo, hi) = crate::scene::bounds_of(
        (0..receivers.len())
            .filter(|&r| fine_texel(&receivers.kinds[r]) == Some(true))
            .flat_map(|r| receivers.samples[samples_of(r)].iter().map(position)),
    );
    let inside = |p: Vec3| p.cmpge(lo).all() && p.cmple(hi).all();
    for r in 0..receivers.len() {
        let samples = &mut receivers.samples[samples_of(r)];
        let coarse = match fine_texel(&receivers.kinds[r]) {
            Some(fine) => !fine,
            None => !samples.iter().map(position).any(inside),
        };
        let class = if coarse { shared::RAY_CLASS_COARSE } else { shared::RAY_CLASS_FINE };
        for sample in samples {
            sample.set_ray_class(class);
        }
    }
    Some((lo, hi))
}

/// How a split bake's orthographic passes are traced.
#[derive(Debug, Clone)]
pub struct FarRays {
    /// The box every fine receiver (and probe) lies in.
    fine_bounds: (Vec3, Vec3),
    /// Rays on a side of the coarse pass's whole screen.
    coarse_resolution: u32,
    fine_resolution: u32,
    /// Over the fine passes traced: the fraction of the screen their
    /// windows cover, summed.
    window_fraction_sum: f64,
    fine_passes: u64,
}

/// What the coarse rays did, for `bake.json`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FarRayStats {
    /// Rays on a side of the fine and coarse screens.
    pub fine_virtual_resolution: u32,
    pub coarse_virtual_resolution: u32,
    /// The coarse passes' ray spacing over the fine passes'.
    pub coarse_spacing_factor: f32,
    /// The mean fraction of the fine screen the region's window covers.
    pub mean_fine_window_fraction: f64,
}

impl FarRays {
    /// The passes of a bake whose fine receivers lie in `fine_bounds`
    /// (probes included), at `fine_resolution` rays a side, proxies at
    /// `proxy_scale` per side.
    pub fn new(fine_bounds: (Vec3, Vec3), fine_resolution: u32, proxy_scale: f32) -> Self {
        let coarse = (fine_resolution as f32 * proxy_scale).ceil() as u32;
        FarRays {
            fine_bounds,
            coarse_resolution: coarse.max(MIN_AUTO_RESOLUTION).min(fine_resolution),
            fine_resolution,
            window_fraction_sum: 0.0,
            fine_passes: 0,
        }
    }

    /// The passes of `push` (one direction or sun sample, not yet turned):
    /// the fine pass windowed to the region and the coarse one, each
    /// turned by `frame`; a point-light face stays as it is.
    pub fn split(&mut self, push: BundlePush, frame: impl Fn(BundlePush) -> BundlePush) -> Vec<BundlePush> {
        if push.mode & shared::MODE_MASK == shared::MODE_POINT_FACE {
            return vec![frame(push)];
        }
        let fine = self.windowed(frame(BundlePush { mode: push.mode | shared::MODE_FLAG_FINE_RAYS, ..push }));
        let coarse = frame(BundlePush {
            virtual_resolution: self.coarse_resolution,
            tile_origin: [0; 2],
            tile_extent: [self.coarse_resolution; 2],
            probe_count: 0,
            mode: push.mode | shared::MODE_FLAG_COARSE_RAYS,
            ..push
        });
        vec![fine, coarse]
    }

    /// `push` with its window narrowed to the rays the fine box projects
    /// into (as `ortho_screen` maps points), with a margin.
    fn windowed(&mut self, push: BundlePush) -> BundlePush {
        let (lo, hi) = self.fine_bounds;
        let (min, max) = ortho_screen_box(&push, lo, hi);
        let window = windowed_to(push, min, max);
        let [width, height] = window.tile_extent;
        self.window_fraction_sum += f64::from(width * height) / f64::from(push.virtual_resolution).powi(2);
        self.fine_passes += 1;
        window
    }

    pub fn stats(&self) -> FarRayStats {
        FarRayStats {
            fine_virtual_resolution: self.fine_resolution,
            coarse_virtual_resolution: self.coarse_resolution,
            coarse_spacing_factor: self.fine_resolution as f32 / self.coarse_resolution as f32,
            mean_fine_window_fraction: self.window_fraction_sum / self.fine_passes.max(1) as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn looking_down_z(virtual_resolution: u32) -> BundlePush {
        BundlePush {
            axis_u: [1.0, 0.0, 0.0, 0.0],
            axis_v: [0.0, 1.0, 0.0, 0.0],
            axis_d: [0.0, 0.0, 1.0, 0.0],
            center_radius: [0.0, 0.0, 0.0, 10.0],
            light: [0.0; 4],
            virtual_resolution,
            node_capacity: 0,
            direction_index: 0,
            texel_count: 0,
            pool_address: [0; 2],
            tile_origin: [0; 2],
            tile_extent: [virtual_resolution; 2],
            probe_count: 3,
            mode: shared::MODE_SAMPLE,
        }
    }

    #[test]
    fn the_fine_window_covers_the_region_and_the_coarse_pass_the_screen() {
        // A 2 m box at x in [1, 3] on a 20 m screen of 1000 rays (2 cm).
        let mut far = FarRays::new((Vec3::new(1.0, -1.0, -1.0), Vec3::new(3.0, 1.0, 1.0)), 1000, 0.25);
        let passes = far.split(looking_down_z(1000), |p| p);
        let [fine, coarse] = [passes[0], passes[1]];
        assert_eq!(fine.tile_origin, [548, 448]);
        assert_eq!(fine.tile_extent, [104, 104]);
        assert_eq!(fine.mode, shared::MODE_SAMPLE | shared::MODE_FLAG_FINE_RAYS);
        assert_eq!(fine.probe_count, 3, "probes gather with the region");
        assert_eq!((coarse.virtual_resolution, coarse.tile_origin, coarse.tile_extent), (250, [0, 0], [250, 250]));
        assert_eq!(coarse.mode, shared::MODE_SAMPLE | shared::MODE_FLAG_COARSE_RAYS);
        assert_eq!(coarse.probe_count, 0);
        assert!((far.stats().mean_fine_window_fraction - 0.104 * 0.104).abs() < 1e-9);
    }

    #[test]
    fn point_light_faces_stay_one_pass() {
        let mut far = FarRays::new((Vec3::ZERO, Vec3::ONE), 1000, 0.25);
        let face = BundlePush { mode: shared::MODE_POINT_FACE, ..looking_down_z(1000) };
        assert_eq!(far.split(face, |p| p), vec![face]);
    }

    #[test]
    fn the_coarse_screen_keeps_a_floor_and_never_exceeds_the_fine_one() {
        assert_eq!(FarRays::new((Vec3::ZERO, Vec3::ONE), 100, 0.25).coarse_resolution, MIN_AUTO_RESOLUTION);
        assert_eq!(FarRays::new((Vec3::ZERO, Vec3::ONE), 40, 0.25).coarse_resolution, 40);
    }
}
