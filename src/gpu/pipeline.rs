//! Pipeline layouts and the bake's two kinds of pipeline: the bundle
//! rasterizer (graphics, no attachments) and compute passes.
//!
//! The bundle pipeline keeps every surface layer: no depth test, no
//! culling, no colour attachments (fragments only write storage buffers),
//! counter-clockwise front faces as glTF defines them. Viewport and scissor
//! are dynamic so that one pipeline serves any bundle tile. The preview
//! pipeline is the same with a depth test and a colour target. Either may
//! add tessellation control and evaluation stages, and then draws patch
//! lists.

use std::sync::Arc;

use ash::vk;

use crate::error::{vulkan_error, BakeError, Result};
use crate::gpu::descriptor::DescriptorSetLayout;
use crate::gpu::device::Device;
use crate::gpu::shader::{ShaderModule, SpirvSource};

/// A pipeline layout: one descriptor set and one push-constant block
/// visible to all stages.
pub struct PipelineLayout {
    pub raw: vk::PipelineLayout,
    pub push_constant_bytes: u32,
    device: Arc<Device>,
}

impl PipelineLayout {
    pub fn new(
        device: &Arc<Device>,
        name: &str,
        set_layout: &DescriptorSetLayout,
        push_constant_bytes: u32,
    ) -> Result<Self> {
        let set_layouts = [set_layout.raw];
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::ALL)
            .offset(0)
            .size(push_constant_bytes)];
        let create_info =
            vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts).push_constant_ranges(&ranges);
        // SAFETY: valid create info built from locals.
        let raw = unsafe { device.raw.create_pipeline_layout(&create_info, None) }
            .map_err(vulkan_error("vkCreatePipelineLayout", name))?;
        device.set_name(raw, name);
        Ok(PipelineLayout { raw, push_constant_bytes, device: device.clone() })
    }
}

impl Drop for PipelineLayout {
    fn drop(&mut self) {
        // SAFETY: no pending work uses the layout when its owner drops it.
        unsafe { self.device.raw.destroy_pipeline_layout(self.raw, None) };
    }
}

fn pipeline_error(call: &'static str, name: &str) -> impl FnOnce((Vec<vk::Pipeline>, vk::Result)) -> BakeError {
    let error = vulkan_error(call, name);
    move |(_, result)| error(result)
}

/// A stage's 32-bit specialization constants, `(constant_id, value)`.
struct Specialization {
    entries: Vec<vk::SpecializationMapEntry>,
    values: Vec<u32>,
}

impl Specialization {
    fn new(constants: &[(u32, u32)]) -> Self {
        let entries = (0..constants.len())
            .map(|k| vk::SpecializationMapEntry { constant_id: constants[k].0, offset: 4 * k as u32, size: 4 })
            .collect();
        Specialization { entries, values: constants.iter().map(|c| c.1).collect() }
    }

    fn info(&self) -> vk::SpecializationInfo<'_> {
        vk::SpecializationInfo::default().map_entries(&self.entries).data(bytemuck::cast_slice(&self.values))
    }
}

/// A compute pipeline.
pub struct ComputePipeline {
    pub raw: vk::Pipeline,
    pub name: String,
    device: Arc<Device>,
}

impl ComputePipeline {
    pub fn new(device: &Arc<Device>, layout: &PipelineLayout, shader: SpirvSource) -> Result<Self> {
        Self::specialized(device, layout, shader, shader.name, &[])
    }

    /// The pipeline of `shader` with its 32-bit specialization constants
    /// `(constant_id, value)` set, named `name`.
    pub fn specialized(
        device: &Arc<Device>,
        layout: &PipelineLayout,
        shader: SpirvSource,
        name: &str,
        constants: &[(u32, u32)],
    ) -> Result<Self> {
        let module = ShaderModule::new(device, shader)?;
        let specialization = Specialization::new(constants);
        let specialization_info = specialization.info();
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module.raw)
            .name(c"main")
            .specialization_info(&specialization_info);
        // Dispatches may start at a workgroup other than 0
        // (`CommandRecorder::dispatch_from`).
        let create_info = [vk::ComputePipelineCreateInfo::default()
            .flags(vk::PipelineCreateFlags::DISPATCH_BASE)
            .stage(stage)
            .layout(layout.raw)];
        // SAFETY: the module, layout and specialization data are live; the
        // returned pipeline goes straight into `ComputePipeline`.
        let raw = unsafe { device.raw.create_compute_pipelines(vk::PipelineCache::null(), &create_info, None) }
            .map_err(pipeline_error("vkCreateComputePipelines", name))?[0];
        device.set_name(raw, name);
        Ok(ComputePipeline { raw, name: name.into(), device: device.clone() })
    }
}

impl Drop for ComputePipeline {
    fn drop(&mut self) {
        // SAFETY: no pending work uses the pipeline when its owner drops it.
        unsafe { self.device.raw.destroy_pipeline(self.raw, None) };
    }
}

/// The tessellation stages of a graphics pipeline: it then draws patch
/// lists of `patch_control_points` vertices.
#[derive(Debug, Clone, Copy)]
pub struct TessellationStages {
    pub control: SpirvSource,
    pub evaluation: SpirvSource,
    pub patch_control_points: u32,
}

