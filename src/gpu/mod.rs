//! The GPU layer: every `unsafe` Vulkan call of the crate lives here.
//!
//! One file per Vulkan concept, in the manner of wgpu-hal's Vulkan backend:
//! [`instance`] (loader, layers, debug messenger), [`device`] (choosing a
//! physical device, the logical device, its queue and memory allocator),
//! [`buffer`] (buffers with their memory intent), [`shader`], [`descriptor`],
//! [`pipeline`] and [`command`] (recording and submitting work), and
//! [`interface`], the host mirrors of every struct the shaders share.
//!
//! Ownership is RAII throughout: each handle is placed in the type that
//! destroys it the moment it is created, so an early `?` cannot leak it.
//! Every child object keeps its parent alive through an `Arc` (buffers and
//! pipelines hold the [`device::Device`], which holds the
//! [`instance::Instance`]), and the device frees its allocator before it
//! destroys itself. Wrappers expose `raw` (the Vulkan handle) and `desc`
//! (what it was created from, including its debug name). Every object is
//! named through `VK_EXT_debug_utils` when the extension is present.
//!
//! The rest of the crate drives the GPU through safe methods; the safety
//! arguments are written at each unsafe site as `// SAFETY:` comments.

pub mod buffer;
pub mod command;
pub mod descriptor;
pub mod device;
pub mod image;
pub mod instance;
pub mod interface;
pub mod pipeline;
pub mod query;
pub mod shader;

/// Binding numbers, layout sizes and bit fields shared with the GLSL side,
/// generated from `glsl/shared.glsl` by `build.rs`.
pub mod shared {
    include!(concat!(env!("OUT_DIR"), "/shared_constants.rs"));
}

/// The compiled SPIR-V of every shader in `glsl/`.
pub mod shaders {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}

pub use buffer::{Buffer, BufferDesc, MemoryIntent, TexelView};
pub use command::{CommandRecorder, DrawRange, IndexedDraw, Submitter};
pub use descriptor::{BindingKind, DescriptorSet, DescriptorSetLayout};
pub use device::{Device, DeviceInfo, DeviceSelection};
pub use image::{Image, ImageDesc};
pub use instance::{Instance, ValidationLog};
pub use pipeline::{ComputePipeline, GraphicsDesc, GraphicsPipeline, PipelineLayout, TessellationStages};
pub use query::TimestampQueries;
