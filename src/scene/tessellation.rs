//! How a material's surface is tessellated at run time, as the glTF file
//! describes it: the bake tessellates the same way, so that displaced and
//! smoothed surfaces shadow, occlude and receive light as the player sees
//! them (`glsl/tessellation.glsl` is the math, `crate::bake::tessellation`
//! the host side).
//!
//! Two sources, both on the material:
//!
//! - `extensions.KHR_materials_displacement` (the proposal of glTF issue
//!   #948): `displacementGeometryTexture` (a textureInfo, or a bare texture
//!   index; its red channel), `displacementGeometryFactor` (default 1) and
//!   `displacementGeometryOffset` (default 0), in metres: the surface moves
//!   along its normal by offset + factor × texture, or offset + factor
//!   without a texture.
//! - `extras.bundlebake.tessellation`: `mode` (`"flat"`, `"pn"` or
//!   `"phong"`), `alpha` (Phong's shape factor, default 0.75), `edgeLength`
//!   (the target world edge length in metres, default 0.1) and `maxLevel`
//!   (1 to 64, default 16).
//!
//! A displaced material without the extras tessellates flat with the
//! defaults. [`TessellationOverride`] replaces either for a whole bake.

use serde_json::Value;

use crate::scene::types::{Material, Texture};

/// The largest level every Vulkan device tessellates to
/// (`maxTessellationGenerationLevel` is at least 64).
pub const MAX_TESSELLATION_LEVEL: u32 = 64;
const DEFAULT_EDGE_LENGTH: f32 = 0.1;
const DEFAULT_MAX_LEVEL: u32 = 16;
const DEFAULT_PHONG_ALPHA: f32 = 0.75;

/// The surface a tessellated triangle follows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TessellationMode {
    /// The base triangle itself (only displacement moves it).
    Flat,
    /// PN triangles (Vlachos et al. 2001).
    Pn,
    /// Phong tessellation (Boubekeur and Alexa 2008) with shape factor
    /// `alpha` in [0, 1].
    Phong { alpha: f32 },
}

impl TessellationMode {
    pub fn name(self) -> &'static str {
        match self {
            TessellationMode::Flat => "flat",
            TessellationMode::Pn => "pn",
            TessellationMode::Phong { .. } => "phong",
        }
    }
}

/// Displacement along the tessellated surface's normal, in metres.
#[derive(Debug, Clone)]
pub struct Displacement {
    /// Its red channel is the displacement; none means one everywhere.
    pub texture: Option<Texture>,
    pub factor: f32,
    pub offset: f32,
}

impl Displacement {
    /// The range of displacement this material can produce, in metres.
    pub fn range(&self) -> (f32, f32) {
        let (lo, hi) = match &self.texture {
            Some(texture) => texture.texels.iter().fold((f32::MAX, f32::MIN), |(lo, hi), t| (lo.min(t.x), hi.max(t.x))),
            None => (1.0, 1.0),
        };
        let (a, b) = (self.offset + self.factor * lo, self.offset + self.factor * hi);
        (a.min(b), a.max(b))
    }
}

/// How one material tessellates.
#[derive(Debug, Clone)]
pub struct Tessellation {
    pub mode: TessellationMode,
    /// Target world-space edge length, metres.
    pub edge_length: f32,
    /// Largest level, 1 to [`MAX_TESSELLATION_LEVEL`].
    pub max_level: u32,
    pub displacement: Option<Displacement>,
}

impl Tessellation {
    fn with_defaults(mode: TessellationMode) -> Self {
        Tessellation { mode, edge_length: DEFAULT_EDGE_LENGTH, max_level: DEFAULT_MAX_LEVEL, displacement: None }
    }
}

/// `--tessellation`, `--tessellation-edge` and `--tessellation-max-level`:
/// one tessellation for a whole bake.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TessellationOverride {
    /// `Off` bakes the base meshes, displacement dropped; a mode
    /// tessellates every material in that mode.
    pub mode: Option<TessellationModeSetting>,
    pub edge_length: Option<f32>,
    pub max_level: Option<u32>,
}

/// [`TessellationMode`] as a setting (bake.json keeps it).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase", tag = "mode")]
pub enum TessellationModeSetting {
    Off,
    Flat,
    Pn,
    Phong { alpha: f32 },
}

impl TessellationModeSetting {
    /// The mode, or `None` for `Off`.
    fn mode(self) -> Option<TessellationMode> {
        match self {
            TessellationModeSetting::Off => None,
            TessellationModeSetting::Flat => Some(TessellationMode::Flat),
            TessellationModeSetting::Pn => Some(TessellationMode::Pn),
            TessellationModeSetting::Phong { alpha } => Some(TessellationMode::Phong { alpha }),
        }
    }
}

impl TessellationOverride {
    pub fn is_empty(&self) -> bool {
        *self == TessellationOverride::default()
    }

