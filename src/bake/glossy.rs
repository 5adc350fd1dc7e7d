//! Glossy interreflection through a transfer atlas (Hermes et al. 2010,
//! "Global Illumination using Parallel Global Ray-Bundles").
//!
//! Lightmaps stay irradiance; what changes is the light that reaches them
//! by way of glossy surfaces. A glossy surface reflects, besides its
//! diffuse part `baseColor·(1 − metallic)/π` (the radiance cache), glTF's
//! specular lobe: GGX with Smith visibility and Schlick Fresnel,
//! F0 = mix(0.04, baseColor, metallic), α = roughness² (glTF 2.0,
//! Appendix B). Within each pass, the receiver that met radiance L along
//! direction ω_k writes to the atlas the radiance its lobe sends toward the
//! next direction ω_k+1, `f_r(ω_j → ω_k+1)·L_j·cos θ_j·2π` (uniform
//! hemisphere samples, pdf 1/2π) averaged over the radiance L_j it met in
//! its last `GLOSSY_HISTORY` directions j (one sample alone leaves a
//! peaked lobe to one random pair of directions), and the next direction's
//! raster adds it to the surface's fragments (`glsl/transfer_atlas.glsl`). Over a pass every
//! receiver so sees every glossy surface's reflection, chains of them
//! included. Direct light (sun, point, spot and emitter samples) feeds the
//! atlas too, exactly, as one light from its combined direction (the light
//! passes' moments): exact for one light, an approximation for several.
//! It belongs to passes whose cache is the whole outgoing light (the first
//! and the final pass of converged bounces, every Jacobi pass), as the sky.
//!
//! **Order.** A fixed stratified order puts consecutive pairs (ω_k, ω_k+1)
//! on a low-dimensional set and biases the transfer; every pass's
//! directions are in an order drawn from the seed and the pass
//! ([`crate::directions::bundle_directions`]). A pass first traces its
//! first [`GLOSSY_WARM_UP`] directions once more, untallied, so that its
//! first directions meet an atlas and histories already filled.
//!
//! **Which surfaces.** A texel is glossy where its material is metallic
//! (F0 above a dielectric's) or its roughness is below
//! [`GLOSSY_ROUGHNESS_LIMIT`]; rougher dielectrics stay Lambertian (their
//! 4% lobe is dropped). Roughness under
//! [`MIN_ROUGHNESS`] is baked as that, with a warning: a narrow lobe is
//! hit by too few of the shared random directions, and a mirror (a delta
//! lobe) by none. The texel-major CPU backend traces the same model with
//! one extra ray per glossy hit, drawn from the lobe ([`sample_lobe`]).

use glam::Vec3;

use crate::bake::texels::{Receivers, Specular, TexelData};
use crate::gpu::interface::GlossyReceiver;
use crate::gpu::shared;
use crate::scene::{Material, Scene};

/// Dielectrics at least this rough are baked Lambertian: their 4% lobe is
/// wider than about 20°, and a lightmap gains little from it for what the
/// atlas costs (Sponza's textures make 85% of its texels glossy at 0.7,
/// 10% at 0.4 for +0.3% of its light and +52% of its bake time, 2% at 0.3).
pub const GLOSSY_ROUGHNESS_LIMIT: f32 = 0.3;
/// Directions a pass that uses the atlas (and has at least four times as
/// many) traces before it, untallied, so that its histories start full and
/// its glossy chains warm: each link of a chain lags about half the history
/// behind the last, and a pass that started cold would average in its
/// early, short chains. More would warm long chains further (a white metal
/// room: 19.8 cold, 22.5 with 256, against 26.2) at the price of as many
/// more bundle passes.
pub const GLOSSY_WARM_UP: usize = 64;
/// Smoother surfaces are baked at this roughness.
pub const MIN_ROUGHNESS: f32 = 0.25;

/// `--glossy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GlossyMode {
    /// Glossy materials reflect through the transfer atlas.
    #[default]
    On,
    /// Every surface Lambertian (the atlas is not allocated).
    Off,
    /// Every surface's diffuse reflection routed through the atlas instead
    /// of the radiance cache: a check of the atlas against the diffuse path.
    LambertThroughAtlas,
}

/// Whether a material reflects glossily (see the module doc).
pub fn material_is_glossy(material: &Material) -> bool {
    material.metallic_factor > 0.0 || material.roughness_factor < GLOSSY_ROUGHNESS_LIMIT
}

