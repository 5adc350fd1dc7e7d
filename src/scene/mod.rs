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
//!
//! The module's parts: [`types`] (what a scene is), [`import`] (the glTF
//! walk over nodes, meshes, cameras and lights), [`accessors`] (reading
//! and checking glTF accessors), [`materials`] (materials and their
//! decoded textures) and [`geometry`] (transforms of imported meshes);
//! besides, [`unwrap`] generates lightmap UVs, [`tessellation`] describes
//! run-time tessellation, and [`indoor`] builds the bench's generated
//! interior.

mod accessors;
pub mod geometry;
mod import;
pub mod indoor;
mod materials;
pub mod refine;
pub mod tessellation;
mod types;
pub mod unwrap;

use std::path::Path;

use glam::Vec3;

pub use materials::Reflectance;
pub use types::{
    EmitterPatch, LightKind, Material, MeshInstance, PunctualLight, Scene, SceneCamera, SceneNode, Texture,
};

use crate::error::BakeError;
use import::Importer;
use materials::convert_material;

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
        let gltf::Gltf { document, blob } =
            gltf::Gltf::from_slice_without_validation(&bytes).map_err(|e| gltf_error(e.to_string()))?;
        let json = document.into_json();
        missing_position_accessor(&json).map_or(Ok(()), |problem| Err(gltf_error(problem)))?;
        let document = gltf::Document::from_json(json).map_err(|e| gltf_error(e.to_string()))?;
        let base = path.parent().unwrap_or_else(|| Path::new("."));
        let buffers = gltf::import_buffers(&document, Some(base), blob)
            .map_err(|e| gltf_error(format!("loading buffers: {e}")))?;
        let images = gltf::import_images(&document, Some(base), &buffers)
            .map_err(|e| gltf_error(format!("loading images: {e}")))?;
        let materials = document
            .materials()
            .map(|material| {
                let mut converted = convert_material(&material, &images)?;
                let extras = material.extras().as_ref().and_then(|raw| serde_json::from_str(raw.get()).ok());
                converted.tessellation = tessellation::material_tessellation(
                    material.extension_value("KHR_materials_displacement"),
                    extras.as_ref(),
                    |info| materials::decode_texture_json(info, &document, &images),
                )
                .map_err(|problem| format!("material '{}': {problem}", converted.name))?;
                Ok(converted)
            })
            .collect::<Result<Vec<_>, String>>()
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

/// The box around `points` (empty, min > max, when there are none).
pub fn bounds_of(points: impl IntoIterator<Item = Vec3>) -> (Vec3, Vec3) {
    points.into_iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), p| (lo.min(p), hi.max(p)))
}

impl Scene {
    /// The box around every vertex of the scene (empty, min > max, when
    /// there are none).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        bounds_of(self.instances.iter().flat_map(|i| i.positions.iter().copied()))
    }
}