/// What a graphics pipeline draws and into what.
#[derive(Debug, Clone, Copy)]
pub struct GraphicsDesc<'a> {
    pub name: &'a str,
    pub vertex: SpirvSource,
    /// Tessellation control and evaluation between the vertex and fragment
    /// stages; without them the pipeline draws triangle lists.
    pub tessellation: Option<TessellationStages>,
    pub fragment: SpirvSource,
    /// The fragment stage's specialization constants, `(constant_id, value)`.
    pub fragment_constants: &'a [(u32, u32)],
    /// The colour attachment's format; none for attachment-less passes.
    pub color_format: Option<vk::Format>,
    /// The depth attachment's format; depth testing is on when there is one.
    pub depth_format: Option<vk::Format>,
    /// Which winding is front-facing as seen through the caller's projection.
    pub front_face: vk::FrontFace,
}

impl<'a> GraphicsDesc<'a> {
    /// The bundle rasterizer: all layers, both faces, no attachments,
    /// counter-clockwise front faces as glTF defines them.
    pub fn attachmentless(name: &'a str, vertex: SpirvSource, fragment: SpirvSource) -> Self {
        GraphicsDesc {
            name,
            vertex,
            tessellation: None,
            fragment,
            fragment_constants: &[],
            color_format: None,
            depth_format: None,
            front_face: vk::FrontFace::COUNTER_CLOCKWISE,
        }
    }
}

/// A graphics pipeline: both faces rasterized (the shaders decide what a
/// back face means), triangle or patch lists pulled from storage buffers
/// (no vertex input), dynamic viewport and scissor.
pub struct GraphicsPipeline {
    pub raw: vk::Pipeline,
    pub name: String,
    device: Arc<Device>,
}

impl GraphicsPipeline {
    pub fn new(device: &Arc<Device>, layout: &PipelineLayout, desc: &GraphicsDesc<'_>) -> Result<Self> {
        let mut sources = vec![(vk::ShaderStageFlags::VERTEX, desc.vertex)];
        if let Some(tessellation) = desc.tessellation {
            sources.push((vk::ShaderStageFlags::TESSELLATION_CONTROL, tessellation.control));
            sources.push((vk::ShaderStageFlags::TESSELLATION_EVALUATION, tessellation.evaluation));
        }
        sources.push((vk::ShaderStageFlags::FRAGMENT, desc.fragment));
        let modules = sources
            .iter()
            .map(|&(stage, source)| Ok((stage, ShaderModule::new(device, source)?)))
            .collect::<Result<Vec<_>>>()?;
        let fragment_specialization = Specialization::new(desc.fragment_constants);
        let fragment_info = fragment_specialization.info();
        let stages: Vec<_> = modules
            .iter()
            .map(|(stage, module)| {
                let info = vk::PipelineShaderStageCreateInfo::default().stage(*stage).module(module.raw).name(c"main");
                if *stage == vk::ShaderStageFlags::FRAGMENT {
                    info.specialization_info(&fragment_info)
                } else {
                    info
                }
            })
            .collect();
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default();
        let topology = match desc.tessellation {
            Some(_) => vk::PrimitiveTopology::PATCH_LIST,
            None => vk::PrimitiveTopology::TRIANGLE_LIST,
        };
        let input_assembly = vk::PipelineInputAssemblyStateCreateInfo::default().topology(topology);
        let tessellation_state = vk::PipelineTessellationStateCreateInfo::default()
            .patch_control_points(desc.tessellation.map_or(0, |t| t.patch_control_points));
        let viewport = vk::PipelineViewportStateCreateInfo::default().viewport_count(1).scissor_count(1);
        let rasterization = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(vk::CullModeFlags::NONE)
            .front_face(desc.front_face)
            .line_width(1.0);
        let multisample =
            vk::PipelineMultisampleStateCreateInfo::default().rasterization_samples(vk::SampleCountFlags::TYPE_1);
        let depth_stencil = vk::PipelineDepthStencilStateCreateInfo::default()
            .depth_test_enable(desc.depth_format.is_some())
            .depth_write_enable(desc.depth_format.is_some())
            .depth_compare_op(vk::CompareOp::LESS);
        let blend_attachments: Vec<_> = desc
            .color_format
            .iter()
            .map(|_| vk::PipelineColorBlendAttachmentState::default().color_write_mask(vk::ColorComponentFlags::RGBA))
            .collect();
        let color_blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
        let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let color_formats: Vec<vk::Format> = desc.color_format.into_iter().collect();
        let mut rendering = vk::PipelineRenderingCreateInfo::default()
            .color_attachment_formats(&color_formats)
            .depth_attachment_format(desc.depth_format.unwrap_or(vk::Format::UNDEFINED));
        let mut create_info = vk::GraphicsPipelineCreateInfo::default()
            .stages(&stages)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&input_assembly)
            .viewport_state(&viewport)
            .rasterization_state(&rasterization)
            .multisample_state(&multisample)
            .depth_stencil_state(&depth_stencil)
            .color_blend_state(&color_blend)
            .dynamic_state(&dynamic)
            .layout(layout.raw)
            .push_next(&mut rendering);
        if desc.tessellation.is_some() {
            create_info = create_info.tessellation_state(&tessellation_state);
        }
        // SAFETY: all referenced state structs and modules are live locals;
        // the pipeline goes straight into `GraphicsPipeline`.
        let raw = unsafe { device.raw.create_graphics_pipelines(vk::PipelineCache::null(), &[create_info], None) }
            .map_err(pipeline_error("vkCreateGraphicsPipelines", desc.name))?[0];
        device.set_name(raw, desc.name);
        Ok(GraphicsPipeline { raw, name: desc.name.into(), device: device.clone() })
    }
}

impl Drop for GraphicsPipeline {
    fn drop(&mut self) {
        // SAFETY: no pending work uses the pipeline when its owner drops it.
        unsafe { self.device.raw.destroy_pipeline(self.raw, None) };
    }
}