/// The glossy materials of a scene, for `bake.json`, and the warnings of
/// those baked rougher than they are.
pub fn glossy_materials(scene: &Scene, mode: GlossyMode) -> (Vec<String>, Vec<String>) {
    if mode != GlossyMode::On {
        return (Vec::new(), Vec::new());
    }
    let glossy: Vec<&Material> = scene.materials.iter().filter(|m| material_is_glossy(m)).collect();
    let warnings = glossy
        .iter()
        .filter(|m| m.roughness_factor < MIN_ROUGHNESS)
        .map(|m| {
            format!(
                "material '{}' has roughness {:.2}: it is baked as glossy at roughness {MIN_ROUGHNESS} (a mirror \
                 cannot be baked with shared random directions)",
                m.name, m.roughness_factor
            )
        })
        .collect();
    (glossy.iter().map(|m| m.name.clone()).collect(), warnings)
}

/// The atlas's view of every receiver; `None` when nothing goes through
/// the atlas.
/// Each glossy one gets its own `GLOSSY_HISTORY` slots, in order.
fn glossy_receivers(receivers: &Receivers, mode: GlossyMode) -> Option<Vec<GlossyReceiver>> {
    let mut slots = 0u32;
    let mut lobe = |r: usize| -> GlossyReceiver {
        let Specular { f0, roughness, glossy_material } = receivers.specular[r];
        let (model, rgb, alpha) = match mode {
            GlossyMode::Off => (shared::GLOSSY_NONE, Vec3::ZERO, 0.0),
            GlossyMode::LambertThroughAtlas => (shared::GLOSSY_LAMBERT, receivers.albedo[r], 0.0),
            GlossyMode::On if glossy_material && receiver_is_glossy(f0, roughness) => {
                let roughness = roughness.max(MIN_ROUGHNESS);
                (shared::GLOSSY_GGX, f0, roughness * roughness)
            }
            GlossyMode::On => (shared::GLOSSY_NONE, Vec3::ZERO, 0.0),
        };
        let history = slots;
        if model != shared::GLOSSY_NONE {
            slots += shared::GLOSSY_HISTORY;
        }
        GlossyReceiver {
            f0_alpha: rgb.extend(alpha).to_array(),
            model,
            cache_entry: receivers.cache_index[r],
            history,
            padding: 0,
        }
    };
    let all: Vec<GlossyReceiver> = (0..receivers.len()).map(&mut lobe).collect();
    all.iter().any(|g| g.model != shared::GLOSSY_NONE).then_some(all)
}

/// A receiver of a glossy material reflects through the atlas where its
/// own texels are: metallic at all (F0 above a dielectric's 0.04) or
/// smooth (a material whose metalness and roughness come from a texture
/// may be glossy in places only).
fn receiver_is_glossy(f0: Vec3, roughness: f32) -> bool {
    f0.max_element() > 0.045 || roughness < GLOSSY_ROUGHNESS_LIMIT
}

/// How many of the lobes reflect through the atlas.
pub fn glossy_count(lobes: &[GlossyReceiver]) -> usize {
    lobes.iter().filter(|g| g.model != shared::GLOSSY_NONE).count()
}

/// Slots of the glossy history the lobes use.
pub fn history_slots(lobes: &[GlossyReceiver]) -> u32 {
    glossy_count(lobes) as u32 * shared::GLOSSY_HISTORY
}

/// The bake stage that decides, once for both backends, what reflects
/// through the atlas under `mode`: every receiver's lobe, and for the
/// atlas check every surface's diffuse reflection (whose fragments then
/// all read the atlas).
pub fn route_through_atlas(texels: &mut TexelData, mode: GlossyMode) {
    texels.glossy_lobes = glossy_receivers(&texels.receivers, mode);
    texels.diffuse_through_atlas = mode == GlossyMode::LambertThroughAtlas;
    if texels.diffuse_through_atlas {
        texels.vertices.iter_mut().for_each(|v| v.flags |= shared::VERTEX_FLAG_GLOSSY);
    }
}

/// `glossy_brdf` of `glsl/brdf.glsl`: f_r for light from `wi` leaving
/// toward `wo` at a surface of normal `n`, without the cosine.
pub fn glossy_brdf(g: &GlossyReceiver, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
    let (n_l, n_v) = (n.dot(wi), n.dot(wo));
    if n_l <= 0.0 || n_v <= 0.0 {
        return Vec3::ZERO;
    }
    let rgb = Vec3::new(g.f0_alpha[0], g.f0_alpha[1], g.f0_alpha[2]);
    if g.model == shared::GLOSSY_LAMBERT {
        return rgb / std::f32::consts::PI;
    }
    ggx_specular(rgb, g.f0_alpha[3], n, wi, wo)
}

