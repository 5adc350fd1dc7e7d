//! `bundlebake preview`: the baked scene rendered as a person sees it.
//!
//! A conventional perspective render on the same Vulkan device, of every
//! surface shaded as `albedo × E/π + emission`, E from its lightmap with
//! bilinear filtering, then exposure, the ACES filmic curve and sRGB. The
//! camera is the scene's first glTF perspective camera, or `--camera`, or
//! else a view along −Z that frames the scene's bounds. Meshes without a
//! lightmap have no baked irradiance to show: they are shaded with the mean
//! irradiance of all lightmaps, and the texel view paints them purple.
//!
//! Lightmaps are read as `bake` wrote them: `DIR/bake.json` names each
//! lightmap's node and file.

use std::path::Path;
use std::sync::Arc;

use ash::vk;
use glam::{Mat4, Vec2, Vec3, Vec4};

use crate::bake::tessellation::{draw_ranges, unpack_octahedral_normal, SceneIndices, Tessellator};
use crate::error::{BakeError, Result};
use crate::gpu::interface::{LightmapInfo, PreviewMaterial, PreviewPush, PreviewVertex};
use crate::gpu::{
    shaders, shared, Buffer, BufferDesc, DescriptorSet, DescriptorSetLayout, Device, DeviceSelection, GraphicsDesc,
    GraphicsPipeline, Image, ImageDesc, IndexedDraw, Instance, PipelineLayout, Submitter, TessellationStages,
};
use crate::output::write_atomically;
use crate::picture::png_bytes;
use crate::scene::tessellation::TessellationOverride;
use crate::scene::unwrap::{UnwrapSettings, CACHE_DIR};
use crate::scene::{Scene, Texture};

/// What the preview shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PreviewMode {
    /// albedo × E/π + emission.
    Shaded,
    /// E alone.
    Irradiance,
    /// A checkerboard of lightmap texels (density), texels that were filled
    /// instead of baked (inside geometry) in red, meshes without a lightmap
    /// in purple.
    Texels,
}

/// Where the camera is.
#[derive(Debug, Clone, Copy)]
pub struct CameraSpec {
    pub eye: Vec3,
    pub target: Vec3,
    /// Vertical field of view, degrees.
    pub fov_degrees: f32,
}

#[derive(Debug, Clone)]
pub struct PreviewSettings {
    pub width: u32,
    pub height: u32,
    pub exposure: f32,
    pub mode: PreviewMode,
    pub camera: Option<CameraSpec>,
    pub device: DeviceSelection,
    pub validate: bool,
}

impl Default for PreviewSettings {
    fn default() -> Self {
        PreviewSettings {
            width: 640,
            height: 480,
            exposure: 1.0,
            mode: PreviewMode::Shaded,
            camera: None,
            device: DeviceSelection::Auto,
            validate: false,
        }
    }
}

/// A rendered preview: RGBA8, row 0 at the top.
pub struct Preview {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
    pub validation_messages: u64,
}

/// Gives the scene what the bake in `dir` changed in it, as `bake.json`
/// records: the lightmap UVs it generated, if it did (the same unwraps,
/// from the bake's cache, or made again, identically, from the recorded
/// settings), and the tessellation it was told to use instead of the
/// file's.
pub fn apply_bake_changes(scene: &mut Scene, dir: &Path) -> Result<()> {
    let (report_path, report) = crate::output::read_bake_report(dir, "--lightmaps")?;
    let invalid = |what: &str, e: serde_json::Error| BakeError::InvalidSetting {
        setting: "--lightmaps",
        problem: format!("{}: {what}: {e}", report_path.display()),
    };
    let recorded = &report["generated_lightmap_uvs"]["settings"];
    if !recorded.is_null() {
        let settings: UnwrapSettings =
            serde_json::from_value(recorded.clone()).map_err(|e| invalid("generated_lightmap_uvs", e))?;
        crate::bake::generate_lightmap_uvs(scene, &settings, Some(&dir.join(CACHE_DIR)))?;
    }
    let recorded = &report["tessellation_override"];
    if !recorded.is_null() {
        let settings: TessellationOverride =
            serde_json::from_value(recorded.clone()).map_err(|e| invalid("tessellation_override", e))?;
        settings.apply(&mut scene.materials);
    }
    Ok(())
}

