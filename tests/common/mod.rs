//! Test scenes: a small glTF writer for analytic cases, and shared checks.
#![allow(dead_code, unused_macros)]

/// Runs each named scene as a test per backend: `vulkan::NAME` and
/// `cpu::NAME`.
macro_rules! scene_by_backend_matrix {
    ($($scene:ident),+ $(,)?) => {
        mod vulkan {
            $(#[test] fn $scene() { super::$scene(bundlebake::bake::Backend::Vulkan) })+
        }
        mod cpu {
            $(#[test] fn $scene() { super::$scene(bundlebake::bake::Backend::Cpu) })+
        }
    };
}

use std::path::{Path, PathBuf};

use bundlebake::bake::texels::LayoutSettings;
use bundlebake::bake::{bake, BakeOutput, BakeSettings};
use bundlebake::scene::{LightKind, PunctualLight, Scene};
use glam::Vec3;
use serde_json::json;

#[derive(Clone, Copy, Debug)]
pub struct MaterialSpec {
    pub base_color: [f32; 3],
    pub emissive: [f32; 3],
    pub double_sided: bool,
}

impl MaterialSpec {
    pub fn diffuse(albedo: f32) -> Self {
        MaterialSpec { base_color: [albedo; 3], emissive: [0.0; 3], double_sided: false }
    }
    pub fn emitter(albedo: f32, emission: f32) -> Self {
        MaterialSpec { base_color: [albedo; 3], emissive: [emission; 3], double_sided: false }
    }
    pub fn two_sided(mut self) -> Self {
        self.double_sided = true;
        self
    }
}

#[derive(Clone, Debug)]
pub struct MeshSpec {
    pub name: String,
    pub positions: Vec<[f32; 3]>,
    pub normals: Option<Vec<[f32; 3]>>,
    pub lightmap_uv: Option<Vec<[f32; 2]>>,
    pub indices: Vec<u32>,
    pub material: MaterialSpec,
}

impl MeshSpec {
    /// A parallelogram from `corner` spanned by `u` and `v`; its front face
    /// (normal u × v) winds counter-clockwise. Lightmap UVs cover [0,1]².
    pub fn quad(name: &str, corner: Vec3, u: Vec3, v: Vec3, material: MaterialSpec) -> Self {
        let n = u.cross(v).normalize();
        let p = [corner, corner + u, corner + u + v, corner + v];
        MeshSpec {
            name: name.into(),
            positions: p.iter().map(|p| p.to_array()).collect(),
            normals: Some(vec![n.to_array(); 4]),
            lightmap_uv: Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
            indices: vec![0, 1, 2, 0, 2, 3],
            material,
        }
    }

    /// The parallelogram of [`MeshSpec::quad`] cut into `segments` quads
    /// along `u`, two triangles each.
    pub fn strip(name: &str, corner: Vec3, u: Vec3, v: Vec3, segments: u32, material: MaterialSpec) -> Self {
        let n = u.cross(v).normalize();
        let mut positions = Vec::new();
        let mut lightmap_uv = Vec::new();
        for i in 0..=segments {
            let t = i as f32 / segments as f32;
            for side in [0.0, 1.0] {
                positions.push((corner + u * t + v * side).to_array());
                lightmap_uv.push([t, side]);
            }
        }
        let indices = (0..segments)
            .flat_map(|i| {
                let (a, d, b, c) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
                [a, b, c, a, c, d]
            })
            .collect();
        MeshSpec {
            name: name.into(),
            normals: Some(vec![n.to_array(); positions.len()]),
            positions,
            lightmap_uv: Some(lightmap_uv),
            indices,
            material,
        }
    }

    pub fn without_lightmap(mut self) -> Self {
        self.lightmap_uv = None;
        self
    }
}

/// The six outward-facing walls of the box [lo, hi]: a solid box.
pub fn solid_box(prefix: &str, lo: Vec3, hi: Vec3, material: MaterialSpec) -> Vec<MeshSpec> {
    closed_box(prefix, lo, hi, material)
        .into_iter()
        .map(|mut m| {
            for tri in m.indices.chunks_mut(3) {
                tri.swap(1, 2);
            }
            m.normals = m.normals.map(|n| n.iter().map(|v| (-Vec3::from_array(*v)).to_array()).collect());
            m
        })
        .collect()
}

/// The six inward-facing walls of the box [lo, hi].
pub fn closed_box(prefix: &str, lo: Vec3, hi: Vec3, material: MaterialSpec) -> Vec<MeshSpec> {
    let s = hi - lo;
    let (x, y, z) = (Vec3::X * s.x, Vec3::Y * s.y, Vec3::Z * s.z);
    vec![
        MeshSpec::quad(&format!("{prefix}floor"), lo, z, x, material),
        MeshSpec::quad(&format!("{prefix}ceiling"), lo + y, x, z, material),
        MeshSpec::quad(&format!("{prefix}wall_x0"), lo, y, z, material),
        MeshSpec::quad(&format!("{prefix}wall_x1"), lo + x, z, y, material),
        MeshSpec::quad(&format!("{prefix}wall_z0"), lo, x, y, material),
        MeshSpec::quad(&format!("{prefix}wall_z1"), lo + z, y, x, material),
    ]
}

/// Writes `meshes` (one node each, identity transforms) as `name.gltf` and
/// `name.bin` in `dir`.
pub fn write_gltf(dir: &Path, name: &str, meshes: &[MeshSpec]) -> PathBuf {
    write_gltf_with_lights(dir, name, meshes, &[])
}

/// A KHR_lights_punctual light on a node of its own.
#[derive(Clone, Debug)]
pub struct LightSpec {
    /// The light's JSON (type, color, intensity, range, spot).
    pub light: serde_json::Value,
    pub translation: Vec3,
    /// The node's rotation as a quaternion (the light shines along its −Z).
    pub rotation: glam::Quat,
}

/// Like [`write_gltf`], with punctual lights.
pub fn write_gltf_with_lights(dir: &Path, name: &str, meshes: &[MeshSpec], lights: &[LightSpec]) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push = |bin: &mut Vec<u8>,
                    bytes: &[u8],
                    count: usize,
                    kind: &str,
                    component: u32,
                    target: u32,
                    minmax: Option<([f32; 3], [f32; 3])>| {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len(), "target": target}));
        bin.extend_from_slice(bytes);
        let mut accessor =
            json!({"bufferView": views.len() - 1, "componentType": component, "count": count, "type": kind});
        if let Some((min, max)) = minmax {
            accessor["min"] = json!(min);
            accessor["max"] = json!(max);
        }
        accessors.push(accessor);
        accessors.len() - 1
    };
    let mut gltf_meshes = Vec::new();
    let mut materials = Vec::new();
    for mesh in meshes {
        let mut lo = [f32::MAX; 3];
        let mut hi = [f32::MIN; 3];
        for p in &mesh.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let count = mesh.positions.len();
        let position =
            push(&mut bin, bytemuck::cast_slice(&mesh.positions), count, "VEC3", 5126, 34962, Some((lo, hi)));
        let mut attributes = json!({"POSITION": position});
        if let Some(normals) = &mesh.normals {
            attributes["NORMAL"] =
                json!(push(&mut bin, bytemuck::cast_slice(normals), count, "VEC3", 5126, 34962, None));
        }
        if let Some(uv) = &mesh.lightmap_uv {
            let a = push(&mut bin, bytemuck::cast_slice(uv), count, "VEC2", 5126, 34962, None);
            attributes["TEXCOORD_0"] = json!(a);
            attributes["TEXCOORD_1"] = json!(a);
        }
        let indices =
            push(&mut bin, bytemuck::cast_slice(&mesh.indices), mesh.indices.len(), "SCALAR", 5125, 34963, None);
        let m = mesh.material;
        materials.push(json!({
            "name": format!("{}_material", mesh.name),
            "pbrMetallicRoughness": {"baseColorFactor": [m.base_color[0], m.base_color[1], m.base_color[2], 1.0], "metallicFactor": 0.0},
            "emissiveFactor": m.emissive,
            "doubleSided": m.double_sided,
        }));
        gltf_meshes.push(json!({
            "name": mesh.name,
            "primitives": [{"attributes": attributes, "indices": indices, "material": materials.len() - 1}],
        }));
    }
    let mut nodes: Vec<_> = meshes.iter().enumerate().map(|(i, m)| json!({"name": m.name, "mesh": i})).collect();
    for (i, light) in lights.iter().enumerate() {
        nodes.push(json!({
            "name": format!("light{i}"),
            "translation": light.translation.to_array(),
            "rotation": light.rotation.to_array(),
            "extensions": {"KHR_lights_punctual": {"light": i}},
        }));
    }
    let bin_name = format!("{name}.bin");
    let mut document = json!({
        "asset": {"version": "2.0", "generator": "bundlebake tests"},
        "scene": 0,
        "scenes": [{"nodes": (0..meshes.len() + lights.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": gltf_meshes,
        "materials": materials,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"uri": bin_name, "byteLength": bin.len()}],
    });
    if !lights.is_empty() {
        document["extensionsUsed"] = json!(["KHR_lights_punctual"]);
        document["extensions"] =
            json!({"KHR_lights_punctual": {"lights": lights.iter().map(|l| l.light.clone()).collect::<Vec<_>>()}});
    }
    std::fs::write(dir.join(&bin_name), &bin).unwrap();
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, serde_json::to_string_pretty(&document).unwrap()).unwrap();
    path
}

