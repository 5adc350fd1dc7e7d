//! The shader interface: every struct the host shares with a shader, in one
//! place, each the mirror of the GLSL struct of the same name in
//! `glsl/shared.glsl`.
//!
//! `glsl/shared.glsl` is the source of truth for binding numbers, sizes and
//! bit fields (`build.rs` exports its `#define`s as [`super::shared`]); the
//! structs below restate its structs for the host. The test at the bottom
//! keeps the two in step: each struct's size against its `*_BYTES`
//! constant, and each field's offset against the `Offset` decorations that
//! glslang wrote into the compiled SPIR-V, in every shader that declares the
//! struct. A field added, removed or reordered on one side fails it.

use super::shared;

/// A vertex of the bundle geometry, as `bundle.vert` pulls it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BundleVertex {
    pub position: [f32; 3],
    /// Lightmap index, or the radiance-cache entry of this vertex.
    pub radiance_source: u32,
    pub lightmap_uv: [f32; 2],
    pub flags: u32,
    /// Index into the [`TessellationParams`], or `NO_TESSELLATION`.
    pub tessellation: u32,
    /// The unit normal, octahedral, as `packSnorm2x16` packs it.
    pub normal: u32,
    /// Index into the [`CutOutParams`], or `NO_CUT_OUT`.
    pub cut_out: u32,
    /// The displacement texture's UV set, its texture transform applied.
    pub displacement_uv: [f32; 2],
    /// The base colour texture's UV set, its texture transform applied
    /// (alpha-tested materials only).
    pub material_uv: [f32; 2],
    pub padding0: u32,
    pub padding1: u32,
}

/// One alpha-tested material (see `glsl/cut_outs.glsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CutOutParams {
    pub alpha_factor: f32,
    pub alpha_cutoff: f32,
    /// First texel in the cut-out texels, or `NO_CUT_OUT_TEXTURE`.
    pub texture_offset: u32,
    pub texture_width: u32,
    pub texture_height: u32,
    pub padding0: u32,
    pub padding1: u32,
    pub padding2: u32,
}

/// One point of one patch for `tessellation_check.comp`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PatchQuery {
    pub vertices: [u32; 4],
    pub coordinates: [f32; 4],
}

/// How one material tessellates (see `glsl/tessellation.glsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct TessellationParams {
    pub mode: u32,
    pub phong_alpha: f32,
    pub edge_length: f32,
    pub max_level: f32,
    pub displacement_factor: f32,
    pub displacement_offset: f32,
    /// First texel in the displacement texels, or `NO_DISPLACEMENT_TEXTURE`.
    pub displacement_texture_offset: u32,
    pub displacement_texture_width: u32,
    pub displacement_texture_height: u32,
    pub padding0: u32,
    pub padding1: u32,
    pub padding2: u32,
}

/// A receiver's specular lobe for the transfer atlas (see
/// `glsl/transfer_atlas.glsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GlossyReceiver {
    /// F0 (or the albedo, for `GLOSSY_LAMBERT`) and GGX alpha.
    pub f0_alpha: [f32; 4],
    pub model: u32,
    pub cache_entry: u32,
    /// Its first slot in the glossy history.
    pub history: u32,
    pub padding: u32,
}

/// Where a lightmap sits in the radiance cache.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LightmapInfo {
    pub cache_offset: u32,
    pub width: u32,
    pub height: u32,
    pub padding: u32,
}

/// One node of a pixel's fragment list (written and read on the GPU only;
/// the host sizes the pool by it).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FragmentNode {
    pub key: u32,
    pub radiance: u32,
    pub next: u32,
}

