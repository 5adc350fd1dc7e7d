//! The bake's bilinear texture lookup, the port of `glsl/bilinear.glsl`:
//! repeat wrapping, texel centres at ((i + 0.5) / width, (j + 0.5) /
//! height), as [`crate::scene::Texture::sample`] filters, so the host's
//! displacement and cut-out lookups match the device's.

use glam::Vec2;

/// The four texels to blend (row-major indices from the texture's first:
/// (x0, y0), (x1, y0), (x0, y1), (x1, y1)) and the blend's fractions.
pub fn bilinear_repeat_taps(width: u32, height: u32, uv: Vec2) -> ([usize; 4], Vec2) {
    let (w, h) = (width as i32, height as i32);
    let p = (uv - uv.floor()) * Vec2::new(w as f32, h as f32) - 0.5;
    let base = p.floor();
    let (x0, y0) = ((base.x as i32 + w) % w, (base.y as i32 + h) % h);
    let (x1, y1) = ((x0 + 1) % w, (y0 + 1) % h);
    let at = |x: i32, y: i32| (y * w + x) as usize;
    ([at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1)], p - base)
}

/// The same taps with clamp-to-edge instead of repeat, as lightmaps are
/// sampled (`lightmap_irradiance` in `glsl/preview.frag`).
pub fn bilinear_clamp_taps(width: u32, height: u32, uv: Vec2) -> ([usize; 4], Vec2) {
    let (w, h) = (width as i32, height as i32);
    let p = uv * Vec2::new(w as f32, h as f32) - 0.5;
    let base = p.floor();
    let (x, y) = (base.x as i32, base.y as i32);
    let at = |x: i32, y: i32| (y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) as usize;
    ([at(x, y), at(x + 1, y), at(x, y + 1), at(x + 1, y + 1)], p - base)
}

/// Bilinear lookup in the single-channel texture at `offset` of `texels`.
pub fn sample_scalar(texels: &[f32], offset: u32, width: u32, height: u32, uv: Vec2) -> f32 {
    let (taps, f) = bilinear_repeat_taps(width, height, uv);
    let t = taps.map(|i| texels[offset as usize + i]);
    let mix = |a: f32, b: f32, t: f32| a * (1.0 - t) + b * t;
    mix(mix(t[0], t[1], f.x), mix(t[2], t[3], f.x), f.y)
}
