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

use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::{Mode, Semantic};

use crate::error::BakeError;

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

impl Scene {
    /// Imports the default scene of a glTF 2.0 file (`.gltf` or `.glb`), or
    /// scene 0 when the file marks none as default. `lightmap_uv_set` is the
    /// n of the TEXCOORD_n set that lays out the lightmaps.
    ///
    /// # Errors
    ///
    /// - [`BakeError::Io`] when the file itself cannot be read.
    /// - [`BakeError::Gltf`] when it is not valid glTF (including a
    ///   primitive without POSITION, which glTF validation rejects), when a
    ///   buffer or image it references cannot be loaded, or when a texture
    ///   cannot be decoded.
    /// - [`BakeError::InvalidMesh`] for bad geometry: an attribute of the
    ///   wrong type or length, an index out of range, a non-finite position,
    ///   UV or colour, or a triangle list whose length is not a multiple of 3.
    /// - [`BakeError::InvalidScene`] when there is no scene, the node graph
    ///   is not a forest, or the scene holds no triangles at all.
    pub fn load(path: &Path, lightmap_uv_set: u32) -> Result<Scene, BakeError> {
        let gltf_error = |message: String| BakeError::Gltf { path: path.to_owned(), message };
        // Reading the file here instead of through gltf::import keeps a
        // missing or unreadable scene file an Io error, apart from a missing
        // buffer or image that the file references; the steps after this are
        // the ones gltf::import takes.
        let bytes = std::fs::read(path).map_err(|source| BakeError::io(path, source))?;
        let gltf::Gltf { document, blob } = gltf::Gltf::from_slice(&bytes).map_err(|e| gltf_error(e.to_string()))?;
        let base = path.parent().unwrap_or_else(|| Path::new("."));
        let buffers = gltf::import_buffers(&document, Some(base), blob)
            .map_err(|e| gltf_error(format!("loading buffers: {e}")))?;
        let images = gltf::import_images(&document, Some(base), &buffers)
            .map_err(|e| gltf_error(format!("loading images: {e}")))?;
        let materials = document
            .materials()
            .map(|material| convert_material(&material, &images))
            .collect::<Result<Vec<_>, _>>()
            .map_err(gltf_error)?;

        let mut importer = Importer {
            path,
            buffers: &buffers,
            images: &images,
            lightmap_uv_set: lightmap_uv_set as usize,
            materials,
            default_material: None,
            warnings: Vec::new(),
            nodes: Vec::new(),
            lights: Vec::new(),
            cameras: Vec::new(),
        };
        let instances = importer.walk(&document)?;
        if instances.is_empty() {
            return Err(BakeError::InvalidScene {
                path: path.to_owned(),
                problem: "the scene has no triangles".into(),
            });
        }
        Ok(Scene {
            path: path.to_owned(),
            instances,
            materials: importer.materials,
            nodes: importer.nodes,
            lights: importer.lights,
            cameras: importer.cameras,
            warnings: importer.warnings,
        })
    }
}

impl Scene {
    /// The box around every vertex of the scene (empty, min > max, when
    /// there are none).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.instances
            .iter()
            .flat_map(|i| i.positions.iter())
            .fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), &p| (lo.min(p), hi.max(p)))
    }
}

impl Texture {
    /// Bilinearly filtered texel at `uv`, texel centres at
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
    /// Diffuse albedo in [0, 1]: (baseColorFactor × baseColorTexture ×
    /// vertex colour).rgb × (1 − metallic), metallic being metallicFactor ×
    /// the metallicRoughness texture's blue channel. `texcoords` holds the
    /// point's TEXCOORD_n values by n; a texture whose set is missing is
    /// sampled at (0, 0).
    pub fn diffuse_albedo(&self, texcoords: &[Vec2], color: Vec4) -> Vec3 {
        let base = self.base_color_factor * sample_or_one(self.base_color_texture.as_ref(), texcoords) * color;
        let metallic = (self.metallic_factor * sample_or_one(self.metallic_roughness_texture.as_ref(), texcoords).z)
            .clamp(0.0, 1.0);
        (base.truncate() * (1.0 - metallic)).clamp(Vec3::ZERO, Vec3::ONE)
    }

    /// Emitted radiance: emissive (factor × strength) × emissiveTexture.rgb.
    pub fn emission(&self, texcoords: &[Vec2]) -> Vec3 {
        self.emissive * sample_or_one(self.emissive_texture.as_ref(), texcoords).truncate()
    }
}

/// A missing texture multiplies by one, as glTF specifies.
fn sample_or_one(texture: Option<&Texture>, texcoords: &[Vec2]) -> Vec4 {
    texture.map_or(Vec4::ONE, |texture| {
        let uv = texcoords.get(texture.tex_coord as usize).copied().unwrap_or(Vec2::ZERO);
        texture.sample(uv)
    })
}

fn convert_material(material: &gltf::Material, images: &[gltf::image::Data]) -> Result<Material, String> {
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
        metallic_roughness_texture: texture(pbr.metallic_roughness_texture(), "metallicRoughness", false)?,
        emissive: Vec3::from(material.emissive_factor()) * material.emissive_strength().unwrap_or(1.0),
        emissive_texture: texture(material.emissive_texture(), "emissive", true)?,
        double_sided: material.double_sided(),
        name,
    })
}

/// Decodes an image to linear RGBA. Grey (and grey-alpha) images are
/// replicated to RGB, since that is what the image file means by them.
fn decode_texture(info: &gltf::texture::Info, images: &[gltf::image::Data], srgb: bool) -> Result<Texture, String> {
    use gltf::image::Format;

    let index = info.texture().source().index();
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
    Ok(Texture { width: image.width, height: image.height, texels, tex_coord: info.tex_coord() })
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
fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

struct Importer<'a> {
    path: &'a Path,
    buffers: &'a [gltf::buffer::Data],
    images: &'a [gltf::image::Data],
    lightmap_uv_set: usize,
    materials: Vec<Material>,
    /// Index in `materials` of the glTF default material, once a primitive
    /// without a material has needed it.
    default_material: Option<usize>,
    warnings: Vec<String>,
    nodes: Vec<SceneNode>,
    lights: Vec<PunctualLight>,
    cameras: Vec<SceneCamera>,
}