/// The lightmaps of a bake, as the preview needs them.
struct BakedLightmaps {
    /// Lightmap index per scene instance.
    of_instance: Vec<Option<u32>>,
    infos: Vec<LightmapInfo>,
    irradiance: Vec<[f32; 4]>,
}

fn load_lightmaps(scene: &Scene, dir: &Path) -> Result<BakedLightmaps> {
    let mut baked =
        BakedLightmaps { of_instance: vec![None; scene.instances.len()], infos: Vec::new(), irradiance: Vec::new() };
    for lightmap in crate::output::read_lightmaps(scene, dir, "--lightmaps")? {
        baked.of_instance[lightmap.instance] = Some(baked.infos.len() as u32);
        baked.infos.push(LightmapInfo {
            cache_offset: baked.irradiance.len() as u32,
            width: lightmap.width,
            height: lightmap.height,
            padding: 0,
        });
        baked.irradiance.extend(lightmap.rgba);
    }
    Ok(baked)
}

/// A right-handed view matrix looking from `eye` at `target`.
fn look_at(eye: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    let f = (target - eye).normalize();
    let s = f.cross(up).normalize();
    let u = s.cross(f);
    Mat4::from_cols(
        Vec4::new(s.x, u.x, -f.x, 0.0),
        Vec4::new(s.y, u.y, -f.y, 0.0),
        Vec4::new(s.z, u.z, -f.z, 0.0),
        Vec4::new(-s.dot(eye), -u.dot(eye), f.dot(eye), 1.0),
    )
}

/// A right-handed perspective projection to depth 0 (near) .. 1 (far).
fn perspective(fov_y: f32, aspect: f32, near: f32, far: f32) -> Mat4 {
    let h = 1.0 / (0.5 * fov_y).tan();
    let r = far / (near - far);
    Mat4::from_cols(
        Vec4::new(h / aspect, 0.0, 0.0, 0.0),
        Vec4::new(0.0, h, 0.0, 0.0),
        Vec4::new(0.0, 0.0, r, -1.0),
        Vec4::new(0.0, 0.0, r * near, 0.0),
    )
}

fn camera_matrix(scene: &Scene, settings: &PreviewSettings) -> (Mat4, Vec3) {
    let aspect = settings.width as f32 / settings.height as f32;
    let (lo, hi) = scene.bounds();
    let radius = ((hi - lo).length() * 0.5).max(1e-3);
    let (view, eye, fov, near) = match (settings.camera, scene.cameras.first()) {
        (Some(c), _) => (look_at(c.eye, c.target, Vec3::Y), c.eye, c.fov_degrees.to_radians(), radius * 1e-3),
        (None, Some(c)) => (c.world.inverse(), c.world.transform_point3(Vec3::ZERO), c.yfov, c.znear),
        (None, None) => {
            let fov = 45f32.to_radians();
            let eye = (lo + hi) * 0.5 + Vec3::Z * (radius / (fov * 0.5).tan());
            (look_at(eye, (lo + hi) * 0.5, Vec3::Y), eye, fov, radius * 1e-3)
        }
    };
    let far = (eye - (lo + hi) * 0.5).length() + radius * 2.0;
    // Vulkan's clip space has y down.
    let flip = Mat4::from_scale(Vec3::new(1.0, -1.0, 1.0));
    (flip * perspective(fov, aspect, near.max(1e-4), far) * view, eye)
}

/// The preview's textures, as 16-byte texels, stay within this: one storage
/// binding (128 MiB on lavapipe) holds them all. Sponza's 70 textures
/// would take 4.5 GiB at full size.
const TEXTURE_BUDGET_BYTES: usize = 96 << 20;

/// The power of two every texture's sides are divided by so that the
/// scene's base colour and emissive textures fit [`TEXTURE_BUDGET_BYTES`].
fn texture_reduction(scene: &Scene) -> u32 {
    let sides: Vec<(u32, u32)> = scene
        .materials
        .iter()
        .flat_map(|m| [m.base_color_texture.as_ref(), m.emissive_texture.as_ref()])
        .flatten()
        .map(|t| (t.width, t.height))
        .collect();
    let bytes = |factor: u32| -> usize {
        sides.iter().map(|&(w, h)| (w.div_ceil(factor) * h.div_ceil(factor)) as usize * 16).sum()
    };
    let mut factor = 1;
    while bytes(factor) > TEXTURE_BUDGET_BYTES && factor < 1 << 12 {
        factor *= 2;
    }
    factor
}