/// The meshes of a closed 3 × 2.5 × 4 m room of albedo 0.7 (`floor`,
/// `ceiling`, `wall_*`) with a box (`box_*`) from `lo` to `hi` on its floor.
pub fn room_meshes(lo: Vec3, hi: Vec3, box_material: MaterialSpec) -> Vec<MeshSpec> {
    let mut meshes = closed_box("", Vec3::new(-1.5, 0.0, -2.0), Vec3::new(1.5, 2.5, 2.0), MaterialSpec::diffuse(0.7));
    meshes.extend(solid_box("box_", lo, hi, box_material));
    meshes
}

/// A point light of `candela` at `position`.
pub fn point_light(candela: f32, position: Vec3) -> LightSpec {
    LightSpec {
        light: json!({"type": "point", "intensity": candela}),
        translation: position,
        rotation: glam::Quat::IDENTITY,
    }
}

/// The room of [`room_meshes`] with a box of albedo 0.7, lit only by a
/// 100 cd point light under the ceiling, written to `test_dir(name)`.
pub fn point_lit_room(name: &str) -> Scene {
    let meshes = room_meshes(Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 0.8, 0.5), MaterialSpec::diffuse(0.7));
    let light = point_light(100.0, Vec3::new(0.4, 2.2, 0.8));
    Scene::load(&write_gltf_with_lights(&test_dir(name), "room", &meshes, &[light]), 1).unwrap()
}

