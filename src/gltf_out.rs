//! `bake --write-gltf`: a copy of the input scene that carries its bake.
//!
//! `DIR/scene.gltf` is the input glTF with, on every node that received a
//! lightmap, an `extras.bundlebake` block naming its lightmap (the EXR of
//! irradiance, the lightmap UV set) and, through KHR_materials_variants, a
//! `baked` variant of each of its materials: black base colour, and the
//! baked outgoing radiance (`ρ·E/π + Le` per texel, exposure, ACES, sRGB)
//! as an `emissiveTexture` on the lightmap UV set, so that a stock glTF
//! viewer shows the baked light. The buffers and images the input
//! references are copied beside it, so the directory is self-contained; a
//! `.glb`'s embedded buffer is written beside it as `<name>.bin`.
//!
//! An instance whose lightmap UVs were generated (`--generate-uvs`) gets a
//! mesh of its own, since the unwrap splits vertices along chart seams and
//! instances of one mesh may be unwrapped apart: its vertices as the bake
//! saw them, back in the node's space, one primitive per material, with
//! POSITION, NORMAL, every TEXCOORD the mesh had, COLOR_0 where it had one,
//! and the generated UVs as the next TEXCOORD_n (`extras.bundlebake.uv_set`
//! names it). They live in `lightmap-uvs.bin`. Tangents, skins and morph
//! targets are not carried over (a runtime computes MikkTSpace tangents
//! for a mesh without them).

use std::collections::HashMap;
use std::path::Path;

use glam::{Mat3, Vec2, Vec3, Vec4};
use serde_json::{json, Value};

use crate::bake::resolve::outgoing_radiance;
use crate::bake::BakeOutput;
use crate::error::{BakeError, Result};
use crate::output::BakeReport;
use crate::picture::{png_bytes, tone_mapped_rgba};
use crate::scene::{MeshInstance, Scene};

/// The exposure applied to the baked-light PNGs before the tone curve.
pub const BAKED_PNG_EXPOSURE: f32 = 1.0;
/// The baked outgoing radiance per texel of each lightmap, all emission
/// included (dilated like the lightmaps).
pub fn baked_radiance(output: &BakeOutput) -> Vec<Vec<Vec3>> {
    let cache = outgoing_radiance(&output.texels, &output.resolved);
    output
        .texels
        .lightmaps
        .iter()
        .map(|l| {
            cache[l.cache_offset as usize..(l.cache_offset + l.width * l.height) as usize]
                .iter()
                .map(|c| Vec3::from_slice(&c[..3]))
                .collect()
        })
        .collect()
}

/// Files to write: (name in the output directory, contents).
pub type OutputFiles = Vec<(String, Vec<u8>)>;

