//! Stage "stitch seams": texels on the two sides of a UV seam agree.
//!
//! A seam is an edge of a mesh that two triangles share in space (same
//! end positions) but not in the lightmap (different UVs): the charts
//! meet in the world and lie apart in the atlas. Each side is baked and
//! dilated on its own, so a runtime's bilinear lookup reads two different
//! values where the surface is one: a visible line, worst on curved
//! meshes with generated UVs. As Unity's and Bakery's bakers do (and
//! Castaño's "seamless lightmaps"), this stage changes the texels under
//! the seams, by least squares, so that the bilinear values along each
//! seam match on both sides while the texels stay close to what was
//! baked:
//!
//! minimize Σᵢ wᵢ (xᵢ − bᵢ)² + λ Σₛ (bilinear_A(s) − bilinear_B(s))²
//!
//! over the texels xᵢ that some seam sample's bilinear taps touch; bᵢ is
//! the baked (dilated) value, wᵢ = 1 for texels that baked validly and
//! [`FILLED_WEIGHT`] for texels the dilation filled (outside the charts or
//! invalid: free to move, they only ever serve bilinear taps), samples s
//! [`SAMPLES_PER_TEXEL`] per texel of seam length, λ = [`SEAM_WEIGHT`].
//! The normal equations are symmetric positive definite and solved by
//! conjugate gradients, the three colour channels at once.
//!
//! Only seams where the surface is smooth are stitched: both sides' shading
//! normals agree at both ends within [`SMOOTH_COS`]. Across a crease (a
//! box's edge) the light differs on purpose. Dilation stays: it runs
//! first, and the stitched texels replace its values where seams need
//! them.

use std::collections::HashMap;

use glam::{Vec2, Vec3};
use serde::Serialize;

use crate::bake::bilinear::bilinear_clamp_taps;
use crate::bake::resolve::Resolved;
use crate::bake::texels::{Lightmap, ReceiverKind, TexelData};
use crate::scene::{MeshInstance, Scene};

/// Seam samples per texel of seam length (on the side where it is longer).
pub const SAMPLES_PER_TEXEL: f32 = 2.0;

/// λ: how much more a seam mismatch costs than moving a texel.
pub const SEAM_WEIGHT: f32 = 8.0;

/// The weight of keeping a texel the dilation filled.
pub const FILLED_WEIGHT: f32 = 0.05;

/// Both sides' shading normals agree within about 25° at both ends.
pub const SMOOTH_COS: f32 = 0.9;

/// Conjugate-gradient iterations at most, and the relative residual that
/// ends them sooner.
const MAX_ITERATIONS: usize = 200;
const TOLERANCE: f32 = 1e-6;

/// One point of a seam: where it lies in each side's lightmap UV.
#[derive(Debug, Clone, Copy)]
struct SeamSample {
    uv: [Vec2; 2],
}

/// The seams of one lightmap.
#[derive(Debug, Clone)]
pub struct LightmapSeams {
    lightmap: usize,
    width: u32,
    height: u32,
    samples: Vec<SeamSample>,
    /// Seam edges found.
    edges: usize,
}

/// What the stage did, for `bake.json`.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct SeamReport {
    /// Seam edges stitched, and the samples along them.
    pub edges: usize,
    pub samples: usize,
    /// The mean difference between the two sides' bilinear irradiance
    /// over the seam samples, relative to their mean, before and after.
    pub mismatch_before: f32,
    pub mismatch_after: f32,
}

/// The four bilinear taps at `uv` of a `width` × `height` lightmap, with
/// their weights ([`bilinear_clamp_taps`]: texel (x, y) covers uv·size in
/// [x, x+1) × [y, y+1), as the layout rasterizes it).
fn taps(uv: Vec2, width: u32, height: u32) -> [(usize, f32); 4] {
    let (index, f) = bilinear_clamp_taps(width, height, uv);
    let weights = [(1.0 - f.x) * (1.0 - f.y), f.x * (1.0 - f.y), (1.0 - f.x) * f.y, f.x * f.y];
    std::array::from_fn(|k| (index[k], weights[k]))
}

fn bilinear(image: &[Vec3], taps: &[(usize, f32); 4]) -> Vec3 {
    taps.iter().map(|&(i, w)| image[i] * w).sum()
}

/// An edge by the keys of its end positions, the lower first.
type EdgeKey = ([i64; 3], [i64; 3]);

/// A position's key: equal for points within a millionth of the mesh's
/// size.
fn position_key(p: Vec3, scale: f32) -> [i64; 3] {
    (p / scale).round().as_i64vec3().to_array()
}

