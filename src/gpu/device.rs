//! Choosing a physical device, and the logical device with its one queue and
//! its memory allocator.
//!
//! The bake needs: Vulkan 1.3 (dynamic rendering without attachments,
//! synchronization2), fragment-stage stores and atomics (the linked-list
//! append), buffer device addresses (a fragment pool larger than one
//! storage-buffer binding may be), tessellation shaders (the bundle pass reproduces run-time
//! tessellation), and one queue family with graphics and compute. Among the
//! devices that have all of it, a discrete GPU is preferred, then an
//! integrated one, then anything else (lavapipe is a CPU device).

use std::ffi::CString;
use std::sync::{Arc, Mutex};

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, Allocator, AllocatorCreateDesc};

use crate::error::{vulkan_error, BakeError, Result};
use crate::gpu::instance::Instance;

/// Which device `--device` asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DeviceSelection {
    /// The best suitable device.
    Auto,
    /// The n-th device as `bundlebake devices` lists it.
    Index(usize),
    /// The first device whose name contains this text (case-insensitive).
    Name(String),
}

impl DeviceSelection {
    /// Parses `--device NAME|INDEX`.
    pub fn parse(text: &str) -> Self {
        match text.parse::<usize>() {
            Ok(index) => DeviceSelection::Index(index),
            Err(_) => DeviceSelection::Name(text.to_owned()),
        }
    }
}

/// What a physical device is and whether it can run the bake.
#[derive(Debug, Clone)]
pub struct DeviceInfo {
    pub index: usize,
    pub name: String,
    pub device_type: &'static str,
    pub api_version: String,
    pub driver: String,
    /// Requirements the device lacks; empty when it is suitable.
    pub missing: Vec<String>,
    pub max_storage_buffer_range: u64,
    /// The most texels a texel buffer view holds.
    pub max_texel_buffer_elements: u32,
    pub max_push_constants_size: u32,
    /// The largest single allocation (and so fragment pool) the device makes.
    pub max_memory_allocation_size: u64,
    pub max_viewport_dimensions: [u32; 2],
    pub max_framebuffer_size: u32,
    /// Whether the bake's queue can write timestamps, and their tick.
    pub timestamps: bool,
    pub timestamp_period_ns: f32,
    pub device_local_bytes: u64,
    /// Whether fragment shaders may ballot and shuffle within a subgroup,
    /// so that bundle fragments reserve pool nodes one atomic per subgroup.
    pub fragment_subgroup_ballot: bool,
    /// Whether uniform texel buffers may have three 32-bit unsigned
    /// components (R32G32B32_UINT, optional in Vulkan), the fragment
    /// pool's nodes.
    pub uint3_texel_buffers: bool,
    queue_family: Option<u32>,
    physical: vk::PhysicalDevice,
}

impl DeviceInfo {
    pub fn is_suitable(&self) -> bool {
        self.missing.is_empty()
    }

    /// Rays on a side of the largest screen the device rasterizes.
    pub fn max_screen(&self) -> u32 {
        self.max_viewport_dimensions[0].min(self.max_viewport_dimensions[1]).min(self.max_framebuffer_size)
    }

    fn preference(&self) -> u32 {
        match self.device_type {
            "discrete GPU" => 4,
            "integrated GPU" => 3,
            "virtual GPU" => 2,
            "CPU" => 1,
            _ => 0,
        }
    }
}