/// Builds `scene.gltf` and the files it needs, for `write_bake` to write.
pub fn baked_gltf(
    scene: &Scene,
    report: &BakeReport,
    outputs: &[BakeOutput],
    lightmap_uv_set: u32,
) -> Result<OutputFiles> {
    let source = &scene.path;
    let gltf_error = |message: String| BakeError::Gltf { path: source.clone(), message };
    let bytes = std::fs::read(source).map_err(|e| BakeError::io(source, e))?;
    let glb = source.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    let (mut document, embedded): (Value, Option<Vec<u8>>) = if glb {
        let container = gltf::Glb::from_slice(&bytes).map_err(|e| gltf_error(e.to_string()))?;
        let document = serde_json::from_slice(&container.json).map_err(|e| gltf_error(e.to_string()))?;
        (document, container.bin.map(|b| b.into_owned()))
    } else {
        (serde_json::from_slice(&bytes).map_err(|e| gltf_error(e.to_string()))?, None)
    };
    let base = source.parent().unwrap_or_else(|| Path::new("."));
    let mut files: OutputFiles = Vec::new();

    // The files the input references, copied beside the output.
    for key in ["buffers", "images"] {
        for item in document[key].as_array().cloned().unwrap_or_default() {
            if let Some(uri) = item["uri"].as_str().filter(|u| !u.starts_with("data:")) {
                let decoded = uri.replace("%20", " ");
                let path = base.join(&decoded);
                let bytes = std::fs::read(&path).map_err(|e| BakeError::io(&path, e))?;
                files.push((decoded, bytes));
            }
        }
    }

    // A .glb's buffer 0 is its BIN chunk (images embedded by buffer view
    // included): it goes beside the output as a file of its own.
    if let Some(bin) = embedded {
        let name = format!("{}.bin", source.file_stem().and_then(|s| s.to_str()).unwrap_or("scene"));
        document["buffers"][0]["uri"] = json!(name);
        files.push((name, bin));
    }

    let generated_uv_sets = write_generated_meshes(&mut document, scene, &mut files);

    let radiance: Vec<Vec<Vec<Vec3>>> = outputs.iter().map(baked_radiance).collect();
    let mut baked_material_of: HashMap<(usize, usize), usize> = HashMap::new();
    for record in report.lightmaps.iter().filter(|r| !r.frozen) {
        let (output, l) = (&outputs[record.source.output], record.source.lightmap);
        let lightmap = &output.texels.lightmaps[l];
        let instance = &scene.instances[lightmap.instance];
        let uv_set = generated_uv_sets.get(&lightmap.instance).copied().unwrap_or(lightmap_uv_set);
        let png_name = record.file.replace(".exr", ".baked.png");
        let rgba = tone_mapped_rgba(&radiance[record.source.output][l], BAKED_PNG_EXPOSURE);
        files.push((png_name.clone(), png_bytes(lightmap.width, lightmap.height, &rgba)?));
        let image_index =
            push(&mut document, "images", json!({"uri": png_name, "name": format!("{} baked light", record.node)}));
        let texture_index = push(&mut document, "textures", json!({"source": image_index}));

        let node = &mut document["nodes"][instance.node_index];
        if !node["extras"].is_object() {
            node["extras"] = json!({});
        }
        node["extras"]["bundlebake"] = json!({
            "lightmap": record.file,
            "baked_light_png": png_name,
            "uv_set": uv_set,
            "quantity": "irradiance E (linear RGB float32); a surface of albedo rho shows rho*E/pi",
            "width": record.width,
            "height": record.height,
        });
        let mesh =
            document["nodes"][instance.node_index]["mesh"].as_u64().unwrap_or(instance.mesh_index as u64) as usize;
        let primitive_count = document["meshes"][mesh]["primitives"].as_array().map_or(0, Vec::len);
        for p in 0..primitive_count {
            let original = document["meshes"][mesh]["primitives"][p]["material"].as_u64().map(|m| m as usize);
            let key = (l, original.unwrap_or(usize::MAX));
            let baked = match baked_material_of.get(&key) {
                Some(&m) => m,
                None => {
                    let name = original
                        .and_then(|m| document["materials"][m]["name"].as_str().map(str::to_owned))
                        .unwrap_or_else(|| "default".into());
                    let mut material = json!({
                        "name": format!("{name}_baked_{}", record.node),
                        "pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
                        "emissiveFactor": [1.0, 1.0, 1.0],
                        "emissiveTexture": {"index": texture_index, "texCoord": uv_set},
                    });
                    if let Some(m) = original {
                        material["doubleSided"] = document["materials"][m]["doubleSided"].clone();
                        if material["doubleSided"].is_null() {
                            material.as_object_mut().map(|o| o.remove("doubleSided"));
                        }
                    }
                    let index = push(&mut document, "materials", material);
                    baked_material_of.insert(key, index);
                    index
                }
            };
            let primitive = &mut document["meshes"][mesh]["primitives"][p];
            if !primitive["extensions"].is_object() {
                primitive["extensions"] = json!({});
            }
            primitive["extensions"]["KHR_materials_variants"] =
                json!({"mappings": [{"material": baked, "variants": [0]}]});
        }
    }
    if !baked_material_of.is_empty() {
        if !document["extensions"].is_object() {
            document["extensions"] = json!({});
        }
        document["extensions"]["KHR_materials_variants"] = json!({"variants": [{"name": "baked"}]});
        let used = document["extensionsUsed"].as_array().cloned().unwrap_or_default();
        if !used.iter().any(|e| e == "KHR_materials_variants") {
            let mut used = used;
            used.push(json!("KHR_materials_variants"));
            document["extensionsUsed"] = Value::Array(used);
        }
    }
    document["asset"]["generator"] = json!(format!(
        "bundlebake {} (from {})",
        env!("CARGO_PKG_VERSION"),
        document["asset"]["generator"].as_str().unwrap_or("unknown")
    ));
    let text = serde_json::to_string_pretty(&document)
        .map_err(|e| BakeError::Output { path: "scene.gltf".into(), message: e.to_string() })?;
    files.push(("scene.gltf".into(), text.into_bytes()));
    Ok(files)
}

