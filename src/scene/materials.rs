//! Materials as a diffuse baker needs them: diffuse albedo, emitted
//! radiance and sidedness, with their textures decoded to linear RGBA so
//! that they can be sampled on the CPU.

use glam::{Vec2, Vec3, Vec4};

use crate::scene::types::{Material, Texture};

impl Texture {
    /// Bilinearly filtered texel at `uv` (after the texture's
    /// KHR_texture_transform), texel centres at
    /// ((i + 0.5) / width, (j + 0.5) / height).
    ///
    /// The glTF sampler is ignored: wrapping is always REPEAT and filtering
    /// always bilinear, without mipmaps.
    ///
    /// # Panics
    ///
    /// If `texels` holds fewer than `width × height` texels (textures from
    /// [`Scene::load`] always hold exactly that many).
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        let uv = self.uv_transform.transform_point2(uv);
        let width = self.width as usize;
        let height = self.height as usize;
        // Wrapping uv into [0, 1) before scaling keeps precision for UVs far
        // from the origin.
        let x = uv.x.rem_euclid(1.0) * self.width as f32 - 0.5;
        let y = uv.y.rem_euclid(1.0) * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let wrap = |i: i64, n: usize| i.rem_euclid(n as i64) as usize;
        let (x0, y0) = (x0 as i64, y0 as i64);
        let (xa, xb) = (wrap(x0, width), wrap(x0 + 1, width));
        let (ya, yb) = (wrap(y0, height), wrap(y0 + 1, height));
        let texel = |x: usize, y: usize| self.texels[y * width + x];
        let top = texel(xa, ya).lerp(texel(xb, ya), fx);
        let bottom = texel(xa, yb).lerp(texel(xb, yb), fx);
        top.lerp(bottom, fy)
    }
}

impl Material {
    /// Every texture the bake samples, with its slot's glTF name.
    pub fn textures(&self) -> impl Iterator<Item = (&'static str, &Texture)> {
        let displacement =
            self.tessellation.as_ref().and_then(|t| t.displacement.as_ref()).and_then(|d| d.texture.as_ref());
        [
            ("baseColor", self.base_color_texture.as_ref()),
            ("metallicRoughness", self.metallic_roughness_texture.as_ref()),
            ("emissive", self.emissive_texture.as_ref()),
            ("displacementGeometry", displacement),
        ]
        .into_iter()
        .filter_map(|(slot, texture)| Some((slot, texture?)))
    }

    /// A one-sided, untextured diffuse material of `albedo`.
    pub fn diffuse(name: &str, albedo: Vec3) -> Self {
        Material {
            name: name.into(),
            base_color_factor: albedo.extend(1.0),
            base_color_texture: None,
            metallic_factor: 0.0,
            roughness_factor: 1.0,
            metallic_roughness_texture: None,
            emissive: Vec3::ZERO,
            emissive_texture: None,
            double_sided: false,
            alpha_cutoff: None,
            tessellation: None,
        }
    }

    /// Diffuse albedo in [0, 1]: (baseColorFactor × baseColorTexture ×
    /// vertex colour).rgb × (1 − metallic), metallic being metallicFactor ×
    /// the metallicRoughness texture's blue channel. `texcoords` holds the
    /// point's TEXCOORD_n values by n; a texture whose set is missing is
    /// sampled at (0, 0).
    pub fn diffuse_albedo(&self, texcoords: &[Vec2], color: Vec4) -> Vec3 {
        self.reflectance(texcoords, color).albedo
    }

    /// What glTF's metallic-roughness model reflects at a point, from one
    /// lookup of each texture: the diffuse albedo of [`Self::diffuse_albedo`],
    /// and the specular lobe's F0 = mix(0.04, baseColor, metallic) and
    /// perceptual roughness (roughnessFactor × the metallicRoughness
    /// texture's green channel).
    pub fn reflectance(&self, texcoords: &[Vec2], color: Vec4) -> Reflectance {
        let base = self.base_color_factor * sample_or_one(self.base_color_texture.as_ref(), texcoords) * color;
        let texture = sample_or_one(self.metallic_roughness_texture.as_ref(), texcoords);
        let metallic = (self.metallic_factor * texture.z).clamp(0.0, 1.0);
        let base = base.truncate();
        Reflectance {
            albedo: (base * (1.0 - metallic)).clamp(Vec3::ZERO, Vec3::ONE),
            f0: Vec3::splat(0.04).lerp(base.clamp(Vec3::ZERO, Vec3::ONE), metallic),
            roughness: (self.roughness_factor * texture.y).clamp(0.0, 1.0),
        }
    }