/// The seams of `instance`'s lightmap.
fn instance_seams(instance: &MeshInstance, uv: &[Vec2], lightmap: &Lightmap, index: usize) -> LightmapSeams {
    let (lo, hi) = crate::scene::bounds_of(instance.positions.iter().copied());
    let scale = ((hi - lo).max_element() * 1e-6).max(f32::MIN_POSITIVE);
    let key = |v: u32| position_key(instance.positions[v as usize], scale);
    // Each edge by its end positions (lower key first): the vertices of
    // the sides that share it.
    let mut edges: HashMap<EdgeKey, Vec<[u32; 2]>> = HashMap::new();
    for t in &instance.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let (ka, kb) = (key(a), key(b));
            if ka == kb {
                continue;
            }
            let (edge, ends) = if ka < kb { ((ka, kb), [a, b]) } else { ((kb, ka), [b, a]) };
            edges.entry(edge).or_default().push(ends);
        }
    }
    let size = Vec2::new(lightmap.width as f32, lightmap.height as f32);
    let mut seams = LightmapSeams {
        lightmap: index,
        width: lightmap.width,
        height: lightmap.height,
        samples: Vec::new(),
        edges: 0,
    };
    let mut keys: Vec<_> = edges.keys().copied().collect();
    keys.sort_unstable();
    for edge in keys {
        let [a, b] = match edges[&edge].as_slice() {
            [a, b] => [*a, *b],
            _ => continue,
        };
        let uv_of = |ends: [u32; 2]| ends.map(|v| uv[v as usize]);
        let (ua, ub) = (uv_of(a), uv_of(b));
        let apart = (0..2).any(|k| ((ua[k] - ub[k]) * size).length() > 1e-3);
        let smooth = (0..2).all(|k| instance.normals[a[k] as usize].dot(instance.normals[b[k] as usize]) >= SMOOTH_COS);
        if !apart || !smooth {
            continue;
        }
        let length = ((ua[1] - ua[0]) * size).length().max(((ub[1] - ub[0]) * size).length());
        let n = ((length * SAMPLES_PER_TEXEL).ceil() as usize).max(2);
        seams.samples.extend((0..n).map(|i| {
            let t = (i as f32 + 0.5) / n as f32;
            SeamSample { uv: [ua[0].lerp(ua[1], t), ub[0].lerp(ub[1], t)] }
        }));
        seams.edges += 1;
    }
    seams
}

/// The seams of every lightmap of `texels` (those with none left out).
pub fn find_seams(scene: &Scene, texels: &TexelData) -> Vec<LightmapSeams> {
    texels
        .lightmaps
        .iter()
        .enumerate()
        .filter_map(|(index, lightmap)| {
            let instance = &scene.instances[lightmap.instance];
            let uv = instance.lightmap_uv.as_deref()?;
            let seams = instance_seams(instance, uv, lightmap, index);
            (!seams.samples.is_empty()).then_some(seams)
        })
        .collect()
}

impl LightmapSeams {
    pub fn lightmap(&self) -> usize {
        self.lightmap
    }

    /// Each sample's bilinear taps on its two sides.
    fn sample_taps(&self) -> Vec<[[(usize, f32); 4]; 2]> {
        self.samples.iter().map(|s| s.uv.map(|uv| taps(uv, self.width, self.height))).collect()
    }

    /// The mean mismatch along the seams and the mean value there.
    fn mismatch(&self, image: &[Vec3]) -> (f32, f32) {
        let (mut difference, mut level) = (0.0, 0.0);
        for [a, b] in self.sample_taps() {
            let (va, vb) = (bilinear(image, &a), bilinear(image, &b));
            difference += (va - vb).abs().element_sum() / 3.0;
            level += (va + vb).element_sum() / 6.0;
        }
        (difference, level)
    }

    /// Stitches `image` (this lightmap's texels, row-major), where `baked`
    /// says which texels baked validly.
    pub fn stitch(&self, image: &mut [Vec3], baked: &[bool]) {
        let taps = self.sample_taps();
        // The unknowns: every texel a tap touches.
        let mut unknown_of: HashMap<usize, usize> = HashMap::new();
        let mut texels = Vec::new();
        for sample in &taps {
            for &(texel, _) in sample.iter().flatten() {
                unknown_of.entry(texel).or_insert_with(|| {
                    texels.push(texel);
                    texels.len() - 1
                });
            }
        }
        let rows: Vec<[(usize, f32); 8]> = taps
            .iter()
            .map(|[a, b]| {
                std::array::from_fn(|k| {
                    let (texel, w) = if k < 4 { a[k] } else { b[k - 4] };
                    (unknown_of[&texel], if k < 4 { w } else { -w })
                })
            })
            .collect();
        let weights: Vec<f32> = texels.iter().map(|&t| if baked[t] { 1.0 } else { FILLED_WEIGHT }).collect();
        let target: Vec<Vec3> = texels.iter().zip(&weights).map(|(&t, &w)| image[t] * w).collect();
        // (W + λ AᵀA) x.
        let apply = |x: &[Vec3]| -> Vec<Vec3> {
            let mut y: Vec<Vec3> = x.iter().zip(&weights).map(|(v, &w)| *v * w).collect();
            for row in &rows {
                let ax: Vec3 = row.iter().map(|&(i, w)| x[i] * w).sum();
                for &(i, w) in row {
                    y[i] += ax * (SEAM_WEIGHT * w);
                }
            }
            y
        };
        let dot = |a: &[Vec3], b: &[Vec3]| -> Vec3 { a.iter().zip(b).map(|(x, y)| *x * *y).sum() };
        let mut x: Vec<Vec3> = texels.iter().map(|&t| image[t]).collect();
        let ax = apply(&x);
        let mut r: Vec<Vec3> = target.iter().zip(&ax).map(|(b, a)| *b - *a).collect();
        let mut p = r.clone();
        let mut rr = dot(&r, &r);
        let stop = dot(&target, &target) * (TOLERANCE * TOLERANCE);
        for _ in 0..MAX_ITERATIONS {
            if rr.cmple(stop).all() {
                break;
            }
            let ap = apply(&p);
            let pap = dot(&p, &ap);
            let alpha = Vec3::select(pap.cmpgt(Vec3::ZERO), rr / pap, Vec3::ZERO);
            for ((xi, ri), (pi, api)) in x.iter_mut().zip(&mut r).zip(p.iter().zip(&ap)) {
                *xi += alpha * *pi;
                *ri -= alpha * *api;
            }
            let rr_next = dot(&r, &r);
            let beta = Vec3::select(rr.cmpgt(Vec3::ZERO), rr_next / rr, Vec3::ZERO);
            for (pi, ri) in p.iter_mut().zip(&r) {
                *pi = *ri + beta * *pi;
            }
            rr = rr_next;
        }
        for (&texel, value) in texels.iter().zip(x) {
            image[texel] = value;
        }
    }
}

