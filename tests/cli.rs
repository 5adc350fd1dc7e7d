//! The `bundlebake` binary: bad input fails cleanly and writes nothing; a
//! good bake writes what the README promises.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::*;
use glam::Vec3;

fn bundlebake(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bundlebake")).args(args).output().expect("run bundlebake")
}

fn small_bake_args<'a>(scene: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "bake",
        scene,
        "--out",
        out,
        "--directions",
        "64",
        "--bounces",
        "1",
        "--bundle-resolution",
        "128",
        "--resolution",
        "8",
        "--fragment-pool-mib",
        "8",
        "--validate",
        "--quiet",
    ]
}

/// Runs a bake that must fail, and checks the message names the file and
/// the problem, that it did not panic, and that no output appeared.
fn assert_fails_cleanly(scene: &Path, problem: &str) {
    let out = scene.parent().unwrap().join("out");
    let scene_arg = scene.to_str().unwrap();
    let result = bundlebake(&small_bake_args(scene_arg, out.to_str().unwrap()));
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "panicked: {stderr}");
    assert!(stderr.contains(scene.file_name().unwrap().to_str().unwrap()), "message does not name the file: {stderr}");
    assert!(stderr.contains(problem), "message does not say '{problem}': {stderr}");
    assert!(!out.exists(), "output written for bad input");
}

fn plane(dir: &Path) -> (MeshSpec, PathBuf) {
    let mesh =
        MeshSpec::quad("plane", Vec3::new(-1.0, 0.0, 1.0), Vec3::X * 2.0, Vec3::Z * -2.0, MaterialSpec::diffuse(0.5));
    let path = write_gltf(dir, "plane", std::slice::from_ref(&mesh));
    (mesh, path)
}

#[test]
fn missing_file_is_reported() {
    let dir = test_dir("cli_missing");
    assert_fails_cleanly(&dir.join("nowhere.gltf"), "No such file");
}

#[test]
fn malformed_gltf_is_reported() {
    let dir = test_dir("cli_malformed");
    let path = dir.join("broken.gltf");
    std::fs::write(&path, "{ \"asset\": { \"version\": \"2.0\" }, \"meshes\": [ {").unwrap();
    assert_fails_cleanly(&path, "not a valid glTF");
}

#[test]
fn out_of_range_index_is_reported() {
    let dir = test_dir("cli_indices");
    let (mut mesh, _) = plane(&dir);
    mesh.indices[4] = 17;
    let path = write_gltf(&dir, "bad_indices", &[mesh]);
    assert_fails_cleanly(&path, "17");
}

