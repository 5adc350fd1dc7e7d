//! Buffers, each with its own dedicated memory and a stated memory intent.
//!
//! The bake's memory must be exact and reportable, so every buffer gets a
//! dedicated allocation of its own (no sub-allocation slack to account for)
//! and a name that appears in validation messages, debuggers and the memory
//! plan.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use crate::error::{vulkan_error, BakeError, Result};
use crate::gpu::descriptor::BindingKind;
use crate::gpu::device::Device;

/// Where a buffer's memory lives, by how it is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemoryIntent {
    /// Written and read by the GPU only (device-local).
    GpuOnly,
    /// Written by the CPU, read by the GPU (upload, staging).
    CpuToGpu,
    /// Written by the GPU, read back by the CPU.
    GpuToCpu,
}

impl MemoryIntent {
    fn location(self) -> MemoryLocation {
        match self {
            MemoryIntent::GpuOnly => MemoryLocation::GpuOnly,
            MemoryIntent::CpuToGpu => MemoryLocation::CpuToGpu,
            MemoryIntent::GpuToCpu => MemoryLocation::GpuToCpu,
        }
    }
}

/// What a buffer was created from.
#[derive(Debug, Clone)]
pub struct BufferDesc {
    pub name: String,
    pub size: u64,
    pub usage: vk::BufferUsageFlags,
    pub memory: MemoryIntent,
}

impl BufferDesc {
    /// A device-local storage buffer that transfers can fill and copy.
    pub fn storage(name: impl Into<String>, size: u64) -> Self {
        BufferDesc {
            name: name.into(),
            size,
            usage: vk::BufferUsageFlags::STORAGE_BUFFER
                | vk::BufferUsageFlags::TRANSFER_DST
                | vk::BufferUsageFlags::TRANSFER_SRC,
            memory: MemoryIntent::GpuOnly,
        }
    }

    /// A device-local buffer that shaders reach through its device address,
    /// or read as texels (through a [`TexelView`]).
    pub fn addressable(name: impl Into<String>, size: u64) -> Self {
        let mut desc = BufferDesc::storage(name, size);
        desc.usage |= vk::BufferUsageFlags::SHADER_DEVICE_ADDRESS | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER;
        desc
    }

    /// A host-visible buffer that uploads come from.
    pub fn staging(name: impl Into<String>, size: u64) -> Self {
        BufferDesc {
            name: name.into(),
            size,
            usage: vk::BufferUsageFlags::TRANSFER_SRC,
            memory: MemoryIntent::CpuToGpu,
        }
    }

    /// A device-local storage buffer that shaders also reach as a texel
    /// buffer (through a [`TexelView`]).
    pub fn storage_texels(name: impl Into<String>, size: u64) -> Self {
        let mut desc = BufferDesc::storage(name, size);
        desc.usage |= vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER | vk::BufferUsageFlags::STORAGE_TEXEL_BUFFER;
        desc
    }

    /// A host-visible storage buffer the host writes and shaders read.
    pub fn host_storage(name: impl Into<String>, size: u64) -> Self {
        BufferDesc {
            name: name.into(),
            size,
            usage: vk::BufferUsageFlags::STORAGE_BUFFER,
            memory: MemoryIntent::CpuToGpu,
        }
    }

    /// A host-visible buffer that the GPU copies results into.
    pub fn readback(name: impl Into<String>, size: u64) -> Self {
        BufferDesc {
            name: name.into(),
            size,
            usage: vk::BufferUsageFlags::TRANSFER_DST,
            memory: MemoryIntent::GpuToCpu,
        }
    }
}

/// A buffer and its memory.
pub struct Buffer {
    allocation: Option<Allocation>,
    pub raw: vk::Buffer,
    pub desc: BufferDesc,
    device: Arc<Device>,
}

impl Buffer {
    pub fn new(device: &Arc<Device>, desc: BufferDesc) -> Result<Self> {
        let size = desc.size.max(4);
        let create_info =
            vk::BufferCreateInfo::default().size(size).usage(desc.usage).sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid create info; the handle goes straight into `Buffer`,
        // whose Drop destroys it.
        let raw = unsafe { device.raw.create_buffer(&create_info, None) }
            .map_err(vulkan_error("vkCreateBuffer", &desc.name))?;
        let mut buffer = Buffer { allocation: None, raw, desc, device: device.clone() };
        device.set_name(raw, &buffer.desc.name);
        // SAFETY: `raw` is a live buffer of this device.
        let requirements = unsafe { device.raw.get_buffer_memory_requirements(raw) };
        let allocation = device.allocate(&AllocationCreateDesc {
            name: &buffer.desc.name,
            requirements,
            location: buffer.desc.memory.location(),
            linear: true,
            allocation_scheme: AllocationScheme::DedicatedBuffer(raw),
        })?;
        // SAFETY: the allocation was made for this buffer's requirements
        // and is bound once, at its own offset.
        let bound = unsafe { device.raw.bind_buffer_memory(raw, allocation.memory(), allocation.offset()) };
        buffer.allocation = Some(allocation);
        bound.map_err(vulkan_error("vkBindBufferMemory", &buffer.desc.name))?;
        if let Some(allocation) = &buffer.allocation {
            // SAFETY: naming a live memory object has no other effect.
            device.set_name(unsafe { allocation.memory() }, &format!("{} memory", buffer.desc.name));
        }
        Ok(buffer)
    }

    /// The buffer's device address (it must have been created `addressable`).
    pub fn device_address(&self) -> u64 {
        let info = vk::BufferDeviceAddressInfo::default().buffer(self.raw);
        // SAFETY: the buffer is live and, being addressable, was created
        // with SHADER_DEVICE_ADDRESS usage on a device with the feature on.
        unsafe { self.device.raw.get_buffer_device_address(&info) }
    }