fn punctual_light(light: &gltf::khr_lights_punctual::Light, world: Mat4) -> PunctualLight {
    use gltf::khr_lights_punctual::Kind;
    let kind = match light.kind() {
        Kind::Directional => LightKind::Directional,
        Kind::Point => LightKind::Point,
        Kind::Spot { inner_cone_angle, outer_cone_angle } => LightKind::Spot { inner_cone_angle, outer_cone_angle },
    };
    PunctualLight {
        name: light.name().map_or_else(|| format!("light{}", light.index()), str::to_owned),
        kind,
        intensity: Vec3::from(light.color()) * light.intensity(),
        range: light.range(),
        position: world.transform_point3(Vec3::ZERO),
        direction: world.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Y),
    }
}

/// A node's world transform and what follows from it.
struct WorldTransform {
    matrix: Mat4,
    /// Inverse transpose of the upper 3×3, which keeps normals
    /// perpendicular to surfaces under non-uniform scale.
    normal: Mat3,
    /// A mirroring transform turns counter-clockwise triangles clockwise.
    mirrored: bool,
}

impl WorldTransform {
    fn new(matrix: Mat4) -> Self {
        let linear = Mat3::from_mat4(matrix);
        WorldTransform { matrix, normal: linear.inverse().transpose(), mirrored: linear.determinant() < 0.0 }
    }
}

#[derive(Clone, Copy)]
enum Topology {
    List,
    Strip,
    Fan,
}

impl Topology {
    /// None for points and lines, which have no area to bake.
    fn of(mode: Mode) -> Option<Topology> {
        match mode {
            Mode::Triangles => Some(Topology::List),
            Mode::TriangleStrip => Some(Topology::Strip),
            Mode::TriangleFan => Some(Topology::Fan),
            Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip => None,
        }
    }

    /// Triangle lists in glTF's winding order (glTF 2.0 §3.7.2.1: every
    /// odd strip triangle swaps its last two vertices).
    fn triangles(self, indices: &[u32]) -> Vec<[u32; 3]> {
        match self {
            Topology::List => indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
            Topology::Strip => indices
                .windows(3)
                .enumerate()
                .map(|(i, t)| if i % 2 == 0 { [t[0], t[1], t[2]] } else { [t[0], t[2], t[1]] })
                .collect(),
            Topology::Fan => match indices.split_first() {
                Some((&centre, rim)) => rim.windows(2).map(|t| [t[0], t[1], centre]).collect(),
                None => Vec::new(),
            },
        }
    }
}

/// One primitive, in world space, before it joins its instance.
struct PrimitiveData {
    positions: Vec<Vec3>,
    /// None when the primitive needs flat normals.
    normals: Option<Vec<Vec3>>,
    /// Whether the file had normals that were zero or not finite (after the
    /// node transform), so flat normals replace them.
    invalid_normals: bool,
    /// One entry per TEXCOORD set of the mesh; None where this primitive
    /// lacks the set.
    texcoords: Vec<Option<Vec<Vec2>>>,
    colors: Option<Vec<Vec4>>,
    /// Counter-clockwise in world space.
    triangles: Vec<[u32; 3]>,
}

impl PrimitiveData {
    /// Gives every triangle corner its own vertex carrying the face normal,
    /// which is how glTF defines a primitive without NORMAL.
    fn with_flat_normals(self) -> Result<PrimitiveData, String> {
        let corners: Vec<usize> = self.triangles.iter().flatten().map(|&i| i as usize).collect();
        let corner_count = u32::try_from(corners.len())
            .map_err(|_| format!("{} triangles are too many to un-weld for flat normals", self.triangles.len()))?;
        let positions = gather(&self.positions, &corners);
        let normals = positions.chunks_exact(3).flat_map(|t| [face_normal(t[0], t[1], t[2]); 3]).collect();
        Ok(PrimitiveData {
            normals: Some(normals),
            invalid_normals: self.invalid_normals,
            texcoords: self.texcoords.iter().map(|set| set.as_deref().map(|uv| gather(uv, &corners))).collect(),
            colors: self.colors.as_deref().map(|colors| gather(colors, &corners)),
            triangles: (0..corner_count).step_by(3).map(|first| [first, first + 1, first + 2]).collect(),
            positions,
        })
    }
}

fn gather<T: Copy>(values: &[T], corners: &[usize]) -> Vec<T> {
    corners.iter().map(|&i| values[i]).collect()
}

/// Unit normal of a counter-clockwise triangle. A degenerate triangle has
/// no area, so no light lands on it and any unit vector will do; +Y is
/// glTF's up.
fn face_normal(a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    (b - a).cross(c - a).normalize_or(Vec3::Y)
}