/// The buffer of the meshes of instances with generated lightmap UVs.
const GENERATED_BUFFER: &str = "lightmap-uvs.bin";

/// Gives every instance with generated lightmap UVs its own mesh (see the
/// module doc), its data in [`GENERATED_BUFFER`]; per instance index, the
/// TEXCOORD set of its generated UVs.
fn write_generated_meshes(document: &mut Value, scene: &Scene, files: &mut OutputFiles) -> HashMap<usize, u32> {
    let mut uv_sets = HashMap::new();
    let mut buffer = GltfBuffer { index: 0, bytes: Vec::new() };
    for (i, instance) in scene.instances.iter().enumerate().filter(|(_, i)| i.lightmap_size.is_some()) {
        let Some(node) = scene.nodes.iter().find(|n| n.index == instance.node_index) else {
            continue;
        };
        if buffer.bytes.is_empty() {
            buffer.index = push(document, "buffers", json!({"uri": GENERATED_BUFFER, "byteLength": 0}));
        }
        let uv_set = instance.texcoords.len() as u32;
        let material_count = document["materials"].as_array().map_or(0, Vec::len);
        let primitives = generated_primitives(document, &mut buffer, instance, node.world, uv_set, material_count);
        let mesh = push(
            document,
            "meshes",
            json!({"name": format!("{} lightmapped for {}", instance.mesh_name, instance.node_name), "primitives": primitives}),
        );
        document["nodes"][instance.node_index]["mesh"] = json!(mesh);
        uv_sets.insert(i, uv_set);
    }
    if !buffer.bytes.is_empty() {
        document["buffers"][buffer.index]["byteLength"] = json!(buffer.bytes.len());
        files.push((GENERATED_BUFFER.into(), buffer.bytes));
    }
    uv_sets
}

