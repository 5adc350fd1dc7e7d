//! Pictures for people: linear radiance to 8-bit sRGB through the ACES
//! filmic curve (Narkowicz's fit, the same as the preview shader), and PNG
//! encoding.

use glam::Vec3;

use crate::error::{BakeError, Result};

fn aces(x: f32) -> f32 {
    ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)
}

fn srgb(linear: f32) -> u8 {
    let v = if linear <= 0.003_130_8 { linear * 12.92 } else { 1.055 * linear.powf(1.0 / 2.4) - 0.055 };
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// An 8-bit sRGB picture of linear radiance, for viewers and reports.
pub fn tone_mapped_rgba(values: &[Vec3], exposure: f32) -> Vec<u8> {
    values
        .iter()
        .flat_map(|v| {
            let m = *v * exposure;
            [srgb(aces(m.x)), srgb(aces(m.y)), srgb(aces(m.z)), 255]
        })
        .collect()
}

/// `rgba` (8-bit, row 0 at the top) encoded as a PNG file.
pub fn png_bytes(width: u32, height: u32, rgba: &[u8]) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    image::write_buffer_with_format(
        &mut std::io::Cursor::new(&mut bytes),
        rgba,
        width,
        height,
        image::ColorType::Rgba8,
        image::ImageFormat::Png,
    )
    .map_err(|e| BakeError::Output { path: "png".into(), message: e.to_string() })?;
    Ok(bytes)
}