impl Importer<'_> {
    fn invalid_scene(&self, problem: String) -> BakeError {
        BakeError::InvalidScene { path: self.path.to_owned(), problem }
    }

    /// Mesh instances of the scene in depth-first node order, skipping
    /// meshes without triangles.
    fn walk(&mut self, document: &gltf::Document) -> Result<Vec<MeshInstance>, BakeError> {
        let scene = document
            .default_scene()
            .or_else(|| document.scenes().next())
            .ok_or_else(|| self.invalid_scene("the file has no scene".into()))?;
        let mut visited = vec![false; document.nodes().len()];
        let mut instances = Vec::new();
        // An explicit stack instead of recursion, so that a deep node chain
        // cannot overflow the call stack; children go on it reversed so that
        // they come off in document order.
        let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|node| (node, Mat4::IDENTITY)).collect();
        stack.reverse();
        while let Some((node, parent)) = stack.pop() {
            // glTF requires disjoint trees; a node met twice would mean a
            // cycle (an endless walk) or a node with two parents.
            if std::mem::replace(&mut visited[node.index()], true) {
                return Err(self.invalid_scene(format!(
                    "node {} is reached twice; glTF node hierarchies must be disjoint trees",
                    node.index()
                )));
            }
            let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
            self.nodes.push(SceneNode {
                name: node.name().map_or_else(|| format!("node{}", node.index()), str::to_owned),
                index: node.index(),
                world,
            });
            if let Some(camera) = node.camera() {
                if let gltf::camera::Projection::Perspective(p) = camera.projection() {
                    self.cameras.push(SceneCamera {
                        name: camera.name().map_or_else(|| format!("camera{}", camera.index()), str::to_owned),
                        world,
                        yfov: p.yfov(),
                        aspect_ratio: p.aspect_ratio(),
                        znear: p.znear(),
                    });
                }
            }
            if let Some(light) = node.light() {
                self.lights.push(punctual_light(&light, world));
            }
            if let Some(mesh) = node.mesh() {
                if let Some(instance) = self.instance(&node, &mesh, world)? {
                    instances.push(instance);
                }
            }
            let first_child = stack.len();
            stack.extend(node.children().map(|child| (child, world)));
            stack[first_child..].reverse();
        }
        Ok(instances)
    }

    /// The instance of `mesh` under `node`, or None (with a warning) when
    /// the mesh has no triangles.
    fn instance(
        &mut self,
        node: &gltf::Node,
        mesh: &gltf::Mesh,
        world: Mat4,
    ) -> Result<Option<MeshInstance>, BakeError> {
        let node_name = node.name().map_or_else(|| format!("node{}", node.index()), str::to_owned);
        let mesh_name = mesh.name().map_or_else(|| format!("mesh{}", mesh.index()), str::to_owned);
        let transform = WorldTransform::new(world);
        let set_count = mesh
            .primitives()
            .filter(|primitive| Topology::of(primitive.mode()).is_some())
            .flat_map(|primitive| primitive.attributes())
            .filter_map(|(semantic, _)| match semantic {
                Semantic::TexCoords(set) => Some(set as usize + 1),
                _ => None,
            })
            .max()
            .unwrap_or(0);

        let mut instance = MeshInstance {
            node_name: node_name.clone(),
            node_index: node.index(),
            mesh_name: mesh_name.clone(),
            mesh_index: mesh.index(),
            positions: Vec::new(),
            normals: Vec::new(),
            texcoords: vec![Vec::new(); set_count],
            lightmap_uv: None,
            colors: Vec::new(),
            triangles: Vec::new(),
            triangle_materials: Vec::new(),
        };
        let mut every_primitive_has_lightmap_uv = true;
        for primitive in mesh.primitives() {
            let mesh_error = |problem: String| BakeError::InvalidMesh {
                path: self.path.to_owned(),
                mesh: mesh_name.clone(),
                primitive: primitive.index(),
                problem,
            };
            let Some(topology) = Topology::of(primitive.mode()) else {
                self.warnings.push(format!(
                    "node '{node_name}', mesh '{mesh_name}', primitive {}: mode {:?} has no \
                     area to bake; skipped",
                    primitive.index(),
                    primitive.mode()
                ));
                continue;
            };
            let mut data =
                read_primitive(&primitive, topology, &transform, set_count, self.buffers).map_err(mesh_error)?;
            if data.invalid_normals {
                self.warnings.push(format!(
                    "node '{node_name}', mesh '{mesh_name}', primitive {}: some normals are zero \
                     or not finite in world space; using flat normals instead",
                    primitive.index()
                ));
            }
            if data.normals.is_none() {
                data = data.with_flat_normals().map_err(mesh_error)?;
            }
            let material = self.material_index(&primitive.material())?;

            let vertex_end = instance.positions.len() + data.positions.len();
            if u32::try_from(vertex_end).is_err() {
                return Err(mesh_error(format!(
                    "the mesh reaches {vertex_end} vertices, more than 32-bit indices address"
                )));
            }
            // Lossless: vertex_end, which is larger, fits in u32.
            let offset = instance.positions.len() as u32;
            instance.positions.extend(data.positions);
            instance.normals.extend(data.normals.unwrap_or_default());
            every_primitive_has_lightmap_uv &= data.texcoords.get(self.lightmap_uv_set).is_some_and(Option::is_some);
            for (all, set) in instance.texcoords.iter_mut().zip(data.texcoords) {
                match set {
                    Some(uv) => all.extend(uv),
                    None => all.resize(vertex_end, Vec2::ZERO),
                }
            }
            match data.colors {
                Some(colors) => instance.colors.extend(colors),
                None => instance.colors.resize(vertex_end, Vec4::ONE),
            }
            instance.triangle_materials.extend(std::iter::repeat_n(material, data.triangles.len()));
            instance.triangles.extend(data.triangles.iter().map(|t| t.map(|i| i + offset)));
        }

        if instance.triangles.is_empty() {
            self.warnings.push(format!("node '{node_name}', mesh '{mesh_name}': no triangles; the node is not baked"));
            return Ok(None);
        }
        if every_primitive_has_lightmap_uv {
            instance.lightmap_uv = instance.texcoords.get(self.lightmap_uv_set).cloned();
        }
        Ok(Some(instance))
    }

    /// Index in `materials` of a primitive's material; the glTF default
    /// material is appended the first time a primitive goes without one.
    fn material_index(&mut self, material: &gltf::Material) -> Result<u32, BakeError> {
        let index = match (material.index(), self.default_material) {
            (Some(index), _) | (None, Some(index)) => index,
            (None, None) => {
                let default = convert_material(material, self.images)
                    .map_err(|message| BakeError::Gltf { path: self.path.to_owned(), message })?;
                self.materials.push(default);
                let index = self.materials.len() - 1;
                self.default_material = Some(index);
                index
            }
        };
        u32::try_from(index).map_err(|_| self.invalid_scene(format!("material index {index} does not fit in 32 bits")))
    }
}

const TEXCOORD_TYPES: &[(DataType, Dimensions)] =
    &[(DataType::F32, Dimensions::Vec2), (DataType::U8, Dimensions::Vec2), (DataType::U16, Dimensions::Vec2)];
const COLOR_TYPES: &[(DataType, Dimensions)] = &[
    (DataType::F32, Dimensions::Vec3),
    (DataType::U8, Dimensions::Vec3),
    (DataType::U16, Dimensions::Vec3),
    (DataType::F32, Dimensions::Vec4),
    (DataType::U8, Dimensions::Vec4),
    (DataType::U16, Dimensions::Vec4),
];
const INDEX_TYPES: &[(DataType, Dimensions)] =
    &[(DataType::U8, Dimensions::Scalar), (DataType::U16, Dimensions::Scalar), (DataType::U32, Dimensions::Scalar)];

