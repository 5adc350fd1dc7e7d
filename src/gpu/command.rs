//! Recording and submitting work.
//!
//! The bake is a sequence of synchronous batches: record a command buffer,
//! submit it, wait on its fence, read results back. [`Submitter`] owns the
//! pool, the command buffer and the fence for that; [`CommandRecorder`] is
//! the safe recording interface the bake stages use, so that no `unsafe`
//! leaves this module. Dependencies between passes are global memory
//! barriers: every pass of the bake reads what the previous one wrote, so
//! finer barriers would buy nothing on the devices we run on.

use std::ffi::CString;
use std::sync::Arc;

use ash::vk;

use crate::error::{vulkan_error, Result};
use crate::gpu::buffer::{Buffer, BufferDesc};
use crate::gpu::descriptor::DescriptorSet;
use crate::gpu::device::Device;
use crate::gpu::image::Image;
use crate::gpu::pipeline::{ComputePipeline, GraphicsPipeline, PipelineLayout};
use crate::gpu::query::TimestampQueries;

/// A command pool, one primary command buffer and a fence.
pub struct Submitter {
    fence: vk::Fence,
    pool: vk::CommandPool,
    command_buffer: vk::CommandBuffer,
    device: Arc<Device>,
}

impl Submitter {
    pub fn new(device: &Arc<Device>, name: &str) -> Result<Self> {
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(device.queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid create info; the pool goes straight into `Submitter`.
        let pool = unsafe { device.raw.create_command_pool(&pool_info, None) }
            .map_err(vulkan_error("vkCreateCommandPool", name))?;
        let mut submitter = Submitter {
            fence: vk::Fence::null(),
            pool,
            command_buffer: vk::CommandBuffer::null(),
            device: device.clone(),
        };
        device.set_name(pool, &format!("{name} command pool"));
        let allocate_info = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is live; the buffer is freed with it.
        submitter.command_buffer = unsafe { device.raw.allocate_command_buffers(&allocate_info) }
            .map_err(vulkan_error("vkAllocateCommandBuffers", name))?[0];
        device.set_name(submitter.command_buffer, &format!("{name} command buffer"));
        // SAFETY: valid create info; the fence is destroyed in Drop.
        submitter.fence = unsafe { device.raw.create_fence(&vk::FenceCreateInfo::default(), None) }
            .map_err(vulkan_error("vkCreateFence", name))?;
        device.set_name(submitter.fence, &format!("{name} fence"));
        Ok(submitter)
    }

    /// Records work with `record`, submits it and waits for it to finish.
    pub fn submit<T>(&mut self, what: &str, record: impl FnOnce(&mut CommandRecorder<'_>) -> Result<T>) -> Result<T> {
        let device = &self.device;
        let failed = |call: &'static str| vulkan_error(call, what);
        // SAFETY: the previous submission was waited on, so the command
        // buffer is not pending and may be reset and re-recorded.
        unsafe {
            device
                .raw
                .reset_command_buffer(self.command_buffer, vk::CommandBufferResetFlags::empty())
                .map_err(failed("vkResetCommandBuffer"))?;
            device
                .raw
                .begin_command_buffer(
                    self.command_buffer,
                    &vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )
                .map_err(failed("vkBeginCommandBuffer"))?;
        }
        let mut recorder = CommandRecorder { device, raw: self.command_buffer };
        let recorded = record(&mut recorder);
        // SAFETY: recording began above; ending it is required even if the
        // closure failed, so that the buffer can be reset next time.
        let ended = unsafe { device.raw.end_command_buffer(self.command_buffer) };
        let value = recorded?;
        ended.map_err(failed("vkEndCommandBuffer"))?;
        let command_buffers = [self.command_buffer];
        let submit_info = [vk::SubmitInfo::default().command_buffers(&command_buffers)];
        // SAFETY: the command buffer is fully recorded and the fence is
        // unsignalled; every resource it uses is owned by the caller, who
        // keeps it alive across this call, which waits for completion.
        unsafe {
            device.raw.queue_submit(device.queue, &submit_info, self.fence).map_err(failed("vkQueueSubmit"))?;
            let waited = device.raw.wait_for_fences(&[self.fence], true, u64::MAX);
            let reset = device.raw.reset_fences(&[self.fence]);
            waited.map_err(failed("vkWaitForFences"))?;
            reset.map_err(failed("vkResetFences"))?;
        }
        Ok(value)
    }

    /// Fills a device-local buffer with `bytes` through a staging buffer
    /// that is freed when the copy has finished.
    pub fn upload(&mut self, destination: &Buffer, bytes: &[u8]) -> Result<()> {
        if bytes.is_empty() {
            return Ok(());
        }
        let mut staging = Buffer::new(
            &self.device,
            BufferDesc::staging(format!("{} staging", destination.desc.name), bytes.len() as u64),
        )?;
        staging.write(bytes)?;
        self.submit(&format!("upload {}", destination.desc.name), |recorder| {
            recorder.copy(&staging, 0, destination, 0, bytes.len() as u64);
            Ok(())
        })
    }

    /// Copies a device-local buffer back to the host.
    pub fn download(&mut self, source: &Buffer) -> Result<Vec<u8>> {
        let readback =
            Buffer::new(&self.device, BufferDesc::readback(format!("{} readback", source.desc.name), source.size()))?;
        self.submit(&format!("download {}", source.desc.name), |recorder| {
            recorder.copy(source, 0, &readback, 0, source.size());
            Ok(())
        })?;
        Ok(readback.read()?.to_vec())
    }
}

impl Drop for Submitter {
    fn drop(&mut self) {
        // SAFETY: every submission is waited on before `submit` returns, so
        // nothing is pending; destroying the pool frees its command buffer.
        unsafe {
            self.device.raw.destroy_fence(self.fence, None);
            self.device.raw.destroy_command_pool(self.pool, None);
        }
    }
}

/// What the indexed draws of one rendering pass bind: one index buffer,
/// drawn in ranges, each with its own pipeline (say, untessellated meshes
/// and then tessellated ones), all with the same layout, set and push
/// constants.
pub struct IndexedDraw<'a> {
    pub layout: &'a PipelineLayout,
    pub set: &'a DescriptorSet,
    pub push_constants: &'a [u8],
    pub indices: &'a Buffer,
    pub ranges: &'a [DrawRange<'a>],
}