/// The first mesh primitive whose POSITION names an accessor the file
/// does not have, as a message. gltf-json's validation reads that accessor
/// without checking its index (1.4.1, `primitive_validate_hook`), so such a
/// file would panic there instead of failing validation.
fn missing_position_accessor(json: &gltf::json::Root) -> Option<String> {
    json.meshes.iter().enumerate().find_map(|(m, mesh)| {
        mesh.primitives.iter().enumerate().find_map(|(p, primitive)| {
            let position = gltf::json::validation::Checked::Valid(gltf::json::mesh::Semantic::Positions);
            let accessor = primitive.attributes.get(&position)?.value();
            (accessor >= json.accessors.len()).then(|| {
                format!(
                    "meshes[{m}].primitives[{p}].attributes.POSITION: accessor {accessor} does not exist (the file has {})",
                    json.accessors.len()
                )
            })
        })
    })
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use glam::{Vec2, Vec4};

    use super::materials::srgb_to_linear;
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
    fn a_texture_on_a_uv_set_the_primitive_lacks_is_reported() {
        // The triangle has no TEXCOORD_1; its material's base colour texture
        // reads it (a 1 × 1 PNG).
        let dir = TempDir::new("missing_uv_set");
        let path = one_triangle(&dir, "missing_uv_set", json!([{"mesh": 0}]));
        let mut document: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        document["meshes"][0]["primitives"][0]["material"] = json!(0);
        document["materials"] =
            json!([{"name": "painted", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "texCoord": 1}}}]);
        document["textures"] = json!([{"source": 0}]);
        document["images"] = json!([{"uri": "data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg=="}]);
        std::fs::write(&path, document.to_string()).unwrap();
        let message = Scene::load(&path, 0).expect_err("a texture on a missing UV set").to_string();
        assert!(
            message.contains("'painted'") && message.contains("baseColor") && message.contains("TEXCOORD_1"),
            "{message}"
        );
        // On TEXCOORD_0, which it lacks too.
        document["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["texCoord"] = json!(0);
        std::fs::write(&path, document.to_string()).unwrap();
        let message = Scene::load(&path, 0).expect_err("a texture on a missing UV set").to_string();
        assert!(message.contains("TEXCOORD_0"), "{message}");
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

    const RED: Vec4 = Vec4::new(1.0, 0.0, 0.0, 1.0);
    const BLUE: Vec4 = Vec4::new(0.0, 0.0, 1.0, 1.0);

    /// A 2 × 1 texture, red then blue, on TEXCOORD_`tex_coord`.
    fn red_blue(tex_coord: u32, uv_transform: glam::Affine2) -> Texture {
        Texture { width: 2, height: 1, texels: vec![RED, BLUE], tex_coord, uv_transform }
    }

    #[test]
    fn texture_sampling_wraps_and_filters_bilinearly() {
        let (red, blue) = (RED, BLUE);
        let texture = red_blue(1, glam::Affine2::IDENTITY);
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
            roughness_factor: 1.0,
            metallic_roughness_texture: None,
            emissive: Vec3::splat(2.0),
            emissive_texture: Some(texture),
            double_sided: false,
            alpha_cutoff: None,
            tessellation: None,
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
    fn texture_transform_is_translation_rotation_scale() {
        // KHR_texture_transform: scale (2, 3), then the extension's rotation
        // matrix, columns (cos, sin) and (−sin, cos), then the offset.
        let t = super::materials::uv_transform([0.1, 0.2], std::f32::consts::FRAC_PI_2, [2.0, 3.0]);
        let uv = t.transform_point2(Vec2::ONE);
        assert!((uv - Vec2::new(-2.9, 2.2)).length() < 1e-5, "{uv}");
        let shifted = red_blue(0, super::materials::uv_transform([0.5, 0.0], 0.0, [1.0, 1.0]));
        assert_eq!(shifted.sample(Vec2::new(0.25, 0.5)), BLUE, "the offset moves the lookup half a texture");
    }

    #[test]
    fn unlit_materials_are_diffuse_with_their_base_colour() {
        let dir = TempDir::new("unlit");
        let mut buffer = Buffer::default();
        let position = buffer.positions(&TRIANGLE);
        let path = buffer.write(
            &dir,
            "unlit",
            json!({
                "extensionsUsed": ["KHR_materials_unlit"],
                "scene": 0,
                "scenes": [{"nodes": [0]}],
                "nodes": [{"mesh": 0}],
                "materials": [{
                    "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.4, 0.2, 1.0], "metallicFactor": 0.0},
                    "extensions": {"KHR_materials_unlit": {}},
                }],
                "meshes": [{"primitives": [{"attributes": {"POSITION": position}, "material": 0}]}],
            }),
        );
        let scene = Scene::load(&path, 1).expect("loads");
        assert_close(scene.materials[0].diffuse_albedo(&[], Vec4::ONE), Vec3::new(0.8, 0.4, 0.2));
        assert_eq!(scene.materials[0].emissive, Vec3::ZERO);
    }

    #[test]
    fn loads_the_cornell_box() {
        let path =
            Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/cornell-box/cornellBox-2.80-Eevee-gltf.gltf"));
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