/// The mean of a metallicRoughness texture's blue (metalness) channel.
fn mean_metalness(texture: &Texture) -> f32 {
    texture.texels.iter().map(|t| t.z).sum::<f32>() / texture.texels.len().max(1) as f32
}

/// Appends `texture` to `out`, each block of `factor` × `factor` texels
/// averaged into one; returns its new size.
fn reduced(texture: &Texture, factor: u32, out: &mut Vec<[f32; 4]>) -> (u32, u32) {
    let (width, height) = (texture.width.div_ceil(factor), texture.height.div_ceil(factor));
    for y in 0..height {
        for x in 0..width {
            let (mut sum, mut n) = (Vec4::ZERO, 0.0);
            for sy in y * factor..((y + 1) * factor).min(texture.height) {
                for sx in x * factor..((x + 1) * factor).min(texture.width) {
                    sum += texture.texels[(sy * texture.width + sx) as usize];
                    n += 1.0;
                }
            }
            out.push((sum / n).to_array());
        }
    }
    (width, height)
}

/// Renders the preview of `scene` lit by the bake in `lightmap_dir`.
pub fn render_preview(scene: &Scene, lightmap_dir: &Path, settings: &PreviewSettings) -> Result<Preview> {
    if settings.width == 0 || settings.height == 0 || settings.width > 8192 || settings.height > 8192 {
        return Err(BakeError::InvalidSetting {
            setting: "--size",
            problem: "each side must be 1 to 8192 pixels".into(),
        });
    }
    let baked = load_lightmaps(scene, lightmap_dir)?;
    let mut textures: Vec<[f32; 4]> = Vec::new();
    let reduction = texture_reduction(scene);
    let mut upload = |texture: Option<&Texture>| match texture {
        Some(t) => {
            let offset = textures.len() as u32;
            let (width, height) = reduced(t, reduction, &mut textures);
            (offset, width, height)
        }
        None => (shared::PREVIEW_NO_TEXTURE, 0, 0),
    };
    let materials: Vec<PreviewMaterial> = scene
        .materials
        .iter()
        .map(|m| {
            let (texture_offset, texture_width, texture_height) = upload(m.base_color_texture.as_ref());
            let (emissive_texture_offset, emissive_texture_width, emissive_texture_height) =
                upload(m.emissive_texture.as_ref());
            PreviewMaterial {
                base_color: m.base_color_factor.to_array(),
                emissive_two_sided: m.emissive.extend(if m.double_sided { 1.0 } else { 0.0 }).to_array(),
                texture_offset,
                texture_width,
                texture_height,
                // The preview does not sample the metallicRoughness
                // texture: its mean metalness stands for it (the bake's
                // albedo samples it per texel).
                metallic: m.metallic_factor * m.metallic_roughness_texture.as_ref().map_or(1.0, mean_metalness),
                emissive_texture_offset,
                emissive_texture_width,
                emissive_texture_height,
                alpha_cutoff: m.alpha_cutoff.unwrap_or(0.0),
            }
        })
        .collect();
    // Tessellated as the bake tessellated them: the same levels and
    // surface from the same include, and the same packed normals.
    let tessellator = Tessellator::new(scene);
    let mut vertices = Vec::new();
    for (i, instance) in scene.instances.iter().enumerate() {
        let mut material_of = vec![0u32; instance.positions.len()];
        let mut tessellation_of = vec![shared::NO_TESSELLATION; instance.positions.len()];
        for (t, tri) in instance.triangles.iter().enumerate() {
            let tessellation = tessellator.triangle_params(i, t);
            for &v in tri {
                material_of[v as usize] = instance.triangle_materials[t];
                tessellation_of[v as usize] = tessellation;
            }
        }
        for v in 0..instance.positions.len() {
            let material = &scene.materials[material_of[v] as usize];
            // One UV set per vertex: the base colour's, else the emissive
            // texture's, with its texture transform (affine: applied per
            // vertex, it interpolates exactly).
            let texture = material.base_color_texture.as_ref().or(material.emissive_texture.as_ref());
            let set = texture.map_or(0, |t| t.tex_coord as usize);
            let uv = instance.texcoords.get(set).map_or(Vec2::ZERO, |s| s[v]);
            let material_uv = texture.map_or(uv, |t| t.uv_transform.transform_point2(uv));
            let tessellation = tessellation_of[v];
            let normal = match tessellation {
                shared::NO_TESSELLATION => instance.normals[v],
                _ => unpack_octahedral_normal(tessellator.packed_normal(i, v)),
            };
            vertices.push(PreviewVertex {
                position: instance.positions[v].to_array(),
                material: material_of[v],
                normal: normal.to_array(),
                lightmap: baked.of_instance[i].unwrap_or(shared::PREVIEW_NO_LIGHTMAP),
                material_uv: material_uv.to_array(),
                lightmap_uv: instance.lightmap_uv.as_ref().map_or(Vec2::ZERO, |uv| uv[v]).to_array(),
                color: instance.colors.get(v).copied().unwrap_or(Vec4::ONE).to_array(),
                displacement_uv: tessellator.displacement_uv(i, v).to_array(),
                tessellation,
                padding: 0,
            });
        }
    }
    let indices = tessellator.scene_indices(scene);
    let geometry = PreviewGeometry { vertices, indices, tessellator };
    let fallback = if baked.irradiance.is_empty() {
        0.0
    } else {
        baked.irradiance.iter().map(|e| (e[0] + e[1] + e[2]) / 3.0).sum::<f32>() / baked.irradiance.len() as f32
    };
    let (view_projection, eye) = camera_matrix(scene, settings);
    let push = PreviewPush {
        view_projection: view_projection.to_cols_array(),
        eye: eye.extend(1.0).to_array(),
        exposure: settings.exposure,
        mode: match settings.mode {
            PreviewMode::Shaded => shared::PREVIEW_MODE_SHADED,
            PreviewMode::Irradiance => shared::PREVIEW_MODE_IRRADIANCE,
            PreviewMode::Texels => shared::PREVIEW_MODE_TEXELS,
        },
        fallback_irradiance: fallback,
        padding: 0,
    };

    let instance = Instance::new(settings.validate)?;
    let device = Device::new(instance.clone(), &settings.device)?;
    let rgba = draw(&device, &geometry, &materials, &textures, &baked, &push, settings)?;
    device.wait_idle()?;
    Ok(Preview {
        width: settings.width,
        height: settings.height,
        rgba,
        validation_messages: instance.validation_log().count(),
    })
}