    /// Parses `--tessellation`: `off`, `flat`, `pn`, `phong` or
    /// `phong=ALPHA`.
    pub fn parse_mode(text: &str) -> Result<TessellationModeSetting, String> {
        match text {
            "off" => Ok(TessellationModeSetting::Off),
            "flat" => Ok(TessellationModeSetting::Flat),
            "pn" => Ok(TessellationModeSetting::Pn),
            "phong" => Ok(TessellationModeSetting::Phong { alpha: DEFAULT_PHONG_ALPHA }),
            _ => {
                let alpha = text
                    .strip_prefix("phong=")
                    .and_then(|a| a.parse::<f32>().ok())
                    .filter(|a| (0.0..=1.0).contains(a))
                    .ok_or_else(|| {
                        format!("'{text}' is not off, flat, pn, phong or phong=ALPHA with ALPHA in [0, 1]")
                    })?;
                Ok(TessellationModeSetting::Phong { alpha })
            }
        }
    }

    /// Applies the override to every material.
    pub fn apply(&self, materials: &mut [Material]) {
        for material in materials {
            match self.mode.map(TessellationModeSetting::mode) {
                Some(None) => material.tessellation = None,
                Some(Some(mode)) => {
                    material.tessellation.get_or_insert_with(|| Tessellation::with_defaults(mode)).mode = mode;
                }
                None => {}
            }
            if let Some(tessellation) = &mut material.tessellation {
                if let Some(edge_length) = self.edge_length {
                    tessellation.edge_length = edge_length;
                }
                if let Some(max_level) = self.max_level {
                    tessellation.max_level = max_level;
                }
            }
        }
    }
}

/// Reads a material's tessellation from its extension and extras; `texture`
/// decodes a displacement texture (index, texCoord, KHR_texture_transform
/// of the textureInfo). The error names the field.
pub(super) fn material_tessellation(
    extension: Option<&Value>,
    extras: Option<&Value>,
    texture: impl Fn(&Value) -> Result<Texture, String>,
) -> Result<Option<Tessellation>, String> {
    let displacement = extension
        .map(|ext| -> Result<Displacement, String> {
            let number = |key: &str, default: f32| finite_number(ext, "KHR_materials_displacement", key, default);
            let texture = ext
                .get("displacementGeometryTexture")
                .map(|info| texture(info).map_err(|p| format!("KHR_materials_displacement texture: {p}")))
                .transpose()?;
            Ok(Displacement {
                texture,
                factor: number("displacementGeometryFactor", 1.0)?,
                offset: number("displacementGeometryOffset", 0.0)?,
            })
        })
        .transpose()?;
    let settings = extras.and_then(|e| e.get("bundlebake")).and_then(|b| b.get("tessellation"));
    let mut tessellation = match settings {
        Some(settings) => Some(parse_settings(settings)?),
        None => displacement.as_ref().map(|_| Tessellation::with_defaults(TessellationMode::Flat)),
    };
    if let Some(tessellation) = &mut tessellation {
        tessellation.displacement = displacement;
    }
    Ok(tessellation)
}

/// `object.key` as a finite number, `default` when absent; the error names
/// `path.key`.
fn finite_number(object: &Value, path: &str, key: &str, default: f32) -> Result<f32, String> {
    match object.get(key) {
        None => Ok(default),
        Some(v) => v
            .as_f64()
            .map(|x| x as f32)
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("{path}.{key} is not a finite number")),
    }
}

fn parse_settings(settings: &Value) -> Result<Tessellation, String> {
    let field = |key: &str| settings.get(key);
    let number = |key: &str, default: f32| finite_number(settings, "extras.bundlebake.tessellation", key, default);
    let alpha = number("alpha", DEFAULT_PHONG_ALPHA)?;
    let mode = match field("mode").and_then(Value::as_str) {
        Some("flat") | None => TessellationMode::Flat,
        Some("pn") => TessellationMode::Pn,
        Some("phong") if (0.0..=1.0).contains(&alpha) => TessellationMode::Phong { alpha },
        Some("phong") => return Err(format!("extras.bundlebake.tessellation.alpha {alpha} is not in [0, 1]")),
        Some(other) => {
            return Err(format!("extras.bundlebake.tessellation.mode '{other}' is not flat, pn or phong"));
        }
    };
    let edge_length = number("edgeLength", DEFAULT_EDGE_LENGTH)?;
    if edge_length <= 0.0 {
        return Err(format!("extras.bundlebake.tessellation.edgeLength {edge_length} is not positive"));
    }
    let max_level = match field("maxLevel") {
        None => DEFAULT_MAX_LEVEL,
        Some(v) => v.as_u64().filter(|&l| (1..=u64::from(MAX_TESSELLATION_LEVEL)).contains(&l)).ok_or_else(|| {
            format!("extras.bundlebake.tessellation.maxLevel must be an integer from 1 to {MAX_TESSELLATION_LEVEL}")
        })? as u32,
    };
    Ok(Tessellation { mode, edge_length, max_level, displacement: None })
}
