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

use std::collections::HashMap;
use std::path::Path;

use glam::Vec3;
use serde_json::{json, Value};

use crate::bake::resolve::outgoing_radiance;
use crate::bake::BakeOutput;
use crate::error::{BakeError, Result};
use crate::output::BakeReport;
use crate::picture::{png_bytes, tone_mapped_rgba};
use crate::scene::Scene;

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
    output: &BakeOutput,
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

    let radiance = baked_radiance(output);
    let mut baked_material_of: HashMap<(usize, usize), usize> = HashMap::new();
    for (l, record) in report.lightmaps.iter().enumerate() {
        let lightmap = &output.texels.lightmaps[l];
        let instance = &scene.instances[lightmap.instance];
        let png_name = record.file.replace(".exr", ".baked.png");
        let rgba = tone_mapped_rgba(&radiance[l], BAKED_PNG_EXPOSURE);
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
            "uv_set": lightmap_uv_set,
            "quantity": "irradiance E (linear RGB float32); a surface of albedo rho shows rho*E/pi",
            "width": record.width,
            "height": record.height,
        });
        let mesh = instance.mesh_index;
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
                        "emissiveTexture": {"index": texture_index, "texCoord": lightmap_uv_set},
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

/// Appends `value` to the array `document[key]` (made if missing); its index.
fn push(document: &mut Value, key: &str, value: Value) -> usize {
    if !document[key].is_array() {
        document[key] = json!([]);
    }
    let array = document[key].as_array_mut().expect("made an array above");
    array.push(value);
    array.len() - 1
}
