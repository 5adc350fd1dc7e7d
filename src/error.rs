//! The one error type of the library. Each variant names what failed (the
//! file, the mesh, the Vulkan call and the resource) and, where the user can
//! do something about it, what to change.

use std::path::PathBuf;

use ash::vk;

#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("{}: not a valid glTF 2.0 file: {message}", path.display())]
    Gltf { path: PathBuf, message: String },

    #[error("{}: mesh '{mesh}', primitive {primitive}: {problem}", path.display())]
    InvalidMesh { path: PathBuf, mesh: String, primitive: usize, problem: String },

    #[error("{}: {problem}", path.display())]
    InvalidScene { path: PathBuf, problem: String },

    #[error("invalid setting {setting}: {problem}")]
    InvalidSetting { setting: &'static str, problem: String },

    #[error("cannot load the Vulkan library: {0} (install a Vulkan loader and driver, e.g. Debian's libvulkan1 and mesa-vulkan-drivers)")]
    Loader(String),

    #[error("{call} failed for {resource}: {result}")]
    Vulkan { call: &'static str, resource: String, result: vk::Result },

    #[error("allocating {resource}: {source}")]
    Allocation {
        resource: String,
        #[source]
        source: gpu_allocator::AllocationError,
    },

    #[error("no Vulkan device can run the bake:\n{report}")]
    NoSuitableDevice { report: String },

    #[error("no Vulkan device matches --device {requested}; available:\n{available}")]
    DeviceNotFound { requested: String, available: String },

    #[error("{resource}: {problem}")]
    Gpu { resource: String, problem: String },

    #[error("shader {name}: {problem}")]
    Shader { name: String, problem: String },

    #[error(
        "the fragment pool overflowed on direction {direction}: a single bundle ray met {needed} \
         fragments but the pool holds {capacity} ({pool_mib} MiB); raise --fragment-pool-mib"
    )]
    FragmentPoolOverflow { direction: u32, needed: u64, capacity: u64, pool_mib: u64 },

    #[error("{} validation-layer message(s) were reported (first: {first})", count)]
    Validation { count: u64, first: String },

    #[error("writing {}: {message}", path.display())]
    Output { path: PathBuf, message: String },
}

pub type Result<T, E = BakeError> = std::result::Result<T, E>;

/// The error of a failed Vulkan `call` on `resource`, for `map_err`.
pub(crate) fn vulkan_error(call: &'static str, resource: &str) -> impl FnOnce(vk::Result) -> BakeError + use<> {
    let resource = resource.to_owned();
    move |result| BakeError::Vulkan { call, resource, result }
}

impl BakeError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        BakeError::Io { path: path.into(), source }
    }
}