/// Lists every physical device with what it lacks for the bake.
pub fn enumerate(instance: &Instance) -> Result<Vec<DeviceInfo>> {
    // SAFETY: the instance is valid for the duration of these queries.
    let physicals = unsafe { instance.raw.enumerate_physical_devices() }
        .map_err(vulkan_error("vkEnumeratePhysicalDevices", "instance"))?;
    let mut infos = Vec::with_capacity(physicals.len());
    for (index, &physical) in physicals.iter().enumerate() {
        let mut driver_properties = vk::PhysicalDeviceDriverProperties::default();
        let mut properties11 = vk::PhysicalDeviceVulkan11Properties::default();
        let mut properties2 =
            vk::PhysicalDeviceProperties2::default().push_next(&mut driver_properties).push_next(&mut properties11);
        let mut features12 = vk::PhysicalDeviceVulkan12Features::default();
        let mut features13 = vk::PhysicalDeviceVulkan13Features::default();
        let mut features2 =
            vk::PhysicalDeviceFeatures2::default().push_next(&mut features12).push_next(&mut features13);
        // SAFETY: `physical` came from this instance; the output structs
        // are valid, correctly chained locals.
        let (queue_families, memory, uint3_format) = unsafe {
            instance.raw.get_physical_device_properties2(physical, &mut properties2);
            instance.raw.get_physical_device_features2(physical, &mut features2);
            (
                instance.raw.get_physical_device_queue_family_properties(physical),
                instance.raw.get_physical_device_memory_properties(physical),
                instance.raw.get_physical_device_format_properties(physical, vk::Format::R32G32B32_UINT),
            )
        };
        let uint3_texel_buffers = uint3_format.buffer_features.contains(vk::FormatFeatureFlags::UNIFORM_TEXEL_BUFFER);
        let properties = properties2.properties;
        let features = features2.features;
        let api = properties.api_version;
        let mut missing = Vec::new();
        if api < vk::API_VERSION_1_3 {
            missing.push(format!(
                "Vulkan 1.3 (the device offers {}.{})",
                vk::api_version_major(api),
                vk::api_version_minor(api)
            ));
        }
        if features.fragment_stores_and_atomics == vk::FALSE {
            missing.push("fragmentStoresAndAtomics (fragment-stage atomics for the linked lists)".into());
        }
        if features.tessellation_shader == vk::FALSE {
            missing.push("tessellationShader".into());
        }
        if features12.buffer_device_address == vk::FALSE {
            missing.push("bufferDeviceAddress (fragment pools beyond one binding's range)".into());
        }
        if features13.dynamic_rendering == vk::FALSE {
            missing.push("dynamicRendering".into());
        }
        if features13.synchronization2 == vk::FALSE {
            missing.push("synchronization2".into());
        }
        let wanted = vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE;
        let queue_family =
            queue_families.iter().position(|family| family.queue_flags.contains(wanted)).map(|i| i as u32);
        if queue_family.is_none() {
            missing.push("a queue family with graphics and compute".into());
        }
        let device_local_bytes = memory.memory_heaps[..memory.memory_heap_count as usize]
            .iter()
            .filter(|heap| heap.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
            .map(|heap| heap.size)
            .max()
            .unwrap_or(0);
        let device_type = match properties.device_type {
            vk::PhysicalDeviceType::DISCRETE_GPU => "discrete GPU",
            vk::PhysicalDeviceType::INTEGRATED_GPU => "integrated GPU",
            vk::PhysicalDeviceType::VIRTUAL_GPU => "virtual GPU",
            vk::PhysicalDeviceType::CPU => "CPU",
            _ => "other",
        };
        infos.push(DeviceInfo {
            index,
            name: properties.device_name_as_c_str().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            device_type,
            api_version: format!(
                "{}.{}.{}",
                vk::api_version_major(api),
                vk::api_version_minor(api),
                vk::api_version_patch(api)
            ),
            driver: format!(
                "{} {}",
                driver_properties.driver_name_as_c_str().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                driver_properties.driver_info_as_c_str().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
            )
            .trim()
            .to_owned(),
            missing,
            max_storage_buffer_range: u64::from(properties.limits.max_storage_buffer_range),
            max_texel_buffer_elements: properties.limits.max_texel_buffer_elements,
            max_push_constants_size: properties.limits.max_push_constants_size,
            max_memory_allocation_size: properties11.max_memory_allocation_size,
            max_viewport_dimensions: properties.limits.max_viewport_dimensions,
            max_framebuffer_size: properties.limits.max_framebuffer_width.min(properties.limits.max_framebuffer_height),
            timestamps: queue_family.is_some_and(|f| queue_families[f as usize].timestamp_valid_bits > 0)
                && properties.limits.timestamp_period > 0.0,
            timestamp_period_ns: properties.limits.timestamp_period,
            device_local_bytes,
            fragment_subgroup_ballot: properties11.subgroup_supported_stages.contains(vk::ShaderStageFlags::FRAGMENT)
                && properties11
                    .subgroup_supported_operations
                    .contains(vk::SubgroupFeatureFlags::BALLOT | vk::SubgroupFeatureFlags::SHUFFLE),
            uint3_texel_buffers,
            queue_family,
            physical,
        });
    }
    Ok(infos)
}

fn describe(infos: &[DeviceInfo]) -> String {
    if infos.is_empty() {
        return "  (none: is a Vulkan driver installed? Debian: mesa-vulkan-drivers)".into();
    }
    infos
        .iter()
        .map(|info| {
            let status =
                if info.is_suitable() { "suitable".to_owned() } else { format!("missing {}", info.missing.join(", ")) };
            format!("  [{}] {} ({}): {}", info.index, info.name, info.device_type, status)
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The logical device, its queue and its allocator.
pub struct Device {
    // Dropped (emptied) in Drop before the device is destroyed.
    allocator: Mutex<Option<Allocator>>,
    debug_utils: Option<ash::ext::debug_utils::Device>,
    pub raw: ash::Device,
    pub queue: vk::Queue,
    pub queue_family: u32,
    pub info: DeviceInfo,
    pub instance: Arc<Instance>,
}

/// The device that `selection` names among `infos`, or the best suitable
/// one.
pub fn select<'i>(infos: &'i [DeviceInfo], selection: &DeviceSelection) -> Result<&'i DeviceInfo> {
    match selection {
        DeviceSelection::Auto => infos
            .iter()
            .filter(|info| info.is_suitable())
            .max_by_key(|info| (info.preference(), std::cmp::Reverse(info.index)))
            .ok_or_else(|| BakeError::NoSuitableDevice { report: describe(infos) }),
        DeviceSelection::Index(index) => infos
            .get(*index)
            .ok_or_else(|| BakeError::DeviceNotFound { requested: index.to_string(), available: describe(infos) }),
        DeviceSelection::Name(name) => {
            let wanted = name.to_lowercase();
            infos
                .iter()
                .find(|info| info.name.to_lowercase().contains(&wanted))
                .ok_or_else(|| BakeError::DeviceNotFound { requested: name.clone(), available: describe(infos) })
        }
    }
}

impl Device {
    /// Opens the device that `selection` names, or the best suitable one.
    pub fn new(instance: Arc<Instance>, selection: &DeviceSelection) -> Result<Arc<Self>> {
        let infos = enumerate(&instance)?;
        let chosen = select(&infos, selection)?;
        if !chosen.is_suitable() {
            return Err(BakeError::NoSuitableDevice { report: describe(std::slice::from_ref(chosen)) });
        }
        let info = chosen.clone();
        let queue_family = info
            .queue_family
            .ok_or_else(|| BakeError::NoSuitableDevice { report: describe(std::slice::from_ref(chosen)) })?;

        let priorities = [1.0f32];
        let queue_infos =
            [vk::DeviceQueueCreateInfo::default().queue_family_index(queue_family).queue_priorities(&priorities)];
        let features =
            vk::PhysicalDeviceFeatures::default().fragment_stores_and_atomics(true).tessellation_shader(true);
        let mut features12 = vk::PhysicalDeviceVulkan12Features::default().buffer_device_address(true);
        let mut features13 =
            vk::PhysicalDeviceVulkan13Features::default().dynamic_rendering(true).synchronization2(true);
        let mut features2 = vk::PhysicalDeviceFeatures2::default()
            .features(features)
            .push_next(&mut features12)
            .push_next(&mut features13);
        let create_info = vk::DeviceCreateInfo::default().queue_create_infos(&queue_infos).push_next(&mut features2);
        // SAFETY: the physical device belongs to this instance, the
        // requested features were checked as supported, and the chained
        // structs are live locals.
        let raw = unsafe { instance.raw.create_device(info.physical, &create_info, None) }
            .map_err(vulkan_error("vkCreateDevice", &info.name))?;
        // SAFETY: the queue family and index were requested above.
        let queue = unsafe { raw.get_device_queue(queue_family, 0) };
        let debug_utils = instance.debug_utils_enabled.then(|| ash::ext::debug_utils::Device::new(&instance.raw, &raw));

        // The device exists from here: put it into its owner before any
        // further fallible step.
        let device = Device { allocator: Mutex::new(None), debug_utils, raw, queue, queue_family, info, instance };
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: device.instance.raw.clone(),
            device: device.raw.clone(),
            physical_device: device.info.physical,
            debug_settings: Default::default(),
            buffer_device_address: true,
            allocation_sizes: Default::default(),
        })
        .map_err(|source| BakeError::Allocation { resource: "allocator".into(), source })?;
        *device.allocator.lock().unwrap_or_else(|e| e.into_inner()) = Some(allocator);
        device.set_name(device.queue, "bundlebake queue");
        Ok(Arc::new(device))
    }

    /// Names a Vulkan object for debuggers and validation messages.
    pub fn set_name<H: vk::Handle>(&self, handle: H, name: &str) {
        let Some(debug_utils) = &self.debug_utils else {
            return;
        };
        let Ok(name) = CString::new(name) else {
            return;
        };
        let name_info = vk::DebugUtilsObjectNameInfoEXT::default().object_handle(handle).object_name(&name);
        // SAFETY: the handle is a live object of this device; naming has no
        // other effect. A failure to name is not worth failing the bake.
        let _ = unsafe { debug_utils.set_debug_utils_object_name(&name_info) };
    }

    pub(crate) fn debug_utils(&self) -> Option<&ash::ext::debug_utils::Device> {
        self.debug_utils.as_ref()
    }

    pub(crate) fn allocate(&self, desc: &AllocationCreateDesc<'_>) -> Result<Allocation> {
        let mut guard = self.allocator.lock().unwrap_or_else(|e| e.into_inner());
        let allocator = guard.as_mut().ok_or_else(|| BakeError::Allocation {
            resource: desc.name.to_owned(),
            source: gpu_allocator::AllocationError::Internal("allocator already destroyed".into()),
        })?;
        allocator.allocate(desc).map_err(|source| BakeError::Allocation { resource: desc.name.to_owned(), source })
    }

    pub(crate) fn free(&self, allocation: Allocation) {
        let mut guard = self.allocator.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(allocator) = guard.as_mut() {
            // A failed free only leaks until the allocator is dropped.
            let _ = allocator.free(allocation);
        }
    }

    /// Blocks until the device has finished all submitted work.
    pub fn wait_idle(&self) -> Result<()> {
        // SAFETY: the device is valid; waiting has no preconditions.
        unsafe { self.raw.device_wait_idle() }.map_err(vulkan_error("vkDeviceWaitIdle", &self.info.name))
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: every object created from this device holds an Arc of it,
        // so none is alive; waiting first makes sure none is in use.
        unsafe {
            let _ = self.raw.device_wait_idle();
            drop(self.allocator.lock().unwrap_or_else(|e| e.into_inner()).take());
            self.raw.destroy_device(None);
        }
    }
}
