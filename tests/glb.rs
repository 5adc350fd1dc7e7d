//! A binary glTF (`.glb`) with its texture embedded in the BIN chunk, as
//! real exported files come (the vr-gallery scene is one): it bakes with
//! the texture's albedo, and the preview shows it.

mod common;

use std::path::{Path, PathBuf};

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::preview::{render_preview, CameraSpec, PreviewMode, PreviewSettings};
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;
use serde_json::{json, Value};

/// A 2 × 2 PNG, every texel the sRGB colour `rgb`.
fn png(rgb: [u8; 3]) -> Vec<u8> {
    let image = image::RgbImage::from_pixel(2, 2, image::Rgb(rgb));
    let mut bytes = std::io::Cursor::new(Vec::new());
    image.write_to(&mut bytes, image::ImageOutputFormat::Png).unwrap();
    bytes.into_inner()
}

/// `gltf` (a `.gltf` with one `.bin` beside it) as one `.glb`: the buffer
/// becomes the BIN chunk, `image` is appended to it as a buffer view, and
/// every material takes it as its base colour texture.
fn as_glb(gltf: &Path, image: &[u8]) -> PathBuf {
    let mut document: Value = serde_json::from_str(&std::fs::read_to_string(gltf).unwrap()).unwrap();
    let mut bin = std::fs::read(gltf.with_extension("bin")).unwrap();
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let views = document["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": image.len()}));
    let view = views.len() - 1;
    bin.extend_from_slice(image);
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    document["buffers"] = json!([{"byteLength": bin.len()}]);
    document["images"] = json!([{"bufferView": view, "mimeType": "image/png"}]);
    document["textures"] = json!([{"source": 0}]);
    for material in document["materials"].as_array_mut().unwrap() {
        material["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0, "texCoord": 0});
    }
    let mut text = serde_json::to_vec(&document).unwrap();
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    let mut glb = Vec::new();
    glb.extend_from_slice(b"glTF");
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&((12 + 8 + text.len() + 8 + bin.len()) as u32).to_le_bytes());
    glb.extend_from_slice(&(text.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"JSON");
    glb.extend_from_slice(&text);
    glb.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"BIN\0");
    glb.extend_from_slice(&bin);
    let path = gltf.with_extension("glb");
    std::fs::write(&path, glb).unwrap();
    path
}

#[test]
fn glb_with_an_embedded_texture_bakes_its_albedo_and_previews_it() {
    let dir = test_dir("glb_embedded");
    let floor =
        MeshSpec::quad("floor", Vec3::new(-1.0, 0.0, 1.0), Vec3::X * 2.0, Vec3::Z * -2.0, MaterialSpec::diffuse(1.0));
    let glb = as_glb(&write_gltf(&dir, "floor", &[floor]), &png([255, 128, 0]));
    std::fs::remove_file(dir.join("floor.gltf")).unwrap();
    std::fs::remove_file(dir.join("floor.bin")).unwrap();
    let scene = Scene::load(&glb, 1).unwrap();
    let texture = scene.materials[0].base_color_texture.as_ref().expect("the embedded texture");
    assert_eq!((texture.width, texture.height), (2, 2));

    let mut settings = test_settings();
    settings.sky = Vec3::ONE;
    let output = bake_checked(&scene, &settings);
    // sRGB 255, 128, 0 is linear 1, 0.216, 0.
    let expected = Vec3::new(1.0, 0.2158605, 0.0);
    for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
        if matches!(kind, ReceiverKind::Texel { .. }) {
            let albedo = output.texels.receivers.albedo[r];
            assert!((albedo - expected).abs().max_element() < 1e-3, "albedo {albedo}");
        }
    }
    // --write-gltf from the .glb: its BIN chunk goes beside scene.gltf,
    // which loads with the same texture and a lightmap variant.
    let out = dir.join("out");
    let report = bundlebake::output::report(&scene, &output);
    let files = bundlebake::gltf_out::baked_gltf(&scene, &report, std::slice::from_ref(&output), 1).unwrap();
    assert!(files.iter().any(|(name, _)| name == "floor.bin"));
    bundlebake::output::write_bake(&out, &report, &output, &files).unwrap();
    let written = Scene::load(&out.join("scene.gltf"), 1).unwrap();
    assert_eq!(written.instances.len(), 1);
    let copy = written.materials[0].base_color_texture.as_ref().expect("the texture, from the written .bin");
    assert_eq!(copy.texels, texture.texels);
    let preview = render_preview(
        &scene,
        &out,
        &PreviewSettings {
            width: 32,
            height: 24,
            mode: PreviewMode::Shaded,
            camera: Some(CameraSpec { eye: Vec3::new(0.0, 2.0, 1.0), target: Vec3::ZERO, fov_degrees: 45.0 }),
            validate: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(preview.validation_messages, 0);
    // Seen from above, the floor fills the middle of the view: orange
    // (its texture), not grey.
    let centre = &preview.rgba[((12 * 32 + 16) * 4) as usize..][..3];
    assert!(centre[0] > centre[1] && centre[1] > centre[2], "centre pixel {centre:?}");
}