/// The room of [`room_meshes`] whose ceiling a point light 5 cm below it
/// lights in one bright spot: the spot reflects two fifths of the room's
/// light (tests/lit_surfaces.rs), and the first bounce's mean over the
/// receivers exceeds the direct light's (tests/bounces.rs).
pub fn hot_spot_room(name: &str) -> Scene {
    let meshes = room_meshes(Vec3::new(-0.6, 0.0, -0.6), Vec3::new(0.4, 0.9, 0.4), MaterialSpec::diffuse(0.5));
    let light = point_light(20.0, Vec3::new(0.3, 2.45, 0.4));
    Scene::load(&write_gltf_with_lights(&test_dir(name), "room", &meshes, &[light]), 1).unwrap()
}

/// A directional light travelling along `direction`, of `lux` illuminance.
pub fn sun(direction: Vec3, lux: f32) -> PunctualLight {
    PunctualLight {
        name: "sun".into(),
        kind: LightKind::Directional,
        intensity: Vec3::splat(lux),
        range: None,
        position: Vec3::ZERO,
        direction: direction.normalize(),
    }
}

/// A fresh directory under the target directory for one test's files.
pub fn test_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every lightmap `side` texels square.
pub fn fixed_layout(side: u32) -> LayoutSettings {
    LayoutSettings { fixed_resolution: Some(side), ..LayoutSettings::default() }
}

/// Small settings for analytic tests on lavapipe; validation on.
pub fn test_settings() -> BakeSettings {
    BakeSettings {
        directions: 256,
        bounces: Some(0),
        seed: 1,
        bundle_resolution: Some(256),
        fragment_pool_mib: 16,
        directions_per_submit: 32,
        sky: Vec3::ZERO,
        layout: LayoutSettings { fixed_resolution: Some(16), ..LayoutSettings::default() },
        validate: true,
        ..BakeSettings::default()
    }
}

/// Bakes a scene and asserts that the validation layer stayed silent.
pub fn bake_checked(scene: &Scene, settings: &BakeSettings) -> BakeOutput {
    bake_checked_with_events(scene, settings, &mut |_| {})
}

/// [`bake_checked`], telling `events` what the bake reports as it goes.
pub fn bake_checked_with_events(
    scene: &Scene,
    settings: &BakeSettings,
    events: &mut dyn FnMut(bundlebake::bake::BakeEvent<'_>),
) -> BakeOutput {
    let output = bake(scene, settings, events).expect("bake");
    assert_eq!(output.stats.validation_messages, 0, "validation messages: {:#?}", output.validation_messages);
    output
}

/// Mean irradiance over the valid texels of lightmap `index`.
pub fn mean_texel_irradiance(output: &BakeOutput, lightmap: u32) -> Vec3 {
    let mut sum = Vec3::ZERO;
    let mut n = 0;
    for (r, kind) in output.texels.receivers.kinds.iter().enumerate() {
        if let bundlebake::bake::texels::ReceiverKind::Texel { lightmap: l, .. } = kind {
            if *l == lightmap && !output.resolved.invalid[r] {
                sum += output.resolved.irradiance[r];
                n += 1;
            }
        }
    }
    assert!(n > 0, "lightmap {lightmap} has no valid texels");
    sum / n as f32
}

/// The lightmap index of the node named `name`.
pub fn lightmap_of(scene: &Scene, output: &BakeOutput, name: &str) -> u32 {
    output
        .texels
        .lightmaps
        .iter()
        .position(|l| scene.instances[l.instance].node_name == name)
        .unwrap_or_else(|| panic!("no lightmap for {name}")) as u32
}
