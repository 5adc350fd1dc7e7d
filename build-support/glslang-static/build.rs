//! Debian ships `libshaderc_combined.a` without glslang and SPIRV-Tools
//! inside it, but ships those as separate static archives. Whole-archive
//! linking makes their order on the linker line irrelevant, which matters
//! because rustc places this crate's libraries before shaderc-sys's.

const ARCHIVES: &[&str] = &[
    "glslang",
    "MachineIndependent",
    "GenericCodeGen",
    "OSDependent",
    "OGLCompiler",
    "SPIRV",
    "HLSL",
    "glslang-default-resource-limits",
    "SPIRV-Tools-opt",
    "SPIRV-Tools",
];

fn main() {
    let dir = std::env::var("GLSLANG_STATIC_LIB_DIR").unwrap_or_else(|_| {
        let arch = std::env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default();
        format!("/usr/lib/{arch}-linux-gnu")
    });
    println!("cargo:rerun-if-env-changed=GLSLANG_STATIC_LIB_DIR");
    for name in ARCHIVES {
        let path = std::path::Path::new(&dir).join(format!("lib{name}.a"));
        if !path.exists() {
            panic!(
                "{} not found: install Debian's glslang-dev and spirv-tools packages, \
                 set GLSLANG_STATIC_LIB_DIR, or build with --no-default-features \
                 --features shaderc-from-source",
                path.display()
            );
        }
    }
    println!("cargo:rustc-link-search=native={dir}");
    for name in ARCHIVES {
        println!("cargo:rustc-link-lib=static:+whole-archive,-bundle={name}");
    }
    println!("cargo:rustc-link-lib=dylib=stdc++");
}
