//! Descriptor set layouts and sets, bound by explicit binding number.
//!
//! The bake uses one set shared by all its stages, of storage buffers and
//! texel buffers (data that lavapipe then fetches with vector loads, where
//! it reads a storage buffer lane by lane: uniform ones for what shaders
//! only read, storage ones for what they also write); each buffer or view
//! is written to the binding number that `glsl/shared.glsl` gives it, never
//! by call order.

use std::sync::Arc;

use ash::vk;

use crate::error::{vulkan_error, Result};
use crate::gpu::buffer::{Buffer, TexelView};
use crate::gpu::device::Device;

/// What a binding of a set holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BindingKind {
    StorageBuffer,
    /// `samplerBuffer` and the like: read only.
    UniformTexelBuffer,
    /// `imageBuffer` and the like: read and written.
    StorageTexelBuffer,
}

impl BindingKind {
    const ALL: [BindingKind; 3] =
        [BindingKind::StorageBuffer, BindingKind::UniformTexelBuffer, BindingKind::StorageTexelBuffer];

    fn descriptor_type(self) -> vk::DescriptorType {
        match self {
            BindingKind::StorageBuffer => vk::DescriptorType::STORAGE_BUFFER,
            BindingKind::UniformTexelBuffer => vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
            BindingKind::StorageTexelBuffer => vk::DescriptorType::STORAGE_TEXEL_BUFFER,
        }
    }
}

/// A layout of bindings visible to every stage.
pub struct DescriptorSetLayout {
    pub raw: vk::DescriptorSetLayout,
    pub bindings: Vec<(u32, BindingKind)>,
    device: Arc<Device>,
}

impl DescriptorSetLayout {
    /// A layout of storage buffers only.
    pub fn storage_buffers(device: &Arc<Device>, name: &str, bindings: &[u32]) -> Result<Self> {
        let kinds: Vec<(u32, BindingKind)> = bindings.iter().map(|&b| (b, BindingKind::StorageBuffer)).collect();
        Self::new(device, name, &kinds)
    }

    pub fn new(device: &Arc<Device>, name: &str, bindings: &[(u32, BindingKind)]) -> Result<Self> {
        let layout_bindings: Vec<_> = bindings
            .iter()
            .map(|&(binding, kind)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(binding)
                    .descriptor_type(kind.descriptor_type())
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::ALL)
            })
            .collect();
        let create_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&layout_bindings);
        // SAFETY: valid create info built from locals.
        let raw = unsafe { device.raw.create_descriptor_set_layout(&create_info, None) }
            .map_err(vulkan_error("vkCreateDescriptorSetLayout", name))?;
        device.set_name(raw, name);
        Ok(DescriptorSetLayout { raw, bindings: bindings.to_vec(), device: device.clone() })
    }
}

impl Drop for DescriptorSetLayout {
    fn drop(&mut self) {
        // SAFETY: sets and pipeline layouts made from it hold no reference
        // that outlives their own use, which has completed.
        unsafe { self.device.raw.destroy_descriptor_set_layout(self.raw, None) };
    }
}

/// One descriptor set, in a pool of its own.
pub struct DescriptorSet {
    pool: vk::DescriptorPool,
    pub raw: vk::DescriptorSet,
    device: Arc<Device>,
}

impl DescriptorSet {
    pub fn new(device: &Arc<Device>, name: &str, layout: &DescriptorSetLayout) -> Result<Self> {
        let pool_sizes: Vec<vk::DescriptorPoolSize> = BindingKind::ALL
            .into_iter()
            .map(|kind| (kind, layout.bindings.iter().filter(|b| b.1 == kind).count() as u32))
            .filter(|&(_, count)| count > 0)
            .map(|(kind, count)| vk::DescriptorPoolSize::default().ty(kind.descriptor_type()).descriptor_count(count))
            .collect();
        let pool_info = vk::DescriptorPoolCreateInfo::default().max_sets(1).pool_sizes(&pool_sizes);
        // SAFETY: valid create info; the pool goes into `DescriptorSet`.
        let pool = unsafe { device.raw.create_descriptor_pool(&pool_info, None) }
            .map_err(vulkan_error("vkCreateDescriptorPool", name))?;
        let mut set = DescriptorSet { pool, raw: vk::DescriptorSet::null(), device: device.clone() };
        device.set_name(pool, &format!("{name} pool"));
        let layouts = [layout.raw];
        let allocate_info = vk::DescriptorSetAllocateInfo::default().descriptor_pool(pool).set_layouts(&layouts);
        // SAFETY: the pool has room for exactly this one set.
        let sets = unsafe { device.raw.allocate_descriptor_sets(&allocate_info) }
            .map_err(vulkan_error("vkAllocateDescriptorSets", name))?;
        set.raw = sets[0];
        device.set_name(set.raw, name);
        Ok(set)
    }

    /// Points each binding at a whole buffer.
    pub fn write_buffers(&self, buffers: &[(u32, &Buffer)]) {
        self.write(buffers, &[]);
    }

    /// Points each binding at a whole buffer or at a texel view of one.
    pub fn write(&self, buffers: &[(u32, &Buffer)], views: &[(u32, &TexelView)]) {
        let infos: Vec<[vk::DescriptorBufferInfo; 1]> = buffers
            .iter()
            .map(|(_, buffer)| [vk::DescriptorBufferInfo::default().buffer(buffer.raw).offset(0).range(vk::WHOLE_SIZE)])
            .collect();
        let handles: Vec<[vk::BufferView; 1]> = views.iter().map(|(_, view)| [view.raw]).collect();
        let write = |binding: u32, kind: BindingKind| {
            vk::WriteDescriptorSet::default()
                .dst_set(self.raw)
                .dst_binding(binding)
                .descriptor_type(kind.descriptor_type())
        };
        let buffer_writes =
            buffers.iter().zip(&infos).map(|((b, _), info)| write(*b, BindingKind::StorageBuffer).buffer_info(info));
        let view_writes = views.iter().zip(&handles).map(|((b, view), h)| write(*b, view.kind).texel_buffer_view(h));
        let writes: Vec<_> = buffer_writes.chain(view_writes).collect();
        // SAFETY: the set is not in use by any pending command buffer when
        // it is written (the bake writes it before recording), and the
        // buffers and views outlive every use of the set.
        unsafe { self.device.raw.update_descriptor_sets(&writes, &[]) };
    }
}

impl Drop for DescriptorSet {
    fn drop(&mut self) {
        // SAFETY: destroying the pool frees its set; no pending work uses it.
        unsafe { self.device.raw.destroy_descriptor_pool(self.pool, None) };
    }
}
