//! Scene import: a glTF 2.0 file flattened into world-space triangle meshes.
//!
//! Every mesh instance of the default scene (a node that references a mesh,
//! at any depth) becomes one [`MeshInstance`] with its vertices already in
//! world space, so the bake never has to walk the node tree again. Each
//! instance is one lightmap (when it has the lightmap UV set) and all of its
//! primitives share that lightmap. Materials are resolved to what a diffuse
//! baker needs: diffuse albedo, emitted radiance and sidedness, with their
//! textures decoded so that they can be sampled on the CPU.
//!
//! Conventions (glTF 2.0): metres, right-handed, +Y up; a front face winds
//! counter-clockwise; a node whose world transform mirrors (negative
//! determinant) has its winding flipped so that front faces stay front faces.
//! A primitive without NORMAL gets flat face normals. Triangle strips and
//! fans are converted to triangle lists; points and lines are skipped with
//! a warning, since they have no area to receive or reflect light.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3, Vec4};

use crate::error::BakeError;

/// A glTF scene, flattened to world space.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The file this scene was read from (for messages).
    pub path: PathBuf,
    pub instances: Vec<MeshInstance>,
    pub materials: Vec<Material>,
    /// Warnings met while importing (skipped primitives, and so on), each
    /// naming the mesh it concerns.
    pub warnings: Vec<String>,
}

/// One mesh referenced by one node: the unit that owns a lightmap.
#[derive(Debug, Clone)]
pub struct MeshInstance {
    /// The node's name, or `node<index>` when it has none.
    pub node_name: String,
    pub node_index: usize,
    /// The mesh's name, or `mesh<index>` when it has none.
    pub mesh_name: String,
    pub mesh_index: usize,
    /// World-space vertex positions.
    pub positions: Vec<Vec3>,
    /// World-space unit shading normals, one per vertex.
    pub normals: Vec<Vec3>,
    /// TEXCOORD_n per vertex, for every n up to the highest set any
    /// primitive of the mesh has (zeros where a primitive lacks a set).
    /// Material textures are sampled with `texcoords[texture.tex_coord]`.
    pub texcoords: Vec<Vec<Vec2>>,
    /// The lightmap UV set per vertex, when every primitive of the mesh has
    /// it. `None` makes the instance an occluder/emitter without a lightmap.
    pub lightmap_uv: Option<Vec<Vec2>>,
    /// COLOR_0 per vertex as linear RGBA (ones when absent).
    pub colors: Vec<Vec4>,
    /// Triangles as indices into the vertex arrays, front face
    /// counter-clockwise in world space.
    pub triangles: Vec<[u32; 3]>,
    /// Index into [`Scene::materials`] per triangle.
    pub triangle_materials: Vec<u32>,
}

/// A texture decoded to linear floating-point RGBA.
#[derive(Debug, Clone)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    /// Row-major, row 0 at v = 0, linear (sRGB decoded where the glTF
    /// spec says the texture is sRGB).
    pub texels: Vec<Vec4>,
    /// Which TEXCOORD_n the material samples this texture with.
    pub tex_coord: u32,
}

/// What the diffuse bake needs from a glTF material.
#[derive(Debug, Clone)]
pub struct Material {
    pub name: String,
    pub base_color_factor: Vec4,
    pub base_color_texture: Option<Texture>,
    pub metallic_factor: f32,
    /// metallicRoughness texture; metallic is its blue channel.
    pub metallic_roughness_texture: Option<Texture>,
    /// emissiveFactor × KHR_materials_emissive_strength.
    pub emissive: Vec3,
    pub emissive_texture: Option<Texture>,
    pub double_sided: bool,
}
