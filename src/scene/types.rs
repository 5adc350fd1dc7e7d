//! What an imported scene is: instances in world space, materials,
//! cameras, lights and nodes.

use std::path::PathBuf;

use glam::{Mat4, Vec2, Vec3, Vec4};

use crate::scene::tessellation::Tessellation;

/// A glTF scene, flattened to world space.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The file this scene was read from (for messages).
    pub path: PathBuf,
    pub instances: Vec<MeshInstance>,
    pub materials: Vec<Material>,
    /// Perspective cameras placed by the scene's nodes, in node order.
    pub cameras: Vec<SceneCamera>,
    /// KHR_lights_punctual lights placed by the scene's nodes.
    pub lights: Vec<PunctualLight>,
    /// Every node of the scene with its world transform, meshes or not
    /// (empties such as an `IrradianceVolume` marker included).
    pub nodes: Vec<SceneNode>,
    /// Warnings met while importing (skipped primitives, and so on), each
    /// naming the mesh it concerns.
    pub warnings: Vec<String>,
}

/// A perspective camera: it looks along its node's −Z, +Y up.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneCamera {
    pub name: String,
    pub world: Mat4,
    /// Vertical field of view, radians.
    pub yfov: f32,
    pub aspect_ratio: Option<f32>,
    pub znear: f32,
}

/// What kind of KHR_lights_punctual light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    /// Infinitely far away; `intensity` is illuminance in lux.
    Directional,
    /// `intensity` is luminous intensity in candela.
    Point,
    /// A point light limited to a cone around `direction`, angles in radians.
    Spot { inner_cone_angle: f32, outer_cone_angle: f32 },
    /// A point sampled on an emissive surface (not a glTF light): it
    /// emits on the side `direction` points to, and `intensity` is the
    /// surface's radiance. It stands for `weight` of `patch`, whose light
    /// it carries (see `crate::bake::emitters`).
    EmitterSample { patch: EmitterPatch, weight: f32 },
}

/// The planar piece of an emitter whose light emitter samples carry: a
/// triangle, or a parallelogram whose corners beside `corners[0]` are
/// `corners[1]` and `corners[2]` (the fourth lies across from it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmitterPatch {
    pub corners: [Vec3; 3],
    pub parallelogram: bool,
}

impl EmitterPatch {
    pub fn triangle(corners: [Vec3; 3]) -> Self {
        EmitterPatch { corners, parallelogram: false }
    }

    pub fn area(&self) -> f32 {
        let [a, b, c] = self.corners;
        let parallelogram = (b - a).cross(c - a).length();
        if self.parallelogram {
            parallelogram
        } else {
            0.5 * parallelogram
        }
    }

    /// The one or two triangles it is made of.
    pub fn triangles(&self) -> impl Iterator<Item = [Vec3; 3]> {
        let [a, b, c] = self.corners;
        std::iter::once([a, b, c]).chain(self.parallelogram.then_some([b, b + c - a, c]))
    }
}

/// A punctual light in world space.
#[derive(Debug, Clone, PartialEq)]
pub struct PunctualLight {
    pub name: String,
    pub kind: LightKind,
    /// Linear RGB colour times intensity.
    pub intensity: Vec3,
    /// Distance where the light's influence ends (the spec's smooth window).
    pub range: Option<f32>,
    pub position: Vec3,
    /// The direction the light travels (the node's −Z), unit length.
    pub direction: Vec3,
}

/// A node of the scene and where it sits.
#[derive(Debug, Clone)]
pub struct SceneNode {
    /// The node's name, or `node<index>` when it has none.
    pub name: String,
    pub index: usize,
    pub world: glam::Mat4,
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
    /// The lightmap's size when its UVs were generated for it
    /// ([`crate::scene::unwrap`]): their padding holds at this size only.
    pub lightmap_size: Option<[u32; 2]>,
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
    /// KHR_texture_transform: texture coordinates are `uv_transform · uv`
    /// (identity without the extension).
    pub uv_transform: glam::Affine2,
}

/// What the diffuse bake needs from a glTF material.
#[derive(Debug, Clone)]
pub struct Material {
    pub name: String,
    pub base_color_factor: Vec4,
    pub base_color_texture: Option<Texture>,
    pub metallic_factor: f32,
    pub roughness_factor: f32,
    /// metallicRoughness texture; metallic is its blue channel, roughness
    /// its green.
    pub metallic_roughness_texture: Option<Texture>,
    /// emissiveFactor × KHR_materials_emissive_strength.
    pub emissive: Vec3,
    pub emissive_texture: Option<Texture>,
    pub double_sided: bool,
    /// `alphaMode: MASK`'s `alphaCutoff` (0.5 when absent): the surface is
    /// there only where its alpha (baseColorFactor.a × baseColorTexture.a)
    /// is at least this. `None` for OPAQUE, and for BLEND, which a diffuse
    /// bake treats as opaque.
    pub alpha_cutoff: Option<f32>,
    /// How the surface is tessellated at run time, and so in the bake.
    pub tessellation: Option<Tessellation>,
}