/// What the preview draws: the vertices, and the bake's index buffer
/// ([`SceneIndices`]).
struct PreviewGeometry {
    vertices: Vec<PreviewVertex>,
    indices: SceneIndices,
    tessellator: Tessellator,
}

fn draw(
    device: &Arc<Device>,
    geometry: &PreviewGeometry,
    materials: &[PreviewMaterial],
    textures: &[[f32; 4]],
    baked: &BakedLightmaps,
    push: &PreviewPush,
    settings: &PreviewSettings,
) -> Result<Vec<u8>> {
    let mut submitter = Submitter::new(device, "preview")?;
    let mut storage = |name: &str, bytes: &[u8], extra: ash::vk::BufferUsageFlags| -> Result<Buffer> {
        let mut desc = BufferDesc::storage(name, bytes.len().max(16) as u64);
        desc.usage |= extra;
        let buffer = Buffer::new(device, desc)?;
        submitter.upload(&buffer, bytes)?;
        Ok(buffer)
    };
    let none = vk::BufferUsageFlags::empty();
    let vertex_buffer = storage("preview vertices", bytemuck::cast_slice(&geometry.vertices), none)?;
    let index_buffer = storage(
        "preview indices",
        bytemuck::cast_slice(&geometry.indices.indices),
        vk::BufferUsageFlags::INDEX_BUFFER,
    )?;
    let tessellation_buffer =
        storage("preview tessellation params", bytemuck::cast_slice(&geometry.tessellator.params), none)?;
    let displacement_buffer =
        storage("preview displacement texels", bytemuck::cast_slice(&geometry.tessellator.displacement.texels), none)?;
    let material_buffer = storage("preview materials", bytemuck::cast_slice(materials), none)?;
    let texture_buffer = storage("preview textures", bytemuck::cast_slice(textures), none)?;
    let info_buffer = storage("preview lightmap infos", bytemuck::cast_slice(&baked.infos), none)?;
    let irradiance_buffer = storage("preview irradiance", bytemuck::cast_slice(&baked.irradiance), none)?;

    let bindings = [
        (shared::PREVIEW_BINDING_VERTICES, &vertex_buffer),
        (shared::PREVIEW_BINDING_MATERIALS, &material_buffer),
        (shared::PREVIEW_BINDING_TEXTURES, &texture_buffer),
        (shared::PREVIEW_BINDING_LIGHTMAPS, &info_buffer),
        (shared::PREVIEW_BINDING_IRRADIANCE, &irradiance_buffer),
        (shared::PREVIEW_BINDING_TESSELLATION, &tessellation_buffer),
        (shared::PREVIEW_BINDING_DISPLACEMENT, &displacement_buffer),
    ];
    let set_layout =
        DescriptorSetLayout::storage_buffers(device, "preview bindings", &bindings.map(|(binding, _)| binding))?;
    let set = DescriptorSet::new(device, "preview bindings", &set_layout)?;
    set.write_buffers(&bindings);
    let layout = PipelineLayout::new(device, "preview pipeline layout", &set_layout, shared::PREVIEW_PUSH_BYTES)?;
    let color_format = vk::Format::R8G8B8A8_UNORM;
    let depth_format = vk::Format::D32_SFLOAT;
    // Flipping y in clip space matches Vulkan's y-down framebuffer, so
    // glTF's counter-clockwise fronts stay counter-clockwise there.
    let desc = GraphicsDesc {
        name: "preview",
        vertex: shaders::PREVIEW_VERT,
        tessellation: None,
        fragment: shaders::PREVIEW_FRAG,
        fragment_constants: &[],
        color_format: Some(color_format),
        depth_format: Some(depth_format),
        front_face: vk::FrontFace::COUNTER_CLOCKWISE,
    };
    let pipeline = GraphicsPipeline::new(device, &layout, &desc)?;
    let tessellated_pipeline = (!geometry.indices.tessellated_draws.is_empty())
        .then(|| {
            let tessellated = GraphicsDesc {
                name: "preview tessellated",
                vertex: shaders::PREVIEW_PATCH_VERT,
                tessellation: Some(TessellationStages {
                    control: shaders::PREVIEW_TESC,
                    evaluation: shaders::PREVIEW_TESE,
                    patch_control_points: shared::PATCH_CONTROL_POINTS,
                }),
                ..desc
            };
            GraphicsPipeline::new(device, &layout, &tessellated)
        })
        .transpose()?;
    let indices = &geometry.indices;
    let ranges =
        draw_ranges(indices.tessellated_start, &indices.tessellated_draws, &pipeline, tessellated_pipeline.as_ref());
    let (width, height) = (settings.width, settings.height);
    let color = Image::gpu_only(
        device,
        ImageDesc {
            name: "preview colour".into(),
            format: color_format,
            width,
            height,
            usage: vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
            aspect: vk::ImageAspectFlags::COLOR,
        },
    )?;
    let depth = Image::gpu_only(
        device,
        ImageDesc {
            name: "preview depth".into(),
            format: depth_format,
            width,
            height,
            usage: vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
            aspect: vk::ImageAspectFlags::DEPTH,
        },
    )?;
    let readback =
        Buffer::new(device, BufferDesc::readback("preview readback", u64::from(width) * u64::from(height) * 4))?;
    submitter.submit("render preview", |recorder| {
        recorder.transition(&color, vk::ImageLayout::UNDEFINED, vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL);
        recorder.transition(&depth, vk::ImageLayout::UNDEFINED, vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL);
        let draw = IndexedDraw {
            layout: &layout,
            set: &set,
            push_constants: bytemuck::bytes_of(push),
            indices: &index_buffer,
            ranges: &ranges,
        };
        recorder.draw_to(&color, &depth, [0.0, 0.0, 0.0, 1.0], &draw);
        recorder.transition(&color, vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL, vk::ImageLayout::TRANSFER_SRC_OPTIMAL);
        recorder.copy_image_to_buffer(&color, &readback);
        Ok(())
    })?;
    Ok(readback.read()?.to_vec())
}

/// Writes the preview as a PNG, atomically.
pub fn write_png(path: &Path, preview: &Preview) -> Result<()> {
    write_atomically(path, &png_bytes(preview.width, preview.height, &preview.rgba)?)
}