/// One point of a receiver's footprint, as the gather reads it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct TexelSample {
    /// xyz: the point; w: its ray class and own-surface rise together
    /// ([`TexelSample::set_ray_class`], [`TexelSample::set_own_surface_rise`]).
    pub position: [f32; 4],
    /// xyz: the shading normal; w: the edge clearance's levels in each
    /// measured direction (an integer, `src/bake/edge_clearance.rs`), as
    /// −1 − levels where the nearest surface lies nearer than the floor.
    pub shading_normal: [f32; 4],
    /// xyz: the geometric normal; w: the concavity κ (1/m) of the surface
    /// around the point (`src/bake/facet_concavity.rs`, or a tessellated
    /// patch's, `src/bake/tessellation.rs`).
    pub geometric_normal: [f32; 4],
    /// xyz: the direction along the tangent plane to the nearest other
    /// surface, of length 1 + how far that surface runs up in clearances,
    /// plus, along the geometric normal, its tilt and the levels of its
    /// runs along its foot (`edge_clearance::with_limiting_surface`); w:
    /// its distance, the edge clearance (0: none).
    pub edge: [f32; 4],
}

impl TexelSample {
    /// `position.w` holds the sample's own-surface rise R ≥ 0 (how high its
    /// own smooth surface around it rises over its tangent plane, the cap
    /// on the concavity's lift: `src/bake/facet_concavity.rs`) as R for
    /// [`shared::RAY_CLASS_FINE`] and −1 − R for
    /// [`shared::RAY_CLASS_COARSE`], as `glsl/gather.comp` reads it.
    pub fn set_ray_class(&mut self, class: u32) {
        let rise = self.own_surface_rise();
        self.position[3] = if class == shared::RAY_CLASS_COARSE { -1.0 - rise } else { rise };
    }

    /// See [`TexelSample::set_ray_class`].
    pub fn set_own_surface_rise(&mut self, rise: f32) {
        let coarse = self.ray_class() == shared::RAY_CLASS_COARSE;
        self.position[3] = if coarse { -1.0 - rise } else { rise };
    }

    pub fn ray_class(&self) -> u32 {
        if self.position[3] < 0.0 {
            shared::RAY_CLASS_COARSE
        } else {
            shared::RAY_CLASS_FINE
        }
    }

    pub fn own_surface_rise(&self) -> f32 {
        if self.position[3] < 0.0 {
            -1.0 - self.position[3]
        } else {
            self.position[3]
        }
    }
}

/// One cube of a point or spot light as the gathers read it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LightParams {
    pub position_range: [f32; 4],
    pub direction_cos_outer: [f32; 4],
    pub intensity_cos_inner: [f32; 4],
    pub emitter_corner_weight: [f32; 4],
    pub emitter_corner_area: [f32; 4],
    pub emitter_corner: [f32; 4],
    pub cube_x: [f32; 4],
    pub cube_y: [f32; 4],
}

/// Push constants of the bundle raster and the gathers: one pass of one
/// bundle (see `BundlePush` in `glsl/shared.glsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BundlePush {
    pub axis_u: [f32; 4],
    pub axis_v: [f32; 4],
    pub axis_d: [f32; 4],
    pub center_radius: [f32; 4],
    pub light: [f32; 4],
    pub virtual_resolution: u32,
    pub node_capacity: u32,
    pub direction_index: u32,
    pub texel_count: u32,
    pub pool_address: [u32; 2],
    pub tile_origin: [u32; 2],
    pub tile_extent: [u32; 2],
    pub probe_count: u32,
    pub mode: u32,
}

impl BundlePush {
    /// This pass's tile with one ray of apron beside each of its edges
    /// that is not the edge of `window` (its template's tile: the whole
    /// screen, or a split bake's window), flagged in `mode`
    /// (`MODE_FLAG_APRON_*` in `glsl/shared.glsl`).
    pub fn with_apron_within(self, window: &BundlePush) -> BundlePush {
        let (origin, extent) = (self.tile_origin, self.tile_extent);
        let end = |o: [u32; 2], e: [u32; 2], k: usize| o[k] + e[k];
        let flags = [
            (origin[0] > window.tile_origin[0], shared::MODE_FLAG_APRON_LOW_X),
            (end(origin, extent, 0) < end(window.tile_origin, window.tile_extent, 0), shared::MODE_FLAG_APRON_HIGH_X),
            (origin[1] > window.tile_origin[1], shared::MODE_FLAG_APRON_LOW_Y),
            (end(origin, extent, 1) < end(window.tile_origin, window.tile_extent, 1), shared::MODE_FLAG_APRON_HIGH_Y),
        ];
        let apron = flags.iter().filter(|f| f.0).fold(0, |bits, f| bits | f.1);
        BundlePush { mode: self.mode | apron, ..self }
    }

