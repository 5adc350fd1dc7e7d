//! 2D images, for the preview renderer's colour and depth attachments.
//!
//! The bake itself needs no images (all its data are storage buffers, with
//! filtering done in the shaders); the preview needs a depth buffer and a
//! colour target that it copies back to the host.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use crate::error::{vulkan_error, Result};
use crate::gpu::device::Device;

/// What an image was created from.
#[derive(Debug, Clone)]
pub struct ImageDesc {
    pub name: String,
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
    pub usage: vk::ImageUsageFlags,
    pub aspect: vk::ImageAspectFlags,
}

/// A device-local 2D image with one mip level and a view of it.
pub struct Image {
    view: vk::ImageView,
    allocation: Option<Allocation>,
    pub raw: vk::Image,
    pub desc: ImageDesc,
    device: Arc<Device>,
}

impl Image {
    /// A device-local image (memory intent: GPU only).
    pub fn gpu_only(device: &Arc<Device>, desc: ImageDesc) -> Result<Self> {
        let failed = |call: &'static str, name: &str| vulkan_error(call, name);
        let create_info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(desc.format)
            .extent(vk::Extent3D { width: desc.width, height: desc.height, depth: 1 })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(desc.usage)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: valid create info; the handle goes straight into `Image`.
        let raw =
            unsafe { device.raw.create_image(&create_info, None) }.map_err(failed("vkCreateImage", &desc.name))?;
        let mut image = Image { view: vk::ImageView::null(), allocation: None, raw, desc, device: device.clone() };
        device.set_name(raw, &image.desc.name);
        // SAFETY: `raw` is a live image of this device.
        let requirements = unsafe { device.raw.get_image_memory_requirements(raw) };
        let allocation = device.allocate(&AllocationCreateDesc {
            name: &image.desc.name,
            requirements,
            location: MemoryLocation::GpuOnly,
            linear: false,
            allocation_scheme: AllocationScheme::DedicatedImage(raw),
        })?;
        // SAFETY: the allocation was made for this image and is bound once.
        let bound = unsafe { device.raw.bind_image_memory(raw, allocation.memory(), allocation.offset()) };
        image.allocation = Some(allocation);
        bound.map_err(failed("vkBindImageMemory", &image.desc.name))?;
        let view_info = vk::ImageViewCreateInfo::default()
            .image(raw)
            .view_type(vk::ImageViewType::TYPE_2D)
            .format(image.desc.format)
            .subresource_range(image.subresource_range());
        // SAFETY: the image is live with bound memory; the view goes into
        // `Image`, whose Drop destroys it before the image.
        image.view = unsafe { device.raw.create_image_view(&view_info, None) }
            .map_err(failed("vkCreateImageView", &image.desc.name))?;
        device.set_name(image.view, &format!("{} view", image.desc.name));
        Ok(image)
    }

    pub fn view(&self) -> vk::ImageView {
        self.view
    }

    pub fn subresource_range(&self) -> vk::ImageSubresourceRange {
        vk::ImageSubresourceRange::default().aspect_mask(self.desc.aspect).level_count(1).layer_count(1)
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        // SAFETY: every submission using the image was waited on; the view
        // goes before the image, the memory after both.
        unsafe {
            if self.view != vk::ImageView::null() {
                self.device.raw.destroy_image_view(self.view, None);
            }
            self.device.raw.destroy_image(self.raw, None);
        }
        if let Some(allocation) = self.allocation.take() {
            self.device.free(allocation);
        }
    }
}