    /// The size of the buffer in bytes.
    pub fn size(&self) -> u64 {
        self.desc.size
    }

    /// Copies `bytes` to the start of a host-visible buffer.
    pub fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let name = self.desc.name.clone();
        let slice = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| BakeError::Gpu { resource: name.clone(), problem: "buffer is not host-visible".into() })?;
        if bytes.len() > slice.len() {
            return Err(BakeError::Gpu {
                resource: name,
                problem: format!("{} bytes do not fit in {} bytes", bytes.len(), slice.len()),
            });
        }
        slice[..bytes.len()].copy_from_slice(bytes);
        Ok(())
    }

    /// The contents of a host-visible buffer (its first `desc.size` bytes).
    pub fn read(&self) -> Result<&[u8]> {
        self.allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .map(|slice| &slice[..self.desc.size as usize])
            .ok_or_else(|| BakeError::Gpu {
                resource: self.desc.name.clone(),
                problem: "buffer is not host-visible".into(),
            })
    }
}

/// A view of a whole buffer as texels of one format, for a uniform texel
/// buffer binding (`samplerBuffer`, read only) or a storage one
/// (`imageBuffer`). The buffer must outlive it: its owner declares the view
/// before the buffer, so that it drops first.
pub struct TexelView {
    pub raw: vk::BufferView,
    /// The binding it is written to.
    pub kind: BindingKind,
    device: Arc<Device>,
}

impl TexelView {
    /// `buffer`, created `storage_texels`, as vec4 texels of 32-bit floats
    /// that shaders read.
    pub fn vec4s(device: &Arc<Device>, buffer: &Buffer) -> Result<Self> {
        Self::new(device, buffer, vk::Format::R32G32B32A32_SFLOAT, 16, BindingKind::UniformTexelBuffer)
    }

    /// `buffer`, created `storage_texels`, as texels of two 32-bit unsigned
    /// integers that shaders read and write (a format every device supports
    /// for storage texel buffers).
    pub fn uvec2s_storage(device: &Arc<Device>, buffer: &Buffer) -> Result<Self> {
        Self::new(device, buffer, vk::Format::R32G32_UINT, 8, BindingKind::StorageTexelBuffer)
    }

    /// The first `texels` texels of three 32-bit unsigned integers of
    /// `buffer`, created `addressable`, that shaders read; at most the
    /// device's limit, and the format only where the device has it
    /// ([`DeviceInfo::uint3_texel_buffers`](crate::gpu::device::DeviceInfo)).
    pub fn uvec3s_prefix(device: &Arc<Device>, buffer: &Buffer, texels: u64) -> Result<Self> {
        Self::with_range(device, buffer, vk::Format::R32G32B32_UINT, 12, texels, BindingKind::UniformTexelBuffer)
    }

    /// The first `texels` single 32-bit unsigned integers of `buffer`,
    /// created `addressable`, as above: a format every device has.
    pub fn uints_prefix(device: &Arc<Device>, buffer: &Buffer, texels: u64) -> Result<Self> {
        Self::with_range(device, buffer, vk::Format::R32_UINT, 4, texels, BindingKind::UniformTexelBuffer)
    }

    /// `buffer`, created `storage_texels`, as texels of `format`
    /// (`texel_bytes` each); refused where the device's texel buffers hold
    /// fewer texels than that.
    fn new(
        device: &Arc<Device>,
        buffer: &Buffer,
        format: vk::Format,
        texel_bytes: u64,
        kind: BindingKind,
    ) -> Result<Self> {
        Self::with_range(device, buffer, format, texel_bytes, buffer.size().max(4) / texel_bytes, kind)
    }

    /// The first `texels` texels of `buffer` as texels of `format`
    /// (`texel_bytes` each); refused where the device's texel buffers hold
    /// fewer.
    fn with_range(
        device: &Arc<Device>,
        buffer: &Buffer,
        format: vk::Format,
        texel_bytes: u64,
        texels: u64,
        kind: BindingKind,
    ) -> Result<Self> {
        let name = format!("{} texels", buffer.desc.name);
        let texels = texels.min(buffer.size().max(4) / texel_bytes).max(1);
        let limit = u64::from(device.info.max_texel_buffer_elements);
        if texels > limit {
            return Err(BakeError::Gpu {
                resource: name,
                problem: format!(
                    "{texels} texels exceed the device's maxTexelBufferElements ({limit}): bake fewer texels at a time (--region, --tiles) or lower --texels-per-meter"
                ),
            });
        }
        let create_info =
            vk::BufferViewCreateInfo::default().buffer(buffer.raw).format(format).offset(0).range(texels * texel_bytes);
        // SAFETY: the buffer is live and was created with the texel buffer
        // usage of `kind` (`storage_texels` has both, `addressable` the
        // uniform one, which is all its views are); the range lies within
        // it and within the device's limit; the handle goes straight into
        // `TexelView`.
        let raw = unsafe { device.raw.create_buffer_view(&create_info, None) }
            .map_err(vulkan_error("vkCreateBufferView", &name))?;
        device.set_name(raw, &name);
        Ok(TexelView { raw, kind, device: device.clone() })
    }
}

impl Drop for TexelView {
    fn drop(&mut self) {
        // SAFETY: no pending work uses the view when its owner drops it.
        unsafe { self.device.raw.destroy_buffer_view(self.raw, None) };
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: the owner drops a buffer only after the work using it has
        // completed (every submission is waited on); the handle and its
        // allocation belong to this device.
        unsafe { self.device.raw.destroy_buffer(self.raw, None) };
        if let Some(allocation) = self.allocation.take() {
            self.device.free(allocation);
        }
    }
}