    /// The rectangle this pass rasterizes and keeps lists for: its tile
    /// and apron (`raster_origin`, `raster_extent` in `glsl/shared.glsl`).
    pub fn raster_rect(&self) -> ([u32; 2], [u32; 2]) {
        let flag = |bit: u32| u32::from(self.mode & bit != 0);
        let low = [flag(shared::MODE_FLAG_APRON_LOW_X), flag(shared::MODE_FLAG_APRON_LOW_Y)];
        let high = [flag(shared::MODE_FLAG_APRON_HIGH_X), flag(shared::MODE_FLAG_APRON_HIGH_Y)];
        let origin = [self.tile_origin[0] - low[0], self.tile_origin[1] - low[1]];
        let extent = [self.tile_extent[0] + low[0] + high[0], self.tile_extent[1] + low[1] + high[1]];
        (origin, extent)
    }
}

/// A vertex of the preview renderer.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PreviewVertex {
    pub position: [f32; 3],
    pub material: u32,
    pub normal: [f32; 3],
    pub lightmap: u32,
    pub material_uv: [f32; 2],
    pub lightmap_uv: [f32; 2],
    pub color: [f32; 4],
    pub displacement_uv: [f32; 2],
    pub tessellation: u32,
    pub padding: u32,
}

/// A material of the preview renderer.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PreviewMaterial {
    pub base_color: [f32; 4],
    pub emissive_two_sided: [f32; 4],
    pub texture_offset: u32,
    pub texture_width: u32,
    pub texture_height: u32,
    pub metallic: f32,
    pub emissive_texture_offset: u32,
    pub emissive_texture_width: u32,
    pub emissive_texture_height: u32,
    /// MASK's alphaCutoff; 0 for a material that is not alpha-tested.
    pub alpha_cutoff: f32,
}

