//! Link-only crate: its build script adds Debian's static glslang and
//! SPIRV-Tools archives to whatever links it (bundlebake's build script,
//! through the `shaderc` crate). It has no Rust items.