#[test]
fn a_primitive_naming_an_accessor_the_file_lacks_is_reported() {
    // gltf-json's validation indexes the POSITION accessor unchecked.
    let dir = test_dir("cli_dangling_accessor");
    let (_, path) = plane(&dir);
    let mut json: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    json["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 99.into();
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
    assert_fails_cleanly(&path, "accessor 99 does not exist");
}

#[test]
fn a_scene_without_lightmap_uvs_is_refused_by_bake_and_by_plan() {
    let dir = test_dir("cli_no_lightmap_uvs");
    let (mesh, _) = plane(&dir);
    let path = write_gltf(&dir, "unmapped", &[mesh.without_lightmap()]);
    assert_fails_cleanly(&path, "no mesh has the lightmap UV set");
    let out = dir.join("plan");
    let result = bundlebake(&["plan", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--regions", "2"]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "stderr: {stderr}");
    assert!(stderr.contains("unmapped.gltf") && stderr.contains("no mesh has the lightmap UV set"), "{stderr}");
    assert!(!out.exists(), "a plan written for a scene with nothing to bake");
}

#[test]
fn nan_position_is_reported() {
    let dir = test_dir("cli_nan");
    let (mut mesh, _) = plane(&dir);
    mesh.positions[2][1] = f32::NAN;
    let path = write_gltf(&dir, "nan", &[mesh]);
    assert_fails_cleanly(&path, "vertex 2");
}

#[test]
fn overflowing_fragment_pool_is_recovered_and_reported() {
    let dir = test_dir("cli_overflow");
    let layers: Vec<MeshSpec> = (0..40)
        .map(|i| {
            MeshSpec::quad(
                &format!("layer{i}"),
                Vec3::new(-1.0, i as f32 * 0.05, 1.0),
                Vec3::X * 2.0,
                Vec3::Z * -2.0,
                MaterialSpec::diffuse(0.5),
            )
        })
        .collect();
    let path = write_gltf(&dir, "layers", &layers);
    let out = dir.join("out");
    let result = bundlebake(&[
        "bake",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--directions",
        "4",
        "--bounces",
        "0",
        "--bundle-resolution",
        "1024",
        "--resolution",
        "4",
        "--fragment-pool-mib",
        "1",
        "--validate",
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(result.status.success(), "{stderr}");
    let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    let bake = &report["bake"];
    println!("{}", serde_json::to_string_pretty(bake).unwrap());
    assert!(bake["overflowed_passes"].as_u64().unwrap() > 0);
    assert!(bake["retried_passes"].as_u64().unwrap() >= 4 * bake["overflowed_passes"].as_u64().unwrap() - 4);
    assert!(bake["peak_fragments_per_direction"].as_u64().unwrap() > bake["fragment_pool_capacity"].as_u64().unwrap());
    assert!(bake["peak_pool_occupancy"].as_f64().unwrap() <= 1.0);
}

#[test]
fn impossible_budget_is_refused_with_the_setting_to_change() {
    let dir = test_dir("cli_budget");
    let (_, path) = plane(&dir);
    let out = dir.join("out");
    let mut args = small_bake_args(path.to_str().unwrap(), out.to_str().unwrap());
    args.extend(["--vram-budget-mib", "4"]);
    let result = bundlebake(&args);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("--vram-budget-mib") && stderr.contains("--fragment-pool-mib to at most"), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn bake_writes_lightmaps_and_report_with_v0_in_row_0() {
    let dir = test_dir("cli_bake");
    // A plane whose v = 1 edge runs along a tall wall: texels near v = 1
    // see less sky than those near v = 0.
    let (plane_mesh, _) = plane(&dir);
    let wall =
        MeshSpec::quad("wall", Vec3::new(-1.0, 0.0, -1.0), Vec3::X * 2.0, Vec3::Y * 2.0, MaterialSpec::diffuse(0.0))
            .without_lightmap();
    let path = write_gltf(&dir, "walled", &[plane_mesh, wall]);
    let out = dir.join("out");
    let mut args = small_bake_args(path.to_str().unwrap(), out.to_str().unwrap());
    args.retain(|a| *a != "--quiet");
    args.extend(["--json", "--sky", "1,1,1"]);
    let result = bundlebake(&args);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let report: serde_json::Value = serde_json::from_slice(&result.stdout).expect("--json prints the report");
    assert_eq!(report["lightmaps"][0]["file"], "plane.exr");
    assert_eq!(report["lightmaps"][0]["texel_count"], 64);
    assert_eq!(report["bake"]["directions"], 64);
    assert_eq!(report["bake"]["validation_messages"], 0);
    assert_eq!(report["meshes_without_lightmap"][0], "wall (mesh wall)");
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bake.json")).unwrap()).unwrap();
    assert_eq!(on_disk, report);

    let image = exr::prelude::read_first_rgba_layer_from_file(
        out.join("plane.exr"),
        |resolution, _| vec![vec![0f32; resolution.width()]; resolution.height()],
        |rows, position, (r, _g, _b, _a): (f32, f32, f32, f32)| rows[position.y()][position.x()] = r,
    )
    .unwrap();
    let rows = &image.layer_data.channel_data.pixels;
    assert_eq!((rows.len(), rows[0].len()), (8, 8));
    let row_mean = |y: usize| rows[y].iter().sum::<f32>() / 8.0;
    println!("row 0 (v = 0) {} vs row 7 (v = 1, by the wall) {}", row_mean(0), row_mean(7));
    assert!(row_mean(0) > row_mean(7) * 1.2);
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn devices_lists_a_suitable_device() {
    let result = bundlebake(&["devices", "--json"]);
    assert!(result.status.success());
    let list: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    assert!(list.as_array().unwrap().iter().any(|d| d["suitable"] == true), "{list}");
}

#[test]
fn write_gltf_gives_a_loadable_scene_with_lightmaps_and_a_baked_variant() {
    let dir = test_dir("cli_gltf");
    let (_, path) = plane(&dir);
    let out = dir.join("out");
    let mut args = small_bake_args(path.to_str().unwrap(), out.to_str().unwrap());
    args.extend(["--write-gltf", "--sky", "1"]);
    let result = bundlebake(&args);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let written = bundlebake::scene::Scene::load(&out.join("scene.gltf"), 1).expect("scene.gltf loads");
    assert_eq!(written.instances.len(), 1);
    let document: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("scene.gltf")).unwrap()).unwrap();
    let extras = &document["nodes"][0]["extras"]["bundlebake"];
    assert_eq!(extras["lightmap"], "plane.exr");
    assert_eq!(extras["uv_set"], 1);
    assert!(out.join(extras["baked_light_png"].as_str().unwrap()).is_file());
    assert_eq!(document["extensions"]["KHR_materials_variants"]["variants"][0]["name"], "baked");
    let mapping = &document["meshes"][0]["primitives"][0]["extensions"]["KHR_materials_variants"]["mappings"][0];
    let baked = &document["materials"][mapping["material"].as_u64().unwrap() as usize];
    assert_eq!(baked["emissiveTexture"]["texCoord"], 1);
    assert!(out.join("plane.bin").is_file(), "the buffer is copied beside scene.gltf");
}

#[test]
fn report_is_one_page_with_preview_thumbnails_plan_and_timings() {
    let dir = test_dir("cli_report");
    let (_, path) = plane(&dir);
    let out = dir.join("out");
    let mut args = small_bake_args(path.to_str().unwrap(), out.to_str().unwrap());
    args.extend(["--report", "--sky", "1"]);
    let result = bundlebake(&args);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("alt=\"preview of the baked scene\" src=\"data:image/png;base64,"), "no inlined preview");
    assert!(html.contains("<img class=\"thumb\" alt=\"plane\" src=\"data:image/png;base64,"), "no lightmap thumbnail");
    for section in ["Memory plan", "fragment pool", "Timings", "bundle raster (GPU)", "Warnings"] {
        assert!(html.contains(section), "no '{section}' in the report");
    }
    assert!(!html.contains("src=\"http"), "the report must be self-contained");
}

#[test]
fn generated_uvs_give_every_mesh_a_lightmap_that_preview_maps() {
    let dir = test_dir("cli_generated_uvs");
    // The plane has TEXCOORD_1; a second, bare quad has none.
    let bare =
        MeshSpec::quad("bare", Vec3::new(-1.0, 0.5, 1.0), Vec3::X * 2.0, Vec3::Z * -2.0, MaterialSpec::diffuse(0.5))
            .without_lightmap();
    let (plane_mesh, _) = plane(&dir);
    let scene = write_gltf(&dir, "two", &[plane_mesh, bare]);
    let out = dir.join("out");
    let (scene, out) = (scene.to_str().unwrap(), out.to_str().unwrap());
    let mut args = small_bake_args(scene, out);
    args.push("--generate-uvs");
    let baked = bundlebake(&args);
    assert!(baked.status.success(), "{}", String::from_utf8_lossy(&baked.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/bake.json")).unwrap()).unwrap();
    assert_eq!(report["lightmaps"].as_array().unwrap().len(), 2, "the bare quad gets a lightmap");
    let generated = &report["generated_lightmap_uvs"]["instances"];
    assert_eq!(generated[0]["node"], "bare");
    let png = dir.join("preview.png");
    let previewed =
        bundlebake(&["preview", scene, "--lightmaps", out, "--out", png.to_str().unwrap(), "--size", "64x48"]);
    assert!(previewed.status.success(), "{}", String::from_utf8_lossy(&previewed.stderr));

    // --write-gltf carries the generated UVs: the bare quad's node gets a
    // mesh of its own whose next TEXCOORD set (here 0) is the unwrap the
    // bake used, corner for corner.
    let gltf_out = dir.join("with-gltf");
    let mut with_gltf = small_bake_args(scene, gltf_out.to_str().unwrap());
    with_gltf.extend(["--generate-uvs", "--write-gltf"]);
    let written = bundlebake(&with_gltf);
    assert!(written.status.success(), "{}", String::from_utf8_lossy(&written.stderr));
    let document: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(gltf_out.join("scene.gltf")).unwrap()).unwrap();
    let bare_node = document["nodes"].as_array().unwrap().iter().find(|n| n["name"] == "bare").unwrap();
    assert_eq!(bare_node["extras"]["bundlebake"]["uv_set"], 0);
    assert!(gltf_out.join("lightmap-uvs.bin").exists());
    let mut baked_scene = bundlebake::scene::Scene::load(Path::new(scene), 1).unwrap();
    let unwrap = bundlebake::scene::unwrap::UnwrapSettings {
        texels_per_meter: report["generated_lightmap_uvs"]["settings"]["texels_per_meter"].as_f64().unwrap() as f32,
        max_resolution: report["generated_lightmap_uvs"]["settings"]["max_resolution"].as_u64().unwrap() as u32,
        fixed_resolution: report["generated_lightmap_uvs"]["settings"]["fixed_resolution"].as_u64().map(|r| r as u32),
        buried_scale: report["generated_lightmap_uvs"]["settings"]["buried_scale"].as_f64().unwrap() as f32,
        buried_split_levels: report["generated_lightmap_uvs"]["settings"]["buried_split_levels"].as_u64().unwrap()
            as u32,
    };
    bundlebake::bake::generate_lightmap_uvs(&mut baked_scene, &unwrap, Some(&gltf_out.join("lightmap-uvs"))).unwrap();
    let reloaded = bundlebake::scene::Scene::load(&gltf_out.join("scene.gltf"), 0).unwrap();
    let corners = |scene: &bundlebake::scene::Scene| {
        let instance = scene.instances.iter().find(|i| i.node_name == "bare").unwrap();
        let uv = instance.lightmap_uv.as_ref().expect("lightmap UVs");
        instance
            .triangles
            .iter()
            .flatten()
            .map(|&v| (instance.positions[v as usize], uv[v as usize]))
            .collect::<Vec<_>>()
    };
    let (baked, reread) = (corners(&baked_scene), corners(&reloaded));
    assert_eq!(baked.len(), reread.len());
    for ((p, uv), (q, uv2)) in baked.iter().zip(&reread) {
        assert!(p.distance(*q) < 1e-5 && uv.distance(*uv2) < 1e-6, "{p} {uv} against {q} {uv2}");
    }
}

#[test]
fn the_tessellated_courtyard_bakes_and_previews_tessellated_or_not() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/tessellation/courtyard.gltf");
    let dir = test_dir("cli_courtyard");
    for (name, extra) in [("tessellated", vec![]), ("off", vec!["--tessellation", "off"])] {
        let out = dir.join(name);
        let out = out.to_str().unwrap();
        let mut args = small_bake_args(scene, out);
        args.extend(["--texels-per-meter", "8", "--sun=-0.7,-0.32,-0.55:5,4.6,4.2"]);
        args.extend(extra);
        let bake = bundlebake(&args);
        assert!(bake.status.success(), "{}", String::from_utf8_lossy(&bake.stderr));
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(Path::new(out).join("bake.json")).unwrap()).unwrap();
        let tessellation = &report["bake"]["tessellation"];
        if name == "off" {
            assert!(tessellation.is_null(), "{tessellation}");
            assert_eq!(report["tessellation_override"]["mode"]["mode"], "off");
        } else {
            assert_eq!(tessellation["materials"], serde_json::json!([["ground", "flat"], ["ball", "pn"]]));
            assert!(tessellation["device_difference"].as_f64().unwrap() < 1e-5, "{tessellation}");
            assert!(tessellation["max_displacement"].as_f64().unwrap() > 0.079);
        }
        let png = Path::new(out).join("preview.png");
        let preview = bundlebake(&[
            "preview",
            scene,
            "--lightmaps",
            out,
            "--out",
            png.to_str().unwrap(),
            "--size",
            "96x64",
            "--validate",
        ]);
        assert!(preview.status.success(), "{}", String::from_utf8_lossy(&preview.stderr));
        assert!(png.is_file());
    }
    let bad = bundlebake(&["bake", scene, "--out", dir.join("bad").to_str().unwrap(), "--tessellation", "cubic"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("phong=ALPHA"));
}
