//! bundlebake: a Vulkan global-illumination baker using ray bundle tracing.
#![deny(unsafe_op_in_unsafe_fn)]

pub mod error;
pub mod gpu;
pub mod scene;

pub use error::{BakeError, Result};
