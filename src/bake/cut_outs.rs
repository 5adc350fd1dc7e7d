//! Alpha-tested (`MASK`) materials in the bake: leaves, chains, fences.
//!
//! A point of such a surface is there only where its alpha,
//! baseColorFactor.a × baseColorTexture.a, is at least the material's
//! alphaCutoff, as glTF specifies and a runtime draws it. The bundle pass
//! discards the fragments that are not (`glsl/cut_outs.glsl`), so light and
//! shadow pass through the holes; the texel-major tracer skips those hits;
//! the texel stage keeps no receiver sample there, so a texel is as much
//! surface as its footprint's opaque part.
//!
//! Each alpha-tested material with a texture contributes its texture's
//! alpha channel, one float per texel, to the cut-out texels; every vertex
//! of it carries its base colour UV with the texture's transform applied
//! (affine, so it interpolates across triangles as the UV does). Vertex
//! colour alpha does not cut: the bundle geometry carries no vertex alpha.

use bytemuck::Zeroable as _;
use glam::Vec2;

use crate::bake::bilinear::sample_scalar;
use crate::gpu::interface::CutOutParams;
use crate::gpu::shared;
use crate::scene::{MeshInstance, Scene};

/// The alpha tests of a scene's materials.
#[derive(Debug, Clone, Default)]
pub struct CutOuts {
    /// One per alpha-tested material.
    pub params: Vec<CutOutParams>,
    /// The alpha channels of their base colour textures, back to back.
    pub texels: Vec<f32>,
    /// Per scene material: its index into `params`, or `NO_CUT_OUT`.
    material_cut_outs: Vec<u32>,
    /// Per instance, per vertex: the base colour UV, transform applied.
    material_uvs: Vec<Vec<Vec2>>,
}

impl CutOuts {
    pub fn new(scene: &Scene) -> Self {
        let mut cut_outs = CutOuts::default();
        for material in &scene.materials {
            let Some(alpha_cutoff) = material.alpha_cutoff else {
                cut_outs.material_cut_outs.push(shared::NO_CUT_OUT);
                continue;
            };
            let mut params = CutOutParams {
                alpha_factor: material.base_color_factor.w,
                alpha_cutoff,
                texture_offset: shared::NO_CUT_OUT_TEXTURE,
                ..CutOutParams::zeroed()
            };
            if let Some(texture) = &material.base_color_texture {
                params.texture_offset = cut_outs.texels.len() as u32;
                params.texture_width = texture.width;
                params.texture_height = texture.height;
                cut_outs.texels.extend(texture.texels.iter().map(|t| t.w));
            }
            cut_outs.material_cut_outs.push(cut_outs.params.len() as u32);
            cut_outs.params.push(params);
        }
        cut_outs.material_uvs = scene.instances.iter().map(|i| cut_outs.instance_uvs(scene, i)).collect();
        cut_outs
    }

    /// A vertex belongs to one primitive, so to one material: its UV is
    /// that material's base colour texture's.
    fn instance_uvs(&self, scene: &Scene, instance: &MeshInstance) -> Vec<Vec2> {
        let mut uvs = vec![Vec2::ZERO; instance.positions.len()];
        for (triangle, t) in instance.triangles.iter().enumerate() {
            let material = instance.triangle_materials[triangle] as usize;
            if self.material_cut_outs[material] == shared::NO_CUT_OUT {
                continue;
            }
            let Some(texture) = &scene.materials[material].base_color_texture else {
                continue;
            };
            let set = instance.texcoords.get(texture.tex_coord as usize);
            for &v in t {
                let uv = set.map_or(Vec2::ZERO, |set| set[v as usize]);
                uvs[v as usize] = texture.uv_transform.transform_point2(uv);
            }
        }
        uvs
    }

    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// The material's index into `params`, or `NO_CUT_OUT`.
    pub fn of_material(&self, material: u32) -> u32 {
        self.material_cut_outs[material as usize]
    }

    /// A vertex's base colour UV (zero unless its material is alpha-tested).
    pub fn material_uv(&self, instance: usize, vertex: usize) -> Vec2 {
        self.material_uvs[instance][vertex]
    }

    /// Whether the point at barycentric `b` of an instance's triangle is
    /// cut away.
    pub fn is_triangle_point_cut_away(&self, scene: &Scene, instance: usize, triangle: usize, b: [f32; 3]) -> bool {
        let mesh = &scene.instances[instance];
        let cut_out = self.of_material(mesh.triangle_materials[triangle]);
        if cut_out == shared::NO_CUT_OUT {
            return false;
        }
        let uvs = &self.material_uvs[instance];
        let uv = mesh.triangles[triangle].iter().zip(b).map(|(&v, w)| uvs[v as usize] * w).sum();
        self.is_cut_away(cut_out, uv)
    }

    /// `is_cut_away` of `glsl/cut_outs.glsl`.
    pub fn is_cut_away(&self, cut_out: u32, material_uv: Vec2) -> bool {
        let c = &self.params[cut_out as usize];
        let mut alpha = c.alpha_factor;
        if c.texture_offset != shared::NO_CUT_OUT_TEXTURE {
            alpha *= sample_scalar(&self.texels, c.texture_offset, c.texture_width, c.texture_height, material_uv);
        }
        alpha < c.alpha_cutoff
    }
}
