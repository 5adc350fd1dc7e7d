//! The glTF walk: every node of the default scene, with its world
//! transform, becomes mesh instances, cameras, lights and scene nodes.

use std::path::Path;

use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use gltf::mesh::{Mode, Semantic};

use crate::error::BakeError;
use crate::scene::accessors::read_primitive;
use crate::scene::materials::convert_material;
use crate::scene::types::{LightKind, Material, MeshInstance, PunctualLight, SceneCamera, SceneNode};

pub(super) struct Importer<'a> {
    pub(super) path: &'a Path,
    pub(super) buffers: &'a [gltf::buffer::Data],
    pub(super) images: &'a [gltf::image::Data],
    pub(super) lightmap_uv_set: usize,
    pub(super) materials: Vec<Material>,
    /// Index in `materials` of the glTF default material, once a primitive
    /// without a material has needed it.
    pub(super) default_material: Option<usize>,
    pub(super) warnings: Vec<String>,
    pub(super) nodes: Vec<SceneNode>,
    pub(super) lights: Vec<PunctualLight>,
    pub(super) cameras: Vec<SceneCamera>,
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
pub(super) struct WorldTransform {
    pub(super) matrix: Mat4,
    /// Inverse transpose of the upper 3×3, which keeps normals
    /// perpendicular to surfaces under non-uniform scale.
    pub(super) normal: Mat3,
    /// A mirroring transform turns counter-clockwise triangles clockwise.
    pub(super) mirrored: bool,
}

impl WorldTransform {
    pub(super) fn new(matrix: Mat4) -> Self {
        let linear = Mat3::from_mat4(matrix);
        WorldTransform { matrix, normal: linear.inverse().transpose(), mirrored: linear.determinant() < 0.0 }
    }
}

#[derive(Clone, Copy)]
pub(super) enum Topology {
    List,
    Strip,
    Fan,
}

impl Topology {
    /// None for points and lines, which have no area to bake.
    pub(super) fn of(mode: Mode) -> Option<Topology> {
        match mode {
            Mode::Triangles => Some(Topology::List),
            Mode::TriangleStrip => Some(Topology::Strip),
            Mode::TriangleFan => Some(Topology::Fan),
            Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip => None,
        }
    }

    /// Triangle lists in glTF's winding order (glTF 2.0 §3.7.2.1: every
    /// odd strip triangle swaps its last two vertices).
    pub(super) fn triangles(self, indices: &[u32]) -> Vec<[u32; 3]> {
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
pub(super) struct PrimitiveData {
    pub(super) positions: Vec<Vec3>,
    /// None when the primitive needs flat normals.
    pub(super) normals: Option<Vec<Vec3>>,
    /// Whether the file had normals that were zero or not finite (after the
    /// node transform), so flat normals replace them.
    pub(super) invalid_normals: bool,
    /// One entry per TEXCOORD set of the mesh; None where this primitive
    /// lacks the set.
    pub(super) texcoords: Vec<Option<Vec<Vec2>>>,
    pub(super) colors: Option<Vec<Vec4>>,
    /// Counter-clockwise in world space.
    pub(super) triangles: Vec<[u32; 3]>,
}

impl PrimitiveData {
    /// Gives every triangle corner its own vertex carrying the face normal,
    /// which is how glTF defines a primitive without NORMAL.
    pub(super) fn with_flat_normals(self) -> Result<PrimitiveData, String> {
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
    pub(super) fn walk(&mut self, document: &gltf::Document) -> Result<Vec<MeshInstance>, BakeError> {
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
            lightmap_size: None,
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
            let used = &self.materials[material as usize];
            if let Some((slot, texture)) =
                used.textures().find(|(_, t)| data.texcoords.get(t.tex_coord as usize).is_none_or(Option::is_none))
            {
                return Err(mesh_error(format!(
                    "material '{}' samples its {slot} texture with TEXCOORD_{}, which the primitive does not have",
                    used.name, texture.tex_coord
                )));
            }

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