/// Per lightmap, which texels baked validly (the rest were filled).
pub fn baked_texels(texels: &TexelData, resolved: &Resolved) -> Vec<Vec<bool>> {
    let mut baked: Vec<Vec<bool>> =
        texels.lightmaps.iter().map(|l| vec![false; (l.width * l.height) as usize]).collect();
    for (r, kind) in texels.receivers.kinds.iter().enumerate() {
        if let ReceiverKind::Texel { lightmap, x, y } = *kind {
            let width = texels.lightmaps[lightmap as usize].width;
            baked[lightmap as usize][(y * width + x) as usize] = !resolved.invalid[r];
        }
    }
    baked
}

/// Stitches every lightmap of `images` (one layer per lightmap) along
/// `seams`, `baked` telling per lightmap which texels baked validly.
pub fn stitch_layer(seams: &[LightmapSeams], images: &mut [Vec<Vec3>], baked: &[Vec<bool>]) {
    for s in seams {
        s.stitch(&mut images[s.lightmap], &baked[s.lightmap]);
    }
}

/// Stitches irradiance lightmaps as [`stitch_layer`] does (and keeps them
/// non-negative); returns what it did, measured on these images.
pub fn stitch_irradiance(seams: &[LightmapSeams], images: &mut [Vec<Vec3>], baked: &[Vec<bool>]) -> SeamReport {
    let mut report = SeamReport::default();
    let (mut before, mut after, mut level) = (0.0, 0.0, 0.0);
    for s in seams {
        let image = &mut images[s.lightmap];
        let (difference, mean) = s.mismatch(image);
        s.stitch(image, &baked[s.lightmap]);
        for value in image.iter_mut() {
            *value = value.max(Vec3::ZERO);
        }
        before += difference;
        level += mean;
        after += s.mismatch(image).0;
        report.edges += s.edges;
        report.samples += s.samples.len();
    }
    if level > 0.0 {
        (report.mismatch_before, report.mismatch_after) = (before / level, after / level);
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_taps_weigh_the_four_nearest_texel_centres() {
        // The centre of texel (1, 2) of a 4 × 4 map, and a point between
        // four centres.
        let centre = taps(Vec2::new(1.5 / 4.0, 2.5 / 4.0), 4, 4);
        assert_eq!(centre[0], (9, 1.0));
        let between = taps(Vec2::new(0.5, 0.5), 4, 4);
        assert_eq!(between.map(|t| t.0), [5, 6, 9, 10]);
        assert!(between.iter().all(|t| (t.1 - 0.25).abs() < 1e-6));
    }

    #[test]
    fn stitching_makes_the_two_sides_agree_and_keeps_the_rest() {
        // An 8 × 4 map of two charts, 1 on the left and 3 on the right,
        // whose seam runs down the centres of columns 3 and 4.
        let seams = LightmapSeams {
            lightmap: 0,
            width: 8,
            height: 4,
            samples: (0..8)
                .map(|i| {
                    let v = (i as f32 + 0.5) / 8.0;
                    SeamSample { uv: [Vec2::new(3.5 / 8.0, v), Vec2::new(4.5 / 8.0, v)] }
                })
                .collect(),
            edges: 1,
        };
        let mut image: Vec<Vec3> = (0..32).map(|i| if i % 8 < 4 { Vec3::ONE } else { Vec3::splat(3.0) }).collect();
        let baked = vec![true; 32];
        let (before, _) = seams.mismatch(&image);
        seams.stitch(&mut image, &baked);
        let (after, level) = seams.mismatch(&image);
        assert!(after < 0.05 * before, "{before} -> {after}");
        assert!((level / 8.0 - 2.0).abs() < 0.05, "meets in the middle: {}", level / 8.0);
        assert_eq!(image[0], Vec3::ONE, "texels off the seam stay");
        assert_eq!(image[7], Vec3::splat(3.0));
    }
}
