//! Shader modules from the SPIR-V that `build.rs` compiled.

use std::sync::Arc;

use ash::vk;

use crate::error::{vulkan_error, BakeError, Result};
use crate::gpu::device::Device;

/// A compiled shader as embedded in the binary.
#[derive(Debug, Clone, Copy)]
pub struct SpirvSource {
    pub name: &'static str,
    pub bytes: &'static [u8],
}

/// A shader module; only needed while pipelines are created.
pub struct ShaderModule {
    pub raw: vk::ShaderModule,
    pub desc: SpirvSource,
    device: Arc<Device>,
}

impl ShaderModule {
    pub fn new(device: &Arc<Device>, source: SpirvSource) -> Result<Self> {
        let words = ash::util::read_spv(&mut std::io::Cursor::new(source.bytes))
            .map_err(|e| BakeError::Shader { name: source.name.into(), problem: format!("invalid SPIR-V: {e}") })?;
        let create_info = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: `words` is SPIR-V produced by shaderc at build time.
        let raw = unsafe { device.raw.create_shader_module(&create_info, None) }
            .map_err(vulkan_error("vkCreateShaderModule", source.name))?;
        device.set_name(raw, source.name);
        Ok(ShaderModule { raw, desc: source, device: device.clone() })
    }
}

impl Drop for ShaderModule {
    fn drop(&mut self) {
        // SAFETY: pipelines do not keep a reference to their modules once
        // created, so the module can go whenever its owner drops it.
        unsafe { self.device.raw.destroy_shader_module(self.raw, None) };
    }
}
