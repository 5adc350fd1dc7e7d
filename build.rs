//! Compiles every shader in `glsl/` to SPIR-V in `OUT_DIR` with shaderc, and
//! turns the `#define`s of `glsl/shared.glsl` into Rust constants, so that
//! binding numbers and layout sizes have one source of truth.
//!
//! A shader that does not compile fails the build with shaderc's message.

#[cfg(feature = "system-shaderc")]
extern crate glslang_static;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const SHARED_HEADER: &str = "shared.glsl";

fn shader_kind(path: &Path) -> Option<shaderc::ShaderKind> {
    match path.extension()?.to_str()? {
        "vert" => Some(shaderc::ShaderKind::Vertex),
        "frag" => Some(shaderc::ShaderKind::Fragment),
        "comp" => Some(shaderc::ShaderKind::Compute),
        "tesc" => Some(shaderc::ShaderKind::TessControl),
        "tese" => Some(shaderc::ShaderKind::TessEvaluation),
        "geom" => Some(shaderc::ShaderKind::Geometry),
        _ => None,
    }
}

/// Resolves `#include "name"` against `glsl/`.
fn include_from(options: &mut shaderc::CompileOptions<'_>, glsl_dir: &Path) {
    let include_dir = glsl_dir.to_path_buf();
    options.set_include_callback(move |name, _, _, _| {
        let path = include_dir.join(name);
        std::fs::read_to_string(&path)
            .map(|content| shaderc::ResolvedInclude { resolved_name: path.display().to_string(), content })
            .map_err(|e| format!("{}: {e}", path.display()))
    });
}

fn main() {
    let glsl_dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("glsl");
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    println!("cargo:rerun-if-changed={}", glsl_dir.display());

    let mut entries: Vec<PathBuf> =
        std::fs::read_dir(&glsl_dir).expect("glsl/ directory").map(|e| e.expect("glsl/ entry").path()).collect();
    entries.sort();
    for path in &entries {
        println!("cargo:rerun-if-changed={}", path.display());
    }

    let compiler = shaderc::Compiler::new().expect("shaderc compiler");
    let mut options = shaderc::CompileOptions::new().expect("shaderc options");
    // SPIR-V 1.3 (Vulkan 1.1): lavapipe rejects some intrinsics, such as
    // gl_HelperInvocation, when compiled for SPIR-V 1.6.
    options.set_target_env(shaderc::TargetEnv::Vulkan, shaderc::EnvVersion::Vulkan1_1 as u32);
    options.set_optimization_level(shaderc::OptimizationLevel::Performance);
    options.set_warnings_as_errors();
    include_from(&mut options, &glsl_dir);

    // The layout test reads struct names and member offsets from SPIR-V,
    // which the optimizer strips: every shader is also compiled without
    // optimization, with debug names, for that test alone.
    let mut reflection_options = shaderc::CompileOptions::new().expect("shaderc options");
    reflection_options.set_target_env(shaderc::TargetEnv::Vulkan, shaderc::EnvVersion::Vulkan1_1 as u32);
    reflection_options.set_optimization_level(shaderc::OptimizationLevel::Zero);
    reflection_options.set_generate_debug_info();
    include_from(&mut reflection_options, &glsl_dir);

    let mut shader_consts = String::new();
    let mut reflection_entries = String::new();
    for path in &entries {
        let Some(kind) = shader_kind(path) else {
            continue;
        };
        let file_name = path.file_name().unwrap().to_str().unwrap().to_owned();
        let source = std::fs::read_to_string(path).expect("read shader");
        let artifact = match compiler.compile_into_spirv(&source, kind, &file_name, "main", Some(&options)) {
            Ok(artifact) => artifact,
            Err(error) => {
                eprintln!("{error}");
                panic!("shader {file_name} failed to compile:\n{error}");
            }
        };
        let spv_name = format!("{file_name}.spv");
        std::fs::write(out_dir.join(&spv_name), artifact.as_binary_u8()).expect("write SPIR-V");
        let const_name = file_name.replace('.', "_").to_uppercase();
        writeln!(
            shader_consts,
            "pub const {const_name}: crate::gpu::shader::SpirvSource = crate::gpu::shader::SpirvSource {{ name: {file_name:?}, bytes: include_bytes!(concat!(env!(\"OUT_DIR\"), \"/{spv_name}\")) }};"
        )
        .unwrap();
        let reflection = compiler
            .compile_into_spirv(&source, kind, &file_name, "main", Some(&reflection_options))
            .unwrap_or_else(|error| panic!("shader {file_name} failed to compile for reflection:\n{error}"));
        let reflection_name = format!("{file_name}.reflect.spv");
        std::fs::write(out_dir.join(&reflection_name), reflection.as_binary_u8()).expect("write SPIR-V");
        writeln!(
            reflection_entries,
            "    crate::gpu::shader::SpirvSource {{ name: {file_name:?}, bytes: include_bytes!(concat!(env!(\"OUT_DIR\"), \"/{reflection_name}\")) }},"
        )
        .unwrap();
    }
    writeln!(
        shader_consts,
        "/// Every shader compiled without optimization, with debug names, for the layout test.\n#[cfg(test)]\npub const REFLECTION: &[crate::gpu::shader::SpirvSource] = &[\n{reflection_entries}];"
    )
    .unwrap();
    std::fs::write(out_dir.join("shaders.rs"), shader_consts).expect("write shaders.rs");

    let header = std::fs::read_to_string(glsl_dir.join(SHARED_HEADER)).expect("glsl/shared.glsl");
    let mut binding_consts = String::new();
    for line in header.lines() {
        let mut words = line.split_whitespace();
        if words.next() != Some("#define") {
            continue;
        }
        let (Some(name), Some(value), None) = (words.next(), words.next(), words.next()) else {
            continue;
        };
        let value = value.trim_end_matches('u');
        let parsed =
            if let Some(hex) = value.strip_prefix("0x") { u32::from_str_radix(hex, 16) } else { value.parse::<u32>() };
        if let Ok(number) = parsed {
            writeln!(binding_consts, "pub const {name}: u32 = {number};").unwrap();
        }
    }
    std::fs::write(out_dir.join("shared_constants.rs"), binding_consts).expect("write shared_constants.rs");
}