/// glTF's specular BRDF: GGX distribution of alpha `alpha`, Smith
/// visibility (separable, as the specification's appendix writes it) and
/// Schlick's Fresnel from `f0`.
pub fn ggx_specular(f0: Vec3, alpha: f32, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
    let (n_l, n_v) = (n.dot(wi), n.dot(wo));
    if n_l <= 0.0 || n_v <= 0.0 {
        return Vec3::ZERO;
    }
    let a2 = alpha * alpha;
    let h = (wi + wo).normalize();
    let (n_h, v_h) = (n.dot(h).max(0.0), wo.dot(h).max(0.0));
    let q = n_h * n_h * (a2 - 1.0) + 1.0;
    let distribution = a2 / (std::f32::consts::PI * q * q);
    let visibility =
        1.0 / ((n_l + (a2 + (1.0 - a2) * n_l * n_l).sqrt()) * (n_v + (a2 + (1.0 - a2) * n_v * n_v).sqrt()));
    let fresnel = f0 + (Vec3::ONE - f0) * (1.0 - v_h).clamp(0.0, 1.0).powi(5);
    fresnel * (distribution * visibility)
}

/// A direction to continue a path from a surface with lobe `g` seen from
/// `wo` (shading normal `ns`, geometric `ng`), drawn in proportion to the
/// lobe (GGX's distribution of half vectors; the cosine for Lambert), and
/// the path weight f_r·cos/pdf; `None` where the draw leaves the
/// hemisphere. The texel-major tracer's glossy paths use it: uniform draws
/// of a peaked lobe are heavy-tailed.
pub fn sample_lobe(g: &GlossyReceiver, ns: Vec3, ng: Vec3, wo: Vec3, u: (f32, f32)) -> Option<(Vec3, Vec3)> {
    let (t, b) = ns.any_orthonormal_pair();
    let phi = std::f32::consts::TAU * u.1;
    let local = |cos: f32| {
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        (t * (sin * phi.cos()) + b * (sin * phi.sin()) + ns * cos).normalize()
    };
    let rgb = Vec3::new(g.f0_alpha[0], g.f0_alpha[1], g.f0_alpha[2]);
    let (wi, weight) = if g.model == shared::GLOSSY_LAMBERT {
        let wi = local((1.0 - u.0).max(0.0).sqrt());
        (wi, rgb)
    } else {
        let a2 = g.f0_alpha[3] * g.f0_alpha[3];
        let cos_h = (1.0 / (1.0 + a2 * u.0 / (1.0 - u.0).max(1e-7))).sqrt();
        let h = local(cos_h);
        let v_h = wo.dot(h);
        if v_h <= 0.0 {
            return None;
        }
        let wi = 2.0 * v_h * h - wo;
        let q = cos_h * cos_h * (a2 - 1.0) + 1.0;
        let pdf = a2 / (std::f32::consts::PI * q * q) * cos_h / (4.0 * v_h);
        (wi, glossy_brdf(g, ns, wi, wo) * (ns.dot(wi).max(0.0) / pdf.max(1e-12)))
    };
    (wi.dot(ng) > 0.0 && wi.dot(ns) > 0.0).then_some((wi, weight))
}

/// The light passes' combined direct light at a receiver, as the atlas
/// reflects it: its irradiance perpendicular to its direction, per channel,
/// and the direction (luminance-weighted).
pub fn direct_light_direction(moments: &crate::bake::resolve::RadianceMoments) -> Option<(Vec3, Vec3)> {
    let luminance = |c: Vec3| c.dot(Vec3::new(0.2126, 0.7152, 0.0722));
    let vector = Vec3::new(luminance(moments.x), luminance(moments.y), luminance(moments.z));
    vector.try_normalize().map(|l| (moments.total, l))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_specular_lobe_conserves_energy_and_peaks_at_the_mirror_direction() {
        let n = Vec3::Z;
        let wo = Vec3::new(0.5, 0.0, 0.75f32.sqrt());
        let mirror = Vec3::new(-wo.x, -wo.y, wo.z);
        let f0 = Vec3::ONE;
        // Directional albedo of a white metal at roughness 0.3 by
        // quadrature: below one (Smith loses some energy), well above 0.8.
        let albedo =
            crate::directions::hemisphere_quadrature(400, |wi| ggx_specular(f0, 0.09, n, wi, wo).x * wi.z) as f32;
        assert!(albedo < 1.0 && albedo > 0.85, "directional albedo {albedo}");
        let peak = ggx_specular(f0, 0.09, n, mirror, wo).x;
        let off = ggx_specular(f0, 0.09, n, Vec3::new(0.3, 0.4, 0.866).normalize(), wo).x;
        assert!(peak > 10.0 * off);
    }
}