    /// Emitted radiance: emissive (factor × strength) × emissiveTexture.rgb.
    pub fn emission(&self, texcoords: &[Vec2]) -> Vec3 {
        self.emissive * sample_or_one(self.emissive_texture.as_ref(), texcoords).truncate()
    }
}

/// A material's reflection at a point (see [`Material::reflectance`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflectance {
    pub albedo: Vec3,
    pub f0: Vec3,
    pub roughness: f32,
}

/// A missing texture multiplies by one, as glTF specifies.
fn sample_or_one(texture: Option<&Texture>, texcoords: &[Vec2]) -> Vec4 {
    texture.map_or(Vec4::ONE, |texture| {
        let uv = texcoords.get(texture.tex_coord as usize).copied().unwrap_or(Vec2::ZERO);
        texture.sample(uv)
    })
}

pub(super) fn convert_material(material: &gltf::Material, images: &[gltf::image::Data]) -> Result<Material, String> {
    let name = match (material.name(), material.index()) {
        (Some(name), _) => name.to_owned(),
        (None, Some(index)) => format!("material{index}"),
        (None, None) => "default".to_owned(),
    };
    let texture = |info: Option<gltf::texture::Info>, slot: &str, srgb: bool| {
        info.map(|info| decode_texture(&info, images, srgb))
            .transpose()
            .map_err(|problem| format!("material '{name}', {slot} texture: {problem}"))
    };
    let pbr = material.pbr_metallic_roughness();
    Ok(Material {
        base_color_factor: Vec4::from(pbr.base_color_factor()),
        base_color_texture: texture(pbr.base_color_texture(), "baseColor", true)?,
        metallic_factor: pbr.metallic_factor(),
        roughness_factor: pbr.roughness_factor(),
        metallic_roughness_texture: texture(pbr.metallic_roughness_texture(), "metallicRoughness", false)?,
        emissive: Vec3::from(material.emissive_factor()) * material.emissive_strength().unwrap_or(1.0),
        emissive_texture: texture(material.emissive_texture(), "emissive", true)?,
        double_sided: material.double_sided(),
        alpha_cutoff: (material.alpha_mode() == gltf::material::AlphaMode::Mask)
            .then(|| material.alpha_cutoff().unwrap_or(0.5)),
        tessellation: None,
        name,
    })
}

/// Decodes a textureInfo's image to linear RGBA.
fn decode_texture(info: &gltf::texture::Info, images: &[gltf::image::Data], srgb: bool) -> Result<Texture, String> {
    let (uv_transform, tex_coord) = match info.texture_transform() {
        Some(t) => (uv_transform(t.offset(), t.rotation(), t.scale()), t.tex_coord().unwrap_or(info.tex_coord())),
        None => (glam::Affine2::IDENTITY, info.tex_coord()),
    };
    decode_image(info.texture().source().index(), images, srgb, tex_coord, uv_transform)
}

/// Decodes a textureInfo that an extension gltf does not know holds: its
/// `index` (or the bare index), `texCoord` and KHR_texture_transform, a
/// linear (not sRGB) texture of `document`.
pub(super) fn decode_texture_json(
    info: &serde_json::Value,
    document: &gltf::Document,
    images: &[gltf::image::Data],
) -> Result<Texture, String> {
    let index = info.as_u64().or_else(|| info.get("index").and_then(serde_json::Value::as_u64));
    let texture = index
        .and_then(|i| document.textures().nth(i as usize))
        .ok_or_else(|| "its index names no texture of the file".to_owned())?;
    let tex_coord = info.get("texCoord").and_then(serde_json::Value::as_u64).unwrap_or(0) as u32;
    let transform = info.get("extensions").and_then(|e| e.get("KHR_texture_transform"));
    let pair = |key: &str, default: [f32; 2]| {
        transform.and_then(|t| t.get(key)).and_then(serde_json::Value::as_array).map_or(default, |a| {
            [0, 1].map(|k| a.get(k).and_then(serde_json::Value::as_f64).map_or(default[k], |x| x as f32))
        })
    };
    let rotation = transform.and_then(|t| t.get("rotation")).and_then(serde_json::Value::as_f64).unwrap_or(0.0);
    let tex_coord =
        transform.and_then(|t| t.get("texCoord")).and_then(serde_json::Value::as_u64).map_or(tex_coord, |t| t as u32);
    let transform = uv_transform(pair("offset", [0.0, 0.0]), rotation as f32, pair("scale", [1.0, 1.0]));
    decode_image(texture.source().index(), images, false, tex_coord, transform)
}