/// Push constants of the preview renderer.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PreviewPush {
    pub view_projection: [f32; 16],
    pub eye: [f32; 4],
    pub exposure: f32,
    pub mode: u32,
    pub fallback_irradiance: f32,
    pub padding: u32,
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;
    use std::mem::{offset_of, size_of};

    use super::*;
    use crate::gpu::shader::SpirvSource;
    use crate::gpu::{shaders, shared};

    /// A host struct: its GLSL name, size, `*_BYTES` constant and field
    /// offsets in declaration order.
    struct HostStruct {
        name: &'static str,
        size: usize,
        declared_bytes: u32,
        fields: Vec<&'static str>,
        offsets: Vec<usize>,
    }

    macro_rules! host_struct {
        ($ty:ident, $bytes:expr, [$($field:ident),+ $(,)?]) => {
            HostStruct {
                name: stringify!($ty),
                size: size_of::<$ty>(),
                declared_bytes: $bytes,
                fields: vec![$(stringify!($field)),+],
                offsets: vec![$(offset_of!($ty, $field)),+],
            }
        };
    }

    fn host_structs() -> Vec<HostStruct> {
        vec![
            host_struct!(
                BundleVertex,
                shared::BUNDLE_VERTEX_BYTES,
                [
                    position,
                    radiance_source,
                    lightmap_uv,
                    flags,
                    tessellation,
                    normal,
                    cut_out,
                    displacement_uv,
                    material_uv,
                    padding0,
                    padding1
                ]
            ),
            host_struct!(
                CutOutParams,
                shared::CUT_OUT_PARAMS_BYTES,
                [
                    alpha_factor,
                    alpha_cutoff,
                    texture_offset,
                    texture_width,
                    texture_height,
                    padding0,
                    padding1,
                    padding2
                ]
            ),
            host_struct!(PatchQuery, shared::PATCH_QUERY_BYTES, [vertices, coordinates]),
            host_struct!(
                TessellationParams,
                shared::TESSELLATION_PARAMS_BYTES,
                [
                    mode,
                    phong_alpha,
                    edge_length,
                    max_level,
                    displacement_factor,
                    displacement_offset,
                    displacement_texture_offset,
                    displacement_texture_width,
                    displacement_texture_height,
                    padding0,
                    padding1,
                    padding2
                ]
            ),
            host_struct!(LightmapInfo, shared::LIGHTMAP_INFO_BYTES, [cache_offset, width, height, padding]),
            host_struct!(
                GlossyReceiver,
                shared::GLOSSY_RECEIVER_BYTES,
                [f0_alpha, model, cache_entry, history, padding]
            ),
            host_struct!(FragmentNode, shared::FRAGMENT_NODE_BYTES, [key, radiance, next]),
            host_struct!(TexelSample, shared::TEXEL_SAMPLE_BYTES, [position, shading_normal, geometric_normal, edge]),
            host_struct!(
                LightParams,
                shared::LIGHT_BYTES,
                [
                    position_range,
                    direction_cos_outer,
                    intensity_cos_inner,
                    emitter_corner_weight,
                    emitter_corner_area,
                    emitter_corner,
                    cube_x,
                    cube_y
                ]
            ),
            host_struct!(
                BundlePush,
                shared::BUNDLE_PUSH_BYTES,
                [
                    axis_u,
                    axis_v,
                    axis_d,
                    center_radius,
                    light,
                    virtual_resolution,
                    node_capacity,
                    direction_index,
                    texel_count,
                    pool_address,
                    tile_origin,
                    tile_extent,
                    probe_count,
                    mode
                ]
            ),
            host_struct!(
                PreviewVertex,
                shared::PREVIEW_VERTEX_BYTES,
                [
                    position,
                    material,
                    normal,
                    lightmap,
                    material_uv,
                    lightmap_uv,
                    color,
                    displacement_uv,
                    tessellation,
                    padding
                ]
            ),
            host_struct!(
                PreviewMaterial,
                shared::PREVIEW_MATERIAL_BYTES,
                [
                    base_color,
                    emissive_two_sided,
                    texture_offset,
                    texture_width,
                    texture_height,
                    metallic,
                    emissive_texture_offset,
                    emissive_texture_width,
                    emissive_texture_height,
                    alpha_cutoff
                ]
            ),
            host_struct!(
                PreviewPush,
                shared::PREVIEW_PUSH_BYTES,
                [view_projection, eye, exposure, mode, fallback_irradiance, padding]
            ),
        ]
    }

    /// What a SPIR-V module says about struct layouts: member offsets of
    /// every named struct type that has them, and every array stride. The
    /// modules of [`shaders::REFLECTION`] keep the names the optimizer
    /// strips from the ones the bake runs; layouts are the same in both.
    #[derive(Default)]
    struct SpirvLayouts {
        member_offsets: HashMap<String, Vec<Vec<u32>>>,
        array_strides: Vec<u32>,
        spec_ids: Vec<u32>,
    }

    fn spirv_layouts(spirv: &[u8]) -> SpirvLayouts {
        const OP_NAME: u32 = 5;
        const OP_DECORATE: u32 = 71;
        const OP_MEMBER_DECORATE: u32 = 72;
        const DECORATION_SPEC_ID: u32 = 1;
        const DECORATION_ARRAY_STRIDE: u32 = 6;
        const DECORATION_OFFSET: u32 = 35;
        let words: Vec<u32> = spirv.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let mut names: HashMap<u32, String> = HashMap::new();
        let mut offsets: HashMap<u32, Vec<(u32, u32)>> = HashMap::new();
        let mut layouts = SpirvLayouts::default();
        let mut at = 5;
        while at < words.len() {
            let count = ((words[at] >> 16) as usize).max(1);
            let operands = &words[at + 1..(at + count).min(words.len())];
            match words[at] & 0xffff {
                OP_NAME if !operands.is_empty() => {
                    let bytes: Vec<u8> = operands[1..].iter().flat_map(|w| w.to_le_bytes()).collect();
                    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
                    names.insert(operands[0], String::from_utf8_lossy(&bytes[..end]).into_owned());
                }
                OP_DECORATE if operands.len() >= 3 && operands[1] == DECORATION_SPEC_ID => {
                    layouts.spec_ids.push(operands[2]);
                }
                OP_DECORATE if operands.len() >= 3 && operands[1] == DECORATION_ARRAY_STRIDE => {
                    layouts.array_strides.push(operands[2]);
                }
                OP_MEMBER_DECORATE if operands.len() >= 4 && operands[2] == DECORATION_OFFSET => {
                    offsets.entry(operands[0]).or_default().push((operands[1], operands[3]));
                }
                _ => {}
            }
            at += count;
        }
        for (id, mut members) in offsets {
            members.sort();
            if let Some(name) = names.get(&id) {
                layouts.member_offsets.entry(name.clone()).or_default().push(members.iter().map(|m| m.1).collect());
            }
        }
        layouts
    }

    #[test]
    fn host_struct_sizes_match_the_shared_header() {
        for host in host_structs() {
            assert_eq!(host.size as u32, host.declared_bytes, "{}: size against its *_BYTES constant", host.name);
        }
        assert_eq!(size_of::<[f32; 4]>() as u32, shared::RADIANCE_ENTRY_BYTES);
        assert_eq!(size_of::<[f32; 4]>() as u32, shared::ACCUMULATOR_BYTES);
        assert_eq!(size_of::<[f32; 4]>() as u32, shared::PROBE_POSITION_BYTES);
        assert_eq!(size_of::<[f32; 4]>() as u32, shared::TRANSFER_ENTRY_BYTES);
        assert_eq!(size_of::<[f32; 4]>() as u32, shared::PASS_DIRECTION_BYTES);
        assert_eq!(size_of::<[[f32; 4]; 9]>() as u32, shared::PROBE_ACCUMULATOR_BYTES);
    }

    #[test]
    fn a_sample_keeps_its_ray_class_and_its_own_surface_rise_apart() {
        let mut s: TexelSample = bytemuck::Zeroable::zeroed();
        for (class, rise) in
            [(shared::RAY_CLASS_FINE, 0.0), (shared::RAY_CLASS_COARSE, 0.0), (shared::RAY_CLASS_COARSE, 0.25)]
        {
            s.set_own_surface_rise(rise);
            s.set_ray_class(class);
            assert_eq!((s.ray_class(), s.own_surface_rise()), (class, rise));
            s.set_own_surface_rise(0.5);
            assert_eq!((s.ray_class(), s.own_surface_rise()), (class, 0.5));
        }
    }

    /// Structs that shaders read as consecutive vec4 texels of a texel
    /// buffer, one member per texel, rather than from a storage buffer.
    const TEXEL_STRUCTS: [&str; 2] = ["TexelSample", "LightParams"];

    #[test]
    fn host_field_offsets_match_every_shader_that_declares_the_struct() {
        let modules: Vec<(SpirvSource, SpirvLayouts)> =
            shaders::REFLECTION.iter().map(|&s| (s, spirv_layouts(s.bytes))).collect();
        for host in host_structs().into_iter().filter(|h| !TEXEL_STRUCTS.contains(&h.name)) {
            let mut seen_in = Vec::new();
            for (shader, layouts) in &modules {
                for offsets in layouts.member_offsets.get(host.name).into_iter().flatten() {
                    let host_offsets: Vec<u32> = host.offsets.iter().map(|&o| o as u32).collect();
                    assert_eq!(offsets, &host_offsets, "{} in {}: member offsets", host.name, shader.name);
                    seen_in.push(shader.name);
                }
            }
            assert!(!seen_in.is_empty(), "{} is declared with offsets in no shader", host.name);
        }
    }

    /// A struct read as texels: its members, in the order the GLSL header
    /// declares them, are vec4s, and the host's lie one texel apart.
    #[test]
    fn texel_structs_are_vec4_members_one_texel_apart() {
        let header = include_str!("../../glsl/shared.glsl");
        for host in host_structs().into_iter().filter(|h| TEXEL_STRUCTS.contains(&h.name)) {
            let body = header
                .split_once(&format!("struct {} {{", host.name))
                .and_then(|(_, rest)| rest.split_once("};"))
                .map(|(body, _)| body)
                .unwrap_or_else(|| panic!("{} is not declared in glsl/shared.glsl", host.name));
            let members: Vec<&str> =
                body.lines().filter_map(|l| l.split("//").next()).filter(|l| l.contains(';')).collect();
            let names: Vec<&str> = members.iter().filter_map(|m| m.trim().strip_prefix("vec4 ")).collect();
            let names: Vec<&str> = names.iter().map(|n| n.trim_end_matches(';').trim()).collect();
            assert_eq!(names, host.fields, "{}: vec4 members in order", host.name);
            let texel_offsets: Vec<usize> = (0..members.len()).map(|k| 16 * k).collect();
            assert_eq!(host.offsets, texel_offsets, "{}: host offsets", host.name);
            assert_eq!(host.size, 16 * members.len(), "{}: size", host.name);
        }
    }

    #[test]
    fn every_array_stride_is_a_declared_size() {
        let declared: Vec<u32> = host_structs()
            .iter()
            .map(|h| h.declared_bytes)
            .chain([shared::RADIANCE_ENTRY_BYTES, shared::ACCUMULATOR_BYTES, shared::GLOSSY_HISTORY_SLOT_BYTES, 4])
            .collect();
        for shader in shaders::REFLECTION {
            for stride in spirv_layouts(shader.bytes).array_strides {
                assert!(declared.contains(&stride), "{}: array stride {stride} is not declared", shader.name);
            }
        }
    }

    /// The texel gather's pipelines, the probe gather's and the bundle
    /// pass's fragment stage are specialized by the constants the host sets
    /// (`TexelGather::build_pipelines`, `ProbeGather::new`,
    /// `BundleResources::new`), and only by them.
    #[test]
    fn shaders_specialize_by_the_shared_constants_alone() {
        let specialized = [
            (shaders::GATHER_COMP.name, shared::SPECIALIZATION_BUNDLE_MODE),
            (shaders::GATHER_COMP.name, shared::SPECIALIZATION_FRAGMENT_NODES),
            (shaders::PROBE_COMP.name, shared::SPECIALIZATION_FRAGMENT_NODES),
            (shaders::BUNDLE_FRAG.name, shared::SPECIALIZATION_BUNDLE_SURFACES),
            (shaders::BUNDLE_SUBGROUP_APPEND_FRAG.name, shared::SPECIALIZATION_BUNDLE_SURFACES),
        ];
        for shader in shaders::REFLECTION {
            let expected: Vec<u32> = specialized.iter().filter(|s| s.0 == shader.name).map(|s| s.1).collect();
            assert_eq!(spirv_layouts(shader.bytes).spec_ids, expected, "{}: specialization constants", shader.name);
        }
        assert_eq!(
            shared::SPECIALIZED_MODE_BITS,
            shared::MODE_MASK
                | shared::MODE_FLAG_DIRECTIONAL
                | shared::MODE_FLAG_GLOSSY
                | shared::MODE_FLAG_NO_JUNCTIONS
        );
    }
}