/// Reads one primitive into world space. Errors are the problem text of an
/// [`BakeError::InvalidMesh`].
fn read_primitive(
    primitive: &gltf::Primitive,
    topology: Topology,
    transform: &WorldTransform,
    set_count: usize,
    buffers: &[gltf::buffer::Data],
) -> Result<PrimitiveData, String> {
    let reader = primitive.reader(|buffer| buffers.get(buffer.index()).map(|data| data.0.as_slice()));

    let accessor = primitive.get(&Semantic::Positions).ok_or("it has no POSITION attribute")?;
    let local = read_attribute(&accessor, "POSITION", &[(DataType::F32, Dimensions::Vec3)], None, buffers, || {
        reader.read_positions()
    })?;
    check_finite(&local, "POSITION")?;
    let vertex_count = local.len();
    let positions = local
        .into_iter()
        .enumerate()
        .map(|(vertex, p)| {
            let p = transform.matrix.transform_point3(Vec3::from(p));
            if p.is_finite() {
                Ok(p)
            } else {
                Err(format!(
                    "vertex {vertex} is not finite in world space; check the transforms of its \
                     node and the node's ancestors"
                ))
            }
        })
        .collect::<Result<Vec<_>, _>>()?;

    let (normals, invalid_normals) = match primitive.get(&Semantic::Normals) {
        None => (None, false),
        Some(accessor) => {
            let file = read_attribute(
                &accessor,
                "NORMAL",
                &[(DataType::F32, Dimensions::Vec3)],
                Some(vertex_count),
                buffers,
                || reader.read_normals(),
            )?;
            let world = file
                .into_iter()
                .map(|n| (transform.normal * Vec3::from(n)).try_normalize())
                .collect::<Option<Vec<_>>>();
            let invalid = world.is_none();
            (world, invalid)
        }
    };

    let texcoords = (0..set_count)
        .map(|set| {
            let name = format!("TEXCOORD_{set}");
            // set_count came from a u32 set number plus one.
            let set = set as u32;
            primitive
                .get(&Semantic::TexCoords(set))
                .map(|accessor| {
                    let uv = read_attribute(&accessor, &name, TEXCOORD_TYPES, Some(vertex_count), buffers, || {
                        reader.read_tex_coords(set).map(|uv| uv.into_f32())
                    })?;
                    check_finite(&uv, &name)?;
                    Ok(uv.into_iter().map(Vec2::from).collect())
                })
                .transpose()
        })
        .collect::<Result<Vec<_>, String>>()?;

    let colors = primitive
        .get(&Semantic::Colors(0))
        .map(|accessor| {
            let colors = read_attribute(&accessor, "COLOR_0", COLOR_TYPES, Some(vertex_count), buffers, || {
                reader.read_colors(0).map(|c| c.into_rgba_f32())
            })?;
            check_finite(&colors, "COLOR_0")?;
            Ok::<_, String>(colors.into_iter().map(Vec4::from).collect())
        })
        .transpose()?;

    let indices = match primitive.indices() {
        Some(accessor) => read_attribute(&accessor, "indices", INDEX_TYPES, None, buffers, || {
            reader.read_indices().map(|indices| indices.into_u32())
        })?,
        None => {
            let count = u32::try_from(vertex_count)
                .map_err(|_| format!("{vertex_count} vertices are more than 32-bit indices address"))?;
            (0..count).collect()
        }
    };
    if let Some(index) = indices.iter().find(|&&i| i as usize >= vertex_count) {
        return Err(format!("index {index} is out of range: the primitive has {vertex_count} vertices"));
    }
    if matches!(topology, Topology::List) && indices.len() % 3 != 0 {
        let what = if primitive.indices().is_some() { "indices" } else { "vertices" };
        return Err(format!("a triangle list needs a multiple of 3 {what}, but it has {}", indices.len()));
    }
    let mut triangles = topology.triangles(&indices);
    if transform.mirrored {
        for triangle in &mut triangles {
            triangle.swap(1, 2);
        }
    }

    Ok(PrimitiveData { positions, normals, invalid_normals, texcoords, colors, triangles })
}

/// Reads exactly `count` elements of an accessor, after checking what the
/// gltf crate's readers assume unchecked (they panic, or never end, on
/// anything else): an expected type, at least one element, and data inside
/// its buffer view and buffer. `vertex_count` is the length a vertex
/// attribute must have.
fn read_attribute<T, I>(
    accessor: &gltf::Accessor,
    name: &str,
    allowed: &[(DataType, Dimensions)],
    vertex_count: Option<usize>,
    buffers: &[gltf::buffer::Data],
    read: impl FnOnce() -> Option<I>,
) -> Result<Vec<T>, String>
where
    I: Iterator<Item = T>,
{
    let what = format!("{name} (accessor {})", accessor.index());
    let kind = (accessor.data_type(), accessor.dimensions());
    if !allowed.contains(&kind) {
        return Err(format!("{what} is {:?} {:?}, which glTF does not allow for it", kind.0, kind.1));
    }
    let count = accessor.count();
    if count == 0 {
        return Err(format!("{what} has no elements"));
    }
    if let Some(vertex_count) = vertex_count {
        if count != vertex_count {
            return Err(format!("{what} has {count} elements but POSITION has {vertex_count}"));
        }
    }
    let size = accessor.size();
    if let Some(view) = accessor.view() {
        check_view_range(&view, accessor.offset(), count, size, buffers)
            .map_err(|problem| format!("{what}: {problem}"))?;
    }
    if let Some(sparse) = accessor.sparse() {
        if sparse.count() == 0 {
            return Err(format!("{what} is sparse with no elements"));
        }
        let indices = sparse.indices();
        check_view_range(&indices.view(), indices.offset(), sparse.count(), indices.index_type().size(), buffers)
            .map_err(|problem| format!("{what}, sparse indices: {problem}"))?;
        let values = sparse.values();
        check_view_range(&values.view(), values.offset(), sparse.count(), size, buffers)
            .map_err(|problem| format!("{what}, sparse values: {problem}"))?;
    }
    let mut elements = read().ok_or_else(|| format!("{what} cannot be read"))?;
    // from_fn hides the reader's size_hint, which gltf 1.4 computes for
    // sparse accessors with a subtraction that overflows.
    let values: Vec<T> = std::iter::from_fn(|| elements.next()).take(count).collect();
    if values.len() == count {
        Ok(values)
    } else {
        Err(format!("{what} yields {} of its {count} elements", values.len()))
    }
}