/// A range of an index buffer and the pipeline that draws it.
pub struct DrawRange<'a> {
    pub pipeline: &'a GraphicsPipeline,
    pub first_index: u32,
    pub index_count: u32,
}

/// A command buffer being recorded.
pub struct CommandRecorder<'a> {
    device: &'a Device,
    raw: vk::CommandBuffer,
}

impl CommandRecorder<'_> {
    /// Makes all earlier writes visible to all later commands.
    pub fn barrier(&mut self) {
        let barriers = [vk::MemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            .src_access_mask(vk::AccessFlags2::MEMORY_WRITE)
            .dst_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            .dst_access_mask(vk::AccessFlags2::MEMORY_READ | vk::AccessFlags2::MEMORY_WRITE)];
        let dependency = vk::DependencyInfo::default().memory_barriers(&barriers);
        // SAFETY: recording is in progress on this command buffer.
        unsafe { self.device.raw.cmd_pipeline_barrier2(self.raw, &dependency) };
    }

    /// Sets every 32-bit word of `buffer` to `value`.
    pub fn fill(&mut self, buffer: &Buffer, value: u32) {
        // SAFETY: the buffer has TRANSFER_DST usage (all storage buffers do)
        // and is alive until the submission completes.
        unsafe { self.device.raw.cmd_fill_buffer(self.raw, buffer.raw, 0, vk::WHOLE_SIZE, value) };
    }

    /// Fills the first `words` 32-bit words of `buffer` (all of it where
    /// it holds fewer).
    pub fn fill_words(&mut self, buffer: &Buffer, words: u64, value: u32) {
        let size = (words * 4).min(buffer.desc.size & !3);
        if size == 0 {
            return;
        }
        // SAFETY: as `fill`; the size is a multiple of 4 within the buffer.
        unsafe { self.device.raw.cmd_fill_buffer(self.raw, buffer.raw, 0, size, value) };
    }

    pub fn copy(
        &mut self,
        source: &Buffer,
        source_offset: u64,
        destination: &Buffer,
        destination_offset: u64,
        size: u64,
    ) {
        let region = [vk::BufferCopy::default().src_offset(source_offset).dst_offset(destination_offset).size(size)];
        // SAFETY: both buffers are alive until the submission completes and
        // the caller passes ranges inside them.
        unsafe { self.device.raw.cmd_copy_buffer(self.raw, source.raw, destination.raw, &region) };
    }

    /// Resets every query of `queries` before they are written again.
    pub fn reset_timestamps(&mut self, queries: &TimestampQueries) {
        // SAFETY: recording is in progress; the pool is live and no other
        // submission is using it.
        unsafe { self.device.raw.cmd_reset_query_pool(self.raw, queries.raw, 0, queries.count) };
    }

    /// Writes timestamp `index` once all earlier commands have completed.
    pub fn timestamp(&mut self, queries: &TimestampQueries, index: u32) {
        if index < queries.count {
            // SAFETY: recording is in progress; the query was reset in this
            // command buffer and is written once.
            unsafe {
                self.device.raw.cmd_write_timestamp2(
                    self.raw,
                    vk::PipelineStageFlags2::ALL_COMMANDS,
                    queries.raw,
                    index,
                )
            };
        }
    }

    /// Opens a named region for debuggers and profilers.
    pub fn begin_label(&mut self, name: &str) {
        if let (Some(debug_utils), Ok(name)) = (self.device.debug_utils(), CString::new(name)) {
            let label = vk::DebugUtilsLabelEXT::default().label_name(&name);
            // SAFETY: recording is in progress; the label is a local.
            unsafe { debug_utils.cmd_begin_debug_utils_label(self.raw, &label) };
        }
    }

    pub fn end_label(&mut self) {
        if let Some(debug_utils) = self.device.debug_utils() {
            // SAFETY: paired with `begin_label` by the caller.
            unsafe { debug_utils.cmd_end_debug_utils_label(self.raw) };
        }
    }

    /// Rasterizes `index_count` indices of `indices` with `pipeline` over a
    /// `viewport_size`² viewport, keeping only the fragments inside the
    /// render area at `area_origin` of size `area_extent` (no attachments).
    /// The viewport is the same for every area, so a pixel is rasterized
    /// identically whichever area it falls in.
    pub fn draw_attachmentless(
        &mut self,
        draw: &IndexedDraw<'_>,
        viewport_size: u32,
        area_origin: [u32; 2],
        area_extent: [u32; 2],
    ) {
        let area = vk::Rect2D::default()
            .offset(vk::Offset2D { x: area_origin[0] as i32, y: area_origin[1] as i32 })
            .extent(vk::Extent2D { width: area_extent[0], height: area_extent[1] });
        let rendering = vk::RenderingInfo::default().render_area(area).layer_count(1);
        let viewport = [vk::Viewport::default()
            .width(viewport_size as f32)
            .height(viewport_size as f32)
            .min_depth(0.0)
            .max_depth(1.0)];
        self.render(&rendering, &viewport[0], area, draw);
    }

    /// Records one indexed draw inside a dynamic-rendering pass.
    fn render(
        &mut self,
        rendering: &vk::RenderingInfo<'_>,
        viewport: &vk::Viewport,
        scissor: vk::Rect2D,
        draw: &IndexedDraw<'_>,
    ) {
        // SAFETY: recording is in progress; every range's pipeline was
        // created for the attachments `rendering` names (formats and count)
        // with the draw's layout, the index ranges lie in the index buffer, everything
        // bound lives until the submission completes, and the push-constant
        // range matches the layout's.
        unsafe {
            let d = &self.device.raw;
            d.cmd_begin_rendering(self.raw, rendering);
            d.cmd_set_viewport(self.raw, 0, std::slice::from_ref(viewport));
            d.cmd_set_scissor(self.raw, 0, &[scissor]);
            d.cmd_bind_descriptor_sets(
                self.raw,
                vk::PipelineBindPoint::GRAPHICS,
                draw.layout.raw,
                0,
                &[draw.set.raw],
                &[],
            );
            d.cmd_push_constants(self.raw, draw.layout.raw, vk::ShaderStageFlags::ALL, 0, draw.push_constants);
            d.cmd_bind_index_buffer(self.raw, draw.indices.raw, 0, vk::IndexType::UINT32);
            for range in draw.ranges.iter().filter(|r| r.index_count > 0) {
                d.cmd_bind_pipeline(self.raw, vk::PipelineBindPoint::GRAPHICS, range.pipeline.raw);
                d.cmd_draw_indexed(self.raw, range.index_count, 1, range.first_index, 0, 0);
            }
            d.cmd_end_rendering(self.raw);
        }
    }

    /// Moves `image` from `from` to `to`, after all earlier work.
    pub fn transition(&mut self, image: &Image, from: vk::ImageLayout, to: vk::ImageLayout) {
        let barriers = [vk::ImageMemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            .src_access_mask(vk::AccessFlags2::MEMORY_WRITE)
            .dst_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            .dst_access_mask(vk::AccessFlags2::MEMORY_READ | vk::AccessFlags2::MEMORY_WRITE)
            .old_layout(from)
            .new_layout(to)
            .image(image.raw)
            .subresource_range(image.subresource_range())];
        let dependency = vk::DependencyInfo::default().image_memory_barriers(&barriers);
        // SAFETY: recording is in progress; the image is live and in `from`.
        unsafe { self.device.raw.cmd_pipeline_barrier2(self.raw, &dependency) };
    }

    /// Draws `index_count` indices into `color` and `depth` (cleared first;
    /// both must be in their attachment layouts).
    pub fn draw_to(&mut self, color: &Image, depth: &Image, clear: [f32; 4], draw: &IndexedDraw<'_>) {
        let (width, height) = (color.desc.width, color.desc.height);
        let area = vk::Rect2D::default().extent(vk::Extent2D { width, height });
        let color_attachments = [vk::RenderingAttachmentInfo::default()
            .image_view(color.view())
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue { color: vk::ClearColorValue { float32: clear } })];
        let depth_attachment = vk::RenderingAttachmentInfo::default()
            .image_view(depth.view())
            .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .clear_value(vk::ClearValue { depth_stencil: vk::ClearDepthStencilValue { depth: 1.0, stencil: 0 } });
        let rendering = vk::RenderingInfo::default()
            .render_area(area)
            .layer_count(1)
            .color_attachments(&color_attachments)
            .depth_attachment(&depth_attachment);
        let viewport = vk::Viewport::default().width(width as f32).height(height as f32).min_depth(0.0).max_depth(1.0);
        self.render(&rendering, &viewport, area, draw);
    }

    /// Copies a colour image (in TRANSFER_SRC_OPTIMAL) into a buffer, rows
    /// tightly packed.
    pub fn copy_image_to_buffer(&mut self, image: &Image, buffer: &Buffer) {
        let region = [vk::BufferImageCopy::default()
            .image_subresource(vk::ImageSubresourceLayers::default().aspect_mask(image.desc.aspect).layer_count(1))
            .image_extent(vk::Extent3D { width: image.desc.width, height: image.desc.height, depth: 1 })];
        // SAFETY: recording is in progress; the buffer is large enough for
        // the image's texels and both live until the submission completes.
        unsafe {
            self.device.raw.cmd_copy_image_to_buffer(
                self.raw,
                image.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                buffer.raw,
                &region,
            )
        };
    }

    /// Runs `pipeline` over workgroups `first..first + groups`
    /// (`gl_WorkGroupID` counts from `first`).
    pub fn dispatch_from(
        &mut self,
        pipeline: &ComputePipeline,
        layout: &PipelineLayout,
        set: &DescriptorSet,
        push_constants: &[u8],
        first: u32,
        groups: u32,
    ) {
        // SAFETY: recording is in progress; everything bound lives until
        // the submission completes; the pipeline was created with
        // DISPATCH_BASE.
        unsafe {
            let d = &self.device.raw;
            d.cmd_bind_pipeline(self.raw, vk::PipelineBindPoint::COMPUTE, pipeline.raw);
            d.cmd_bind_descriptor_sets(self.raw, vk::PipelineBindPoint::COMPUTE, layout.raw, 0, &[set.raw], &[]);
            d.cmd_push_constants(self.raw, layout.raw, vk::ShaderStageFlags::ALL, 0, push_constants);
            d.cmd_dispatch_base(self.raw, first, 0, 0, groups, 1, 1);
        }
    }

    /// Runs `pipeline` over `groups` workgroups.
    pub fn dispatch(
        &mut self,
        pipeline: &ComputePipeline,
        layout: &PipelineLayout,
        set: &DescriptorSet,
        push_constants: &[u8],
        groups: u32,
    ) {
        self.dispatch_from(pipeline, layout, set, push_constants, 0, groups);
    }
}