/// One primitive per material of `instance`, in the space of the node
/// whose world matrix is `world`.
fn generated_primitives(
    document: &mut Value,
    buffer: &mut GltfBuffer,
    instance: &MeshInstance,
    world: glam::Mat4,
    uv_set: u32,
    material_count: usize,
) -> Vec<Value> {
    let to_node = world.inverse();
    // Normals go back by the transpose of the world matrix's linear part
    // (the inverse of the inverse transpose they came by).
    let normal_to_node = Mat3::from_mat4(world).transpose();
    let lightmap_uv = instance.lightmap_uv.as_deref().unwrap_or_default();
    let has_colors = instance.colors.iter().any(|&c| c != Vec4::ONE);
    let mut materials: Vec<u32> = instance.triangle_materials.clone();
    materials.sort_unstable();
    materials.dedup();
    materials
        .into_iter()
        .map(|material| {
            let mut remap: HashMap<u32, u32> = HashMap::new();
            let mut vertices: Vec<u32> = Vec::new();
            let mut indices: Vec<u32> = Vec::new();
            for (t, triangle) in instance.triangles.iter().enumerate() {
                if instance.triangle_materials[t] != material {
                    continue;
                }
                for &v in triangle {
                    let next = vertices.len() as u32;
                    let index = *remap.entry(v).or_insert_with(|| {
                        vertices.push(v);
                        next
                    });
                    indices.push(index);
                }
            }
            let pick_vec3 = |f: &dyn Fn(usize) -> Vec3| vertices.iter().map(|&v| f(v as usize).to_array()).collect();
            let positions: Vec<[f32; 3]> = pick_vec3(&|v| to_node.transform_point3(instance.positions[v]));
            let normals: Vec<[f32; 3]> =
                pick_vec3(&|v| (normal_to_node * instance.normals[v]).try_normalize().unwrap_or(Vec3::Y));
            let pick_uv = |set: &[Vec2]| vertices.iter().map(|&v| set[v as usize].to_array()).collect::<Vec<_>>();
            let mut attributes = json!({
                "POSITION": buffer.vec3_accessor(document, &positions, true),
                "NORMAL": buffer.vec3_accessor(document, &normals, false),
            });
            for (n, set) in instance.texcoords.iter().enumerate() {
                attributes[format!("TEXCOORD_{n}")] = json!(buffer.accessor(
                    document,
                    bytemuck::cast_slice(&pick_uv(set)),
                    vertices.len(),
                    "VEC2",
                    5126,
                    34962
                ));
            }
            attributes[format!("TEXCOORD_{uv_set}")] = json!(buffer.accessor(
                document,
                bytemuck::cast_slice(&pick_uv(lightmap_uv)),
                vertices.len(),
                "VEC2",
                5126,
                34962
            ));
            if has_colors {
                let colors: Vec<[f32; 4]> = vertices.iter().map(|&v| instance.colors[v as usize].to_array()).collect();
                attributes["COLOR_0"] = json!(buffer.accessor(
                    document,
                    bytemuck::cast_slice(&colors),
                    vertices.len(),
                    "VEC4",
                    5126,
                    34962
                ));
            }
            let indices =
                buffer.accessor(document, bytemuck::cast_slice(&indices), indices.len(), "SCALAR", 5125, 34963);
            let mut primitive = json!({"attributes": attributes, "indices": indices});
            if (material as usize) < material_count {
                primitive["material"] = json!(material);
            }
            primitive
        })
        .collect()
}

/// A buffer being written: its index in the document and its bytes.
struct GltfBuffer {
    index: usize,
    bytes: Vec<u8>,
}

impl GltfBuffer {
    /// Appends `data` as a buffer view and an accessor of it; the
    /// accessor's index.
    fn accessor(
        &mut self,
        document: &mut Value,
        data: &[u8],
        count: usize,
        kind: &str,
        component: u32,
        target: u32,
    ) -> usize {
        while self.bytes.len() % 4 != 0 {
            self.bytes.push(0);
        }
        let view = push(
            document,
            "bufferViews",
            json!({"buffer": self.index, "byteOffset": self.bytes.len(), "byteLength": data.len(), "target": target}),
        );
        self.bytes.extend_from_slice(data);
        push(
            document,
            "accessors",
            json!({"bufferView": view, "componentType": component, "count": count, "type": kind}),
        )
    }

    /// A VEC3 float accessor; with its bounds (POSITION needs them).
    fn vec3_accessor(&mut self, document: &mut Value, values: &[[f32; 3]], bounds: bool) -> usize {
        let accessor = self.accessor(document, bytemuck::cast_slice(values), values.len(), "VEC3", 5126, 34962);
        if bounds {
            let (lo, hi) = values.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), v| {
                (lo.min(Vec3::from(*v)), hi.max(Vec3::from(*v)))
            });
            document["accessors"][accessor]["min"] = json!(lo.to_array());
            document["accessors"][accessor]["max"] = json!(hi.to_array());
        }
        accessor
    }
}

/// Appends `value` to the array `document[key]` (made if missing); its index.
fn push(document: &mut Value, key: &str, value: Value) -> usize {
    if !document[key].is_array() {
        document[key] = json!([]);
    }
    let array = document[key].as_array_mut().expect("made an array above");
    array.push(value);
    array.len() - 1
}