/// Whether `count` elements of `size` bytes from `offset` lie inside the
/// buffer view, and the view inside its buffer.
fn check_view_range(
    view: &gltf::buffer::View,
    offset: usize,
    count: usize,
    size: usize,
    buffers: &[gltf::buffer::Data],
) -> Result<(), String> {
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format!(
            "buffer view {} has a byte stride of {stride}, less than the {size}-byte element",
            view.index()
        ));
    }
    let end = stride
        .checked_mul(count.saturating_sub(1))
        .and_then(|bytes| bytes.checked_add(offset))
        .and_then(|bytes| bytes.checked_add(size));
    if end.is_none_or(|end| end > view.length()) {
        return Err(format!("the data runs past the end of buffer view {}", view.index()));
    }
    let buffer_length = buffers.get(view.buffer().index()).map_or(0, |data| data.0.len());
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|end| end > buffer_length) {
        return Err(format!("buffer view {} runs past the end of buffer {}", view.index(), view.buffer().index()));
    }
    Ok(())
}

fn check_finite<const N: usize>(values: &[[f32; N]], name: &str) -> Result<(), String> {
    match values.iter().position(|value| !value.iter().all(|x| x.is_finite())) {
        Some(vertex) => Err(format!("vertex {vertex} has a non-finite {name} {:?}", values[vertex])),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json, Value};

    /// A scratch directory, removed when the test ends, pass or fail.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(test: &str) -> TempDir {
            let dir = std::env::temp_dir().join(format!("bundlebake-scene-{}-{test}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("creating the test directory");
            TempDir(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// Builds the binary buffer, buffer views and accessors of a test file.
    #[derive(Default)]
    struct Buffer {
        bytes: Vec<u8>,
        views: Vec<Value>,
        accessors: Vec<Value>,
    }

    impl Buffer {
        fn view(&mut self, data: Vec<u8>) -> usize {
            self.bytes.resize(self.bytes.len().next_multiple_of(4), 0);
            self.views.push(json!({
                "buffer": 0, "byteOffset": self.bytes.len(), "byteLength": data.len()
            }));
            self.bytes.extend(data);
            self.views.len() - 1
        }

        fn push(&mut self, data: Vec<u8>, mut accessor: Value) -> usize {
            accessor["bufferView"] = json!(self.view(data));
            self.accessors.push(accessor);
            self.accessors.len() - 1
        }

        fn floats<const N: usize>(&mut self, values: &[[f32; N]], kind: &str) -> usize {
            let data = values.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
            self.push(data, json!({"componentType": 5126, "type": kind, "count": values.len()}))
        }

        /// POSITION needs min and max; NaNs are left out of them so that
        /// the file stays valid glTF and the importer's own check runs.
        fn positions(&mut self, values: &[[f32; 3]]) -> usize {
            let index = self.floats(values, "VEC3");
            let bound = |pick: fn(f32, f32) -> f32, start: f32| -> Vec<f32> {
                (0..3).map(|k| values.iter().map(|v| v[k]).fold(start, pick)).collect()
            };
            self.accessors[index]["min"] = json!(bound(f32::min, f32::INFINITY));
            self.accessors[index]["max"] = json!(bound(f32::max, f32::NEG_INFINITY));
            index
        }

        fn indices(&mut self, values: &[u16]) -> usize {
            let data = values.iter().flat_map(|x| x.to_le_bytes()).collect();
            self.push(data, json!({"componentType": 5123, "type": "SCALAR", "count": values.len()}))
        }

        /// Writes `<name>.gltf` and `<name>.bin`; `document` supplies the
        /// scene, nodes, meshes and materials.
        fn write(self, dir: &TempDir, name: &str, mut document: Value) -> PathBuf {
            std::fs::write(dir.0.join(format!("{name}.bin")), &self.bytes).expect("writing .bin");
            document["asset"] = json!({"version": "2.0"});
            document["buffers"] = json!([{"uri": format!("{name}.bin"), "byteLength": self.bytes.len()}]);
            document["bufferViews"] = Value::Array(self.views);
            document["accessors"] = Value::Array(self.accessors);
            let path = dir.0.join(format!("{name}.gltf"));
            std::fs::write(&path, document.to_string()).expect("writing .gltf");
            path
        }
    }

    const TRIANGLE: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

    fn assert_close(a: Vec3, b: Vec3) {
        assert!(a.abs_diff_eq(b, 1e-5), "{a} != {b}");
    }

    /// One node (with `node` merged into it) holding one single-triangle
    /// mesh with a +Z NORMAL.
    fn one_triangle(dir: &TempDir, name: &str, nodes: Value) -> PathBuf {
        let mut buffer = Buffer::default();
        let position = buffer.positions(&TRIANGLE);
        let normal = buffer.floats(&[[0.0, 0.0, 1.0]; 3], "VEC3");
        buffer.write(
            dir,
            name,
            json!({
                "scene": 0,
                "scenes": [{"nodes": [0]}],
                "nodes": nodes,
                "meshes": [{"primitives": [{"attributes": {"POSITION": position, "NORMAL": normal}}]}],
            }),
        )
    }

    #[test]
    fn composes_node_transforms_and_transforms_normals_by_inverse_transpose() {
        let dir = TempDir::new("transforms");
        let mut buffer = Buffer::default();
        let position = buffer.positions(&TRIANGLE);
        let normal = buffer.floats(&[[0.6, 0.8, 0.0]; 3], "VEC3");
        let path = buffer.write(
            &dir,
            "transforms",
            json!({
                "scene": 0,
                "scenes": [{"nodes": [0]}],
                "nodes": [
                    {"name": "parent", "translation": [10, 0, 0], "scale": [2, 1, 1], "children": [1]},
                    {"translation": [0, 1, 0], "mesh": 0},
                ],
                "meshes": [{"primitives": [{"attributes": {"POSITION": position, "NORMAL": normal}}]}],
            }),
        );
        let scene = Scene::load(&path, 1).expect("loads");
        assert_eq!(scene.instances.len(), 1);
        let instance = &scene.instances[0];
        assert_eq!((instance.node_name.as_str(), instance.node_index), ("node1", 1));
        assert_eq!((instance.mesh_name.as_str(), instance.mesh_index), ("mesh0", 0));
        // world = T(10, 0, 0) · S(2, 1, 1) · T(0, 1, 0)
        let expected = [Vec3::new(10.0, 1.0, 0.0), Vec3::new(12.0, 1.0, 0.0), Vec3::new(10.0, 2.0, 0.0)];
        for (&got, want) in instance.positions.iter().zip(expected) {
            assert_close(got, want);
        }
        // The inverse transpose of S(2, 1, 1) halves x.
        for &n in &instance.normals {
            assert_close(n, Vec3::new(0.3, 0.8, 0.0).normalize());
        }
        assert_eq!(instance.triangles, vec![[0, 1, 2]]);
        assert!(instance.texcoords.is_empty());
        assert!(instance.lightmap_uv.is_none());
        assert_eq!(instance.colors, vec![Vec4::ONE; 3]);

        // No material in the file: the glTF default material, as specified
        // (baseColorFactor 1, metallicFactor 1, no emission, single-sided).
        assert_eq!(instance.triangle_materials, vec![0]);
        assert_eq!(scene.materials.len(), 1);
        let default = &scene.materials[0];
        assert_eq!(default.base_color_factor, Vec4::ONE);
        assert_eq!(default.metallic_factor, 1.0);
        assert_eq!(default.emissive, Vec3::ZERO);
        assert!(!default.double_sided);
        assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    }

    #[test]
    fn mirroring_transform_flips_winding() {
        let dir = TempDir::new("mirror");
        let path = one_triangle(&dir, "mirror", json!([{"scale": [-1, 1, 1], "mesh": 0}]));
        let scene = Scene::load(&path, 0).expect("loads");
        let instance = &scene.instances[0];
        assert_eq!(instance.triangles, vec![[0, 2, 1]]);
        let [a, b, c] = instance.triangles[0].map(|i| instance.positions[i as usize]);
        let winding_normal = (b - a).cross(c - a).normalize();
        for &n in &instance.normals {
            assert_close(n, Vec3::Z);
            assert!(winding_normal.dot(n) > 0.99, "winding {winding_normal}, normal {n}");
        }
    }

    #[test]
    fn missing_normals_give_unwelded_flat_normals() {
        let dir = TempDir::new("flat");
        let mut buffer = Buffer::default();
        let corners = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let position = buffer.positions(&corners);
        let uvs = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, 0.5]];
        let uv = buffer.floats(&uvs, "VEC2");
        // Two triangles folded along their shared edge 0-1: one facing +Z,
        // the other +Y.
        let indices = buffer.indices(&[0, 1, 2, 0, 3, 1]);
        let path = buffer.write(
            &dir,
            "flat",
            json!({
                "scenes": [{"nodes": [0]}],
                "nodes": [{"mesh": 0}],
                "meshes": [{"primitives": [{"attributes": {"POSITION": position, "TEXCOORD_0": uv}, "indices": indices}]}],
            }),
        );
        let scene = Scene::load(&path, 0).expect("loads");
        let instance = &scene.instances[0];
        assert_eq!(instance.triangles, vec![[0, 1, 2], [3, 4, 5]]);
        let corner = |i: usize| Vec3::from(corners[i]);
        let expected = [0, 1, 2, 0, 3, 1].map(corner);
        assert_eq!(instance.positions, expected.to_vec());
        assert_eq!(instance.normals, [Vec3::Z, Vec3::Z, Vec3::Z, Vec3::Y, Vec3::Y, Vec3::Y].to_vec());
        let expected_uv = [0, 1, 2, 0, 3, 1].map(|i| Vec2::from(uvs[i]));
        assert_eq!(instance.texcoords, vec![expected_uv.to_vec()]);
        assert_eq!(instance.lightmap_uv, Some(expected_uv.to_vec()));
    }

    #[test]
    fn lightmap_uv_needs_the_set_in_every_primitive() {
        let dir = TempDir::new("lightmap");
        let mut buffer = Buffer::default();
        let position = buffer.positions(&TRIANGLE);
        let normal = buffer.floats(&[[0.0, 0.0, 1.0]; 3], "VEC3");
        let uv0 = buffer.floats(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], "VEC2");
        let uv1_values = [[0.1, 0.1], [0.9, 0.1], [0.1, 0.9]];
        let uv1 = buffer.floats(&uv1_values, "VEC2");
        let with_both = json!({"POSITION": position, "NORMAL": normal, "TEXCOORD_0": uv0, "TEXCOORD_1": uv1});
        let without_1 = json!({"POSITION": position, "NORMAL": normal, "TEXCOORD_0": uv0});
        let path = buffer.write(
            &dir,
            "lightmap",
            json!({
                "scene": 0,
                "scenes": [{"nodes": [0, 1]}],
                "nodes": [{"mesh": 0}, {"name": "lit", "mesh": 1}],
                "materials": [{"name": "grey", "pbrMetallicRoughness": {"metallicFactor": 0}}],
                "meshes": [
                    {"name": "partial", "primitives": [
                        {"attributes": with_both, "material": 0},
                        {"attributes": without_1},
                    ]},
                    {"primitives": [{"attributes": with_both, "material": 0}]},
                ],
            }),
        );
        let scene = Scene::load(&path, 1).expect("loads");
        let [partial, lit] = &scene.instances[..] else {
            panic!("expected two instances, got {}", scene.instances.len());
        };
        assert_eq!(partial.mesh_name, "partial");
        assert!(partial.lightmap_uv.is_none());
        assert_eq!(partial.triangles, vec![[0, 1, 2], [3, 4, 5]]);
        assert_eq!(partial.texcoords.len(), 2);
        assert_eq!(partial.texcoords[1][..3], uv1_values.map(Vec2::from));
        assert_eq!(partial.texcoords[1][3..], [Vec2::ZERO; 3]);
        // Material 0 is the file's, 1 the default appended after it.
        assert_eq!(partial.triangle_materials, vec![0, 1]);
        assert_eq!(scene.materials.len(), 2);
        assert_eq!(scene.materials[0].name, "grey");
        assert_eq!(scene.materials[1].name, "default");

        assert_eq!(lit.node_name, "lit");
        assert_eq!(lit.lightmap_uv.as_deref(), Some(&uv1_values.map(Vec2::from)[..]));
        assert_eq!(lit.triangle_materials, vec![0]);

        let scene = Scene::load(&path, 0).expect("loads");
        assert!(scene.instances.iter().all(|i| i.lightmap_uv.is_some()));
    }

    #[test]
    fn strips_and_fans_become_lists_and_lines_are_skipped() {
        let dir = TempDir::new("topology");
        let mut buffer = Buffer::default();
        let quad = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]];
        let position = buffer.positions(&quad);
        let attributes = json!({"POSITION": position});
        let path = buffer.write(
            &dir,
            "topology",
            json!({
                "scenes": [{"nodes": [0]}],
                "nodes": [{"name": "shapes", "mesh": 0}],
                "meshes": [{"name": "mixed", "primitives": [
                    {"attributes": attributes, "mode": 5},
                    {"attributes": attributes, "mode": 6},
                    {"attributes": attributes, "mode": 1},
                ]}],
            }),
        );
        let scene = Scene::load(&path, 0).expect("loads");
        let instance = &scene.instances[0];
        // Flat normals un-weld every triangle, so vertex k of triangle t is
        // 3t + k; positions show the source vertex order.
        let source: Vec<[usize; 3]> = instance
            .triangles
            .iter()
            .map(|t| {
                t.map(|i| {
                    quad.iter().position(|&q| Vec3::from(q) == instance.positions[i as usize]).expect("a quad corner")
                })
            })
            .collect();
        // Strip: (0 1 2), odd (1 3 2). Fan: (1 2 0), (2 3 0).
        assert_eq!(source, vec![[0, 1, 2], [1, 3, 2], [1, 2, 0], [2, 3, 0]]);
        // The odd-triangle swap keeps both strip triangles facing +Z.
        assert!(instance.normals[..6].iter().all(|&n| n == Vec3::Z));
        assert_eq!(scene.warnings.len(), 1);
        let warning = &scene.warnings[0];
        for part in ["shapes", "mixed", "primitive 2", "Lines"] {
            assert!(warning.contains(part), "{warning}");
        }
    }

    #[test]
    fn missing_file_is_an_io_error() {
        let dir = TempDir::new("missing");
        let path = dir.0.join("absent.gltf");
        match Scene::load(&path, 0) {
            Err(BakeError::Io { path: reported, .. }) => assert_eq!(reported, path),
            other => panic!("expected an Io error, got {other:?}"),
        }
    }

    #[test]
    fn malformed_json_and_missing_buffer_are_gltf_errors() {
        let dir = TempDir::new("malformed");
        let path = dir.0.join("broken.gltf");
        std::fs::write(&path, "{ \"asset\": ").expect("writing");
        assert!(matches!(Scene::load(&path, 0), Err(BakeError::Gltf { .. })));

        let path = one_triangle(&dir, "nobin", json!([{"mesh": 0}]));
        std::fs::remove_file(dir.0.join("nobin.bin")).expect("removing");
        match Scene::load(&path, 0) {
            Err(BakeError::Gltf { message, .. }) => {
                assert!(message.contains("buffers"), "{message}")
            }
            other => panic!("expected a Gltf error, got {other:?}"),
        }
    }

    #[test]
    fn out_of_range_index_is_an_invalid_mesh() {
        let dir = TempDir::new("index");
        let mut buffer = Buffer::default();
        let position = buffer.positions(&TRIANGLE);
        let indices = buffer.indices(&[0, 1, 7]);
        let path = buffer.write(
            &dir,
            "index",
            json!({
                "scenes": [{"nodes": [0]}],
                "nodes": [{"mesh": 0}],
                "meshes": [{"name": "bad", "primitives": [{"attributes": {"POSITION": position}, "indices": indices}]}],
            }),
        );
        match Scene::load(&path, 0) {
            Err(BakeError::InvalidMesh { mesh, primitive, problem, .. }) => {
                assert_eq!((mesh.as_str(), primitive), ("bad", 0));
                assert!(problem.contains("index 7") && problem.contains("3 vertices"), "{problem}");
            }
            other => panic!("expected InvalidMesh, got {other:?}"),
        }
    }

    #[test]
    fn nan_position_is_an_invalid_mesh() {
        let dir = TempDir::new("nan");
        let mut buffer = Buffer::default();
        let position = buffer.positions(&[[0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        let path = buffer.write(
            &dir,
            "nan",
            json!({
                "scenes": [{"nodes": [0]}],
                "nodes": [{"mesh": 0}],
                "meshes": [{"primitives": [{"attributes": {"POSITION": position}}]}],
            }),
        );
        match Scene::load(&path, 0) {
            Err(BakeError::InvalidMesh { problem, .. }) => {
                assert!(problem.contains("vertex 1"), "{problem}")
            }
            other => panic!("expected InvalidMesh, got {other:?}"),
        }
    }

    /// Loads a one-triangle file after `edit` has changed its buffer and
    /// its primitive's JSON.
    fn load_edited(name: &str, edit: impl FnOnce(&mut Buffer, &mut Value)) -> Result<Scene, BakeError> {
        let dir = TempDir::new(name);
        let mut buffer = Buffer::default();
        let position = buffer.positions(&TRIANGLE);
        let mut primitive = json!({"attributes": {"POSITION": position}});
        edit(&mut buffer, &mut primitive);
        let path = buffer.write(
            &dir,
            name,
            json!({
                "scenes": [{"nodes": [0]}],
                "nodes": [{"mesh": 0}],
                "meshes": [{"primitives": [primitive]}],
            }),
        );
        Scene::load(&path, 0)
    }

    fn problem(result: Result<Scene, BakeError>) -> String {
        match result {
            Err(BakeError::InvalidMesh { problem, .. }) => problem,
            other => panic!("expected InvalidMesh, got {other:?}"),
        }
    }

    /// Accessors that would make the gltf crate's readers panic or loop
    /// are reported instead.
    #[test]
    fn hostile_accessors_are_reported() {
        let byte_uv = load_edited("byte-uv", |buffer, primitive| {
            let uv = buffer.push(vec![0; 8], json!({"componentType": 5120, "type": "VEC2", "count": 3}));
            primitive["attributes"]["TEXCOORD_0"] = json!(uv);
        });
        assert!(problem(byte_uv).contains("TEXCOORD_0"));

        let short_normals = load_edited("short-normals", |buffer, primitive| {
            let normal = buffer.floats(&[[0.0, 0.0, 1.0]; 2], "VEC3");
            primitive["attributes"]["NORMAL"] = json!(normal);
        });
        assert!(problem(short_normals).contains("has 2 elements but POSITION has 3"));

        let empty_indices = load_edited("empty-indices", |buffer, primitive| {
            let indices = buffer.indices(&[0, 1]);
            buffer.accessors[indices]["count"] = json!(0);
            primitive["indices"] = json!(indices);
        });
        assert!(problem(empty_indices).contains("no elements"));

        let overrun = load_edited("overrun", |buffer, primitive| {
            let indices = buffer.indices(&[0, 1, 2]);
            buffer.accessors[indices]["byteOffset"] = json!(2);
            primitive["indices"] = json!(indices);
        });
        assert!(problem(overrun).contains("runs past the end"));

        // A sparse accessor without a bufferView is zeros apart from its
        // sparse values; gltf's reader never ends on one. Zero normals then
        // fall back to flat ones.
        let scene = load_edited("sparse", |buffer, primitive| {
            let indices = buffer.view(0u16.to_le_bytes().to_vec());
            let values = buffer.view([0.0f32, 0.0, 1.0].iter().flat_map(|x| x.to_le_bytes()).collect());
            buffer.accessors.push(json!({
                "componentType": 5126, "type": "VEC3", "count": 3,
                "sparse": {"count": 1, "indices": {"bufferView": indices, "componentType": 5123}, "values": {"bufferView": values}},
            }));
            primitive["attributes"]["NORMAL"] = json!(buffer.accessors.len() - 1);
        })
        .expect("loads");
        assert_eq!(scene.instances[0].normals, vec![Vec3::Z; 3]);
        assert_eq!(scene.warnings.len(), 1, "{:?}", scene.warnings);
    }

    #[test]
    fn texture_sampling_wraps_and_filters_bilinearly() {
        let red = Vec4::new(1.0, 0.0, 0.0, 1.0);
        let blue = Vec4::new(0.0, 0.0, 1.0, 1.0);
        let texture = Texture { width: 2, height: 1, texels: vec![red, blue], tex_coord: 1 };
        assert_eq!(texture.sample(Vec2::new(0.25, 0.5)), red);
        assert_eq!(texture.sample(Vec2::new(0.75, 0.5)), blue);
        assert_eq!(texture.sample(Vec2::new(0.5, 0.5)), red.lerp(blue, 0.5));
        // u = 0 lies halfway between the last texel and the first.
        assert_eq!(texture.sample(Vec2::new(0.0, 0.5)), red.lerp(blue, 0.5));
        assert_eq!(texture.sample(Vec2::new(-1.75, 7.5)), red);

        let material = Material {
            name: "test".into(),
            base_color_factor: Vec4::new(0.5, 1.0, 1.0, 1.0),
            base_color_texture: Some(texture.clone()),
            metallic_factor: 0.5,
            metallic_roughness_texture: None,
            emissive: Vec3::splat(2.0),
            emissive_texture: Some(texture),
            double_sided: false,
        };
        // texcoords[1] picks the texture's set; half metallic halves it.
        let texcoords = [Vec2::new(0.75, 0.5), Vec2::new(0.25, 0.5)];
        let albedo = material.diffuse_albedo(&texcoords, Vec4::new(1.0, 1.0, 0.5, 1.0));
        assert_close(albedo, Vec3::new(0.25, 0.0, 0.0));
        assert_close(material.emission(&texcoords), Vec3::new(2.0, 0.0, 0.0));
        // A missing set samples at (0, 0): the red/blue midpoint.
        assert_close(material.emission(&[]), Vec3::new(1.0, 0.0, 1.0));
        assert!((srgb_to_linear(0.5) - 0.214_041_14).abs() < 1e-6);
    }

    #[test]
    fn loads_the_cornell_box() {
        let path = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/scenes/cornell-box/cornellBox-2.80-Eevee-gltf.gltf"
        ));
        let scene = Scene::load(path, 1).expect("loads");
        assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
        assert_eq!(scene.instances.len(), 12);
        let triangles: usize = scene.instances.iter().map(|i| i.triangles.len()).sum();
        assert_eq!(triangles, 4410);
        let mut lightmapped: Vec<&str> =
            scene.instances.iter().filter(|i| i.lightmap_uv.is_some()).map(|i| i.node_name.as_str()).collect();
        lightmapped.sort_unstable();
        assert_eq!(lightmapped, ["BJS-3D-logo_red01.000", "bloc.000", "cornellBox.000", "suzanne.000"]);
        for instance in &scene.instances {
            let n = instance.positions.len();
            assert_eq!(instance.normals.len(), n);
            assert_eq!(instance.colors.len(), n);
            assert!(instance.texcoords.iter().all(|set| set.len() == n));
            assert_eq!(instance.triangle_materials.len(), instance.triangles.len());
            assert!(instance.normals.iter().all(|v| v.is_normalized()));
        }

        let material =
            |name: &str| scene.materials.iter().find(|m| m.name == name).unwrap_or_else(|| panic!("material {name}"));
        assert_eq!(material("light.000").emissive, Vec3::ONE);
        let red = material("cornellBox.red.000").diffuse_albedo(&[], Vec4::ONE);
        assert!(red.x > 0.9 && red.y < 0.05 && red.z < 0.05, "{red}");
        let checker = material("bloc.000").base_color_texture.as_ref().expect("a texture");
        assert_eq!((checker.width, checker.height, checker.texels.len()), (1024, 1024, 1 << 20));
        assert!(checker.texels.iter().all(|t| t.cmpge(Vec4::ZERO).all() && t.cmple(Vec4::ONE).all()));
    }
}