/// Decodes an image to linear RGBA. Grey (and grey-alpha) images are
/// replicated to RGB, since that is what the image file means by them.
fn decode_image(
    index: usize,
    images: &[gltf::image::Data],
    srgb: bool,
    tex_coord: u32,
    uv_transform: glam::Affine2,
) -> Result<Texture, String> {
    use gltf::image::Format;

    let image = images.get(index).ok_or_else(|| format!("image {index} was not loaded"))?;
    let (channels, channel) = match image.format {
        Format::R8 => (1, Channel::U8),
        Format::R8G8 => (2, Channel::U8),
        Format::R8G8B8 => (3, Channel::U8),
        Format::R8G8B8A8 => (4, Channel::U8),
        Format::R16 => (1, Channel::U16),
        Format::R16G16 => (2, Channel::U16),
        Format::R16G16B16 => (3, Channel::U16),
        Format::R16G16B16A16 => (4, Channel::U16),
        Format::R32G32B32FLOAT => (3, Channel::F32),
        Format::R32G32B32A32FLOAT => (4, Channel::F32),
    };
    let texel_bytes = channels * channel.bytes();
    let texel_count = (image.width as usize).saturating_mul(image.height as usize);
    if texel_count == 0 {
        return Err(format!("image {index} is empty"));
    }
    if texel_count.checked_mul(texel_bytes) != Some(image.pixels.len()) {
        return Err(format!(
            "image {index} has {} bytes of pixel data, not what {}x{} {:?} needs",
            image.pixels.len(),
            image.width,
            image.height,
            image.format
        ));
    }
    let texels = image
        .pixels
        .chunks_exact(texel_bytes)
        .map(|texel| {
            let c = |k| channel.read(texel, k);
            let rgba = match channels {
                1 => Vec4::new(c(0), c(0), c(0), 1.0),
                2 => Vec4::new(c(0), c(0), c(0), c(1)),
                3 => Vec4::new(c(0), c(1), c(2), 1.0),
                _ => Vec4::new(c(0), c(1), c(2), c(3)),
            };
            if srgb {
                rgba.truncate().map(srgb_to_linear).extend(rgba.w)
            } else {
                rgba
            }
        })
        .collect();
    Ok(Texture { width: image.width, height: image.height, texels, tex_coord, uv_transform })
}

/// KHR_texture_transform's `translation · rotation · scale`, the rotation
/// matrix as the extension's GLSL has it (columns (cos, sin), (−sin, cos)):
/// `(u, v) → (cos·u − sin·v, sin·u + cos·v)`.
pub(super) fn uv_transform(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> glam::Affine2 {
    let linear = glam::Mat2::from_angle(rotation) * glam::Mat2::from_diagonal(Vec2::from(scale));
    glam::Affine2::from_mat2_translation(linear, Vec2::from(offset))
}

/// The channel encodings of [`gltf::image::Format`].
#[derive(Clone, Copy)]
enum Channel {
    U8,
    U16,
    F32,
}

impl Channel {
    fn bytes(self) -> usize {
        match self {
            Channel::U8 => 1,
            Channel::U16 => 2,
            Channel::F32 => 4,
        }
    }

    /// Channel `k` of a texel, normalised to [0, 1] for the integer
    /// encodings. Image data is in native byte order: the image crate
    /// decodes into typed buffers and gltf hands over their bytes.
    fn read(self, texel: &[u8], k: usize) -> f32 {
        let at = k * self.bytes();
        match self {
            Channel::U8 => f32::from(texel[at]) / 255.0,
            Channel::U16 => f32::from(u16::from_ne_bytes([texel[at], texel[at + 1]])) / 65535.0,
            Channel::F32 => f32::from_ne_bytes([texel[at], texel[at + 1], texel[at + 2], texel[at + 3]]),
        }
    }
}

/// The sRGB EOTF (IEC 61966-2-1).
pub(super) fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}
