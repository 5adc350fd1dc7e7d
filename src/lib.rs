//! bundlebake: a Vulkan global-illumination baker using ray bundle tracing.
#![deny(unsafe_op_in_unsafe_fn)]

pub mod bake;
pub mod bench;
pub mod directional;
pub mod directions;
pub mod error;
pub mod gltf_out;
pub mod gpu;
pub mod jobs;
pub mod output;
pub mod picture;
pub mod preview;
pub mod report_html;
pub mod scene;
pub mod sky;
pub mod volume;

pub use error::{BakeError, Result};
