//! The resources of the bundle raster: what every bundle pass rasterizes
//! (the bundle geometry with its lightmap infos and radiance cache), where
//! it goes (the list heads, the fragment pool and its counter), what
//! escaped rays see (the sky radiance per direction), the point lights the
//! gathers read (as texels: one fetch per vec4, where lavapipe reads a
//! storage buffer a word at a time), and the raster pipelines themselves:
//! one for base meshes, and one with the tessellation stages
//! (`glsl/tessellation.glsl`) for the triangles of tessellated materials,
//! which read the tessellation params and displacement texels, and the
//! alpha tests of cut-out materials (`glsl/cut_outs.glsl`). Light passes
//! have a raster of their own, which keeps one occluder depth per pixel
//! and appends no nodes (`glsl/bundle_fragment.glsl`).
//!
//! lavapipe runs both sides of a branch (`crate::bake::texel_gather`), so
//! a fragment stage that may read the transfer atlas pays for its taps in
//! every fragment. The device's index buffer therefore holds the base
//! meshes' triangles without a glossy lobe first, drawn with a fragment
//! stage specialized without the atlas, then the glossy ones with it (the
//! host's `TexelData::indices` keeps the scene's order). The lists do not
//! depend on the order fragments arrive in, so the lightmaps are the same.
//!
//! The fragment pool is exactly the size the user chose and is reached by
//! its device address, so it may exceed the largest storage binding. The
//! raster writes it that way; the gathers read its nodes as texels, which
//! lavapipe fetches with vector gathers where it reads by address lane by
//! lane (`glsl/lists.glsl`), wherever the device's texel buffers hold the
//! whole pool, and by address where they cannot. Each pass's fragment
//! count is copied to a host-visible log slot so that the tile queue can
//! see overflow.

use std::sync::Arc;

use crate::bake::glossy::GLOSSY_WARM_UP;
use crate::bake::memory::{BufferUse, MemoryEntry, MIB};
use crate::bake::screen::BundleScreen;
use crate::bake::settings::BakeSettings;
use crate::bake::stats::{FragmentAppend, FragmentReads};
use crate::bake::tessellation::{draw_ranges, IndexRange};
use crate::bake::texels::TexelData;
use crate::bake::tile_queue::PassFragments;
use crate::error::{BakeError, Result};
use crate::gpu::interface::{BundlePush, LightParams};
use crate::gpu::{
    shaders, shared, Buffer, CommandRecorder, DescriptorSet, Device, DrawRange, GraphicsDesc, GraphicsPipeline,
    IndexedDraw, PipelineLayout, Submitter, TessellationStages, TexelView,
};

/// The bundle raster's buffers.
#[derive(Debug, Clone)]
pub struct BundleMemory {
    pub pool: MemoryEntry,
    pub heads: MemoryEntry,
    pub fragment_counter: MemoryEntry,
    pub vertices: MemoryEntry,
    pub indices: MemoryEntry,
    pub lightmap_infos: MemoryEntry,
    pub radiance_cache: MemoryEntry,
    pub lights: MemoryEntry,
    pub sky_radiance: MemoryEntry,
    pub tessellation: MemoryEntry,
    pub displacement: MemoryEntry,
    pub cut_outs: MemoryEntry,
    pub cut_out_texels: MemoryEntry,
    pub fragment_counts: MemoryEntry,
}

impl BundleMemory {
    /// The buffers of bundle passes on `screen`, with room for
    /// `point_lights` cubes in the lights buffer and, where
    /// `fine_light_passes`, list heads for a tile of the light bundles'
    /// finer screen.
    pub fn new(
        texels: &TexelData,
        point_lights: usize,
        fine_light_passes: bool,
        screen: &BundleScreen,
        settings: &BakeSettings,
    ) -> Self {
        let side = u64::from(screen.heads_side(fine_light_passes));
        let storage = |name, category, bytes| MemoryEntry::new(name, category, bytes, BufferUse::Storage);
        BundleMemory {
            pool: MemoryEntry::new(
                "fragment pool",
                "fragment pool",
                settings.fragment_pool_mib * MIB,
                BufferUse::Addressed,
            ),
            // A tile of side × side rays and its apron.
            heads: storage("list heads", "fragment pool", (side + 2) * (side + 2) * 4),
            // Every fragment (the nodes reserved), and the apron's.
            fragment_counter: storage("fragment counter", "fragment pool", 8),
            vertices: storage(
                "bundle vertices",
                "geometry",
                texels.vertices.len() as u64 * u64::from(shared::BUNDLE_VERTEX_BYTES),
            ),
            indices: MemoryEntry::new(
                "bundle indices",
                "geometry",
                texels.indices.len() as u64 * 4,
                BufferUse::Indices,
            ),
            lightmap_infos: storage(
                "lightmap infos",
                "lightmaps",
                texels.lightmaps.len() as u64 * u64::from(shared::LIGHTMAP_INFO_BYTES),
            ),
            radiance_cache: MemoryEntry::new(
                "radiance cache",
                "lightmaps",
                u64::from(texels.cache_len) * u64::from(shared::RADIANCE_ENTRY_BYTES),
                BufferUse::StorageTexels,
            ),
            // At least one light's texels, so that the view is never empty.
            lights: MemoryEntry::new(
                "point lights",
                "lights",
                point_lights.max(1) as u64 * u64::from(shared::LIGHT_BYTES),
                BufferUse::StorageTexels,
            ),
            // A pass with the transfer atlas traces its warm-up directions
            // too.
            sky_radiance: storage(
                "sky radiance per direction",
                "lights",
                (u64::from(settings.directions) + GLOSSY_WARM_UP as u64) * 2 * 16,
            ),
            tessellation: storage(
                "tessellation params",
                "tessellation",
                texels.tessellator.params.len() as u64 * u64::from(shared::TESSELLATION_PARAMS_BYTES),
            ),
            displacement: storage(
                "displacement texels",
                "tessellation",
                texels.tessellator.displacement.texels.len() as u64 * 4,
            ),
            cut_outs: storage(
                "cut-out params",
                "cut-outs",
                texels.cut_outs.params.len() as u64 * u64::from(shared::CUT_OUT_PARAMS_BYTES),
            ),
            cut_out_texels: storage("cut-out texels", "cut-outs", texels.cut_outs.texels.len() as u64 * 4),
            fragment_counts: MemoryEntry::new(
                "fragment counts per pass",
                "readback",
                u64::from(settings.directions_per_submit) * 8,
                BufferUse::Readback,
            ),
        }
    }

    /// The device-local entries.
    pub fn entries(&self) -> Vec<MemoryEntry> {
        [
            &self.pool,
            &self.heads,
            &self.fragment_counter,
            &self.vertices,
            &self.indices,
            &self.lightmap_infos,
            &self.radiance_cache,
            &self.lights,
            &self.sky_radiance,
            &self.tessellation,
            &self.displacement,
            &self.cut_outs,
            &self.cut_out_texels,
        ]
        .into_iter()
        .cloned()
        .collect()
    }

    /// Nodes the pool holds.
    pub fn node_capacity(&self) -> u64 {
        self.pool.bytes / u64::from(shared::FRAGMENT_NODE_BYTES)
    }
}

/// The bundle raster: its pipeline and buffers.
pub struct BundleResources {
    fragment_append: FragmentAppend,
    fragment_reads: FragmentReads,
    /// The base meshes' triangles without a glossy lobe (all of them where
    /// there is no `glossy_raster`).
    raster: GraphicsPipeline,
    /// The base meshes' glossy triangles, from `glossy_indices_start`.
    glossy_raster: Option<GraphicsPipeline>,
    /// Only when some material tessellates.
    tessellated_raster: Option<GraphicsPipeline>,
    /// The light passes' raster, which keeps one occluder depth per pixel
    /// and no lists (base meshes, then tessellated ones); only when the
    /// bake has light passes.
    occluder_raster: Option<GraphicsPipeline>,
    tessellated_occluder_raster: Option<GraphicsPipeline>,
    /// `pool` as texels of one node each, the gathers' view of it where
    /// `fragment_reads` is `Texels`; otherwise a view of its start that
    /// stays bound but unread.
    node_texels: TexelView,
    pool: Buffer,
    heads: Buffer,
    fragment_counter: Buffer,
    fragment_counts: Buffer,
    vertices: Buffer,
    indices: Buffer,
    lightmap_infos: Buffer,
    /// `radiance_cache` as vec4 texels, the raster's view of it.
    radiance_cache_texels: TexelView,
    radiance_cache: Buffer,
    /// The point lights as vec4 texels, the gathers' view of them.
    light_texels: TexelView,
    /// The point lights, read only through `light_texels`; room for those
    /// a bake adds after its direct light.
    lights: Buffer,
    sky_radiance: Buffer,
    tessellation: Buffer,
    displacement: Buffer,
    cut_outs: Buffer,
    cut_out_texels: Buffer,
    glossy_indices_start: usize,
    tessellated_indices_start: usize,
    tessellated_draws: Vec<IndexRange>,
}

/// The scene's indices with the base meshes' triangles whose provoking
/// (first) vertex is glossy moved after the others, in order; and where
/// they start.
fn matte_then_glossy(texels: &TexelData) -> (Vec<u32>, usize) {
    let (base, tessellated) = texels.indices.split_at(texels.tessellated_indices_start);
    let glossy = |t: &&[u32]| texels.vertices[t[0] as usize].flags & shared::VERTEX_FLAG_GLOSSY != 0;
    let (glossy, matte): (Vec<&[u32]>, Vec<&[u32]>) = base.chunks_exact(3).partition(glossy);
    let glossy_start = matte.len() * 3;
    let indices = matte.into_iter().chain(glossy).flatten().chain(tessellated).copied().collect();
    (indices, glossy_start)
}

impl BundleResources {
    /// Refuses what the device cannot rasterize, allocates the buffers of
    /// `memory`, uploads the geometry and lights, and builds the raster,
    /// appending one atomic per subgroup if `subgroup_append` asks and the
    /// device can, and with a view of the pool's nodes as texels for the
    /// gathers if `node_texels` asks and the device can hold them; with the
    /// occluder raster of light passes where `light_passes`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        device: &Arc<Device>,
        submitter: &mut Submitter,
        layout: &PipelineLayout,
        memory: &BundleMemory,
        texels: &TexelData,
        lights: &[LightParams],
        virtual_resolution: u32,
        subgroup_append: bool,
        node_texels: bool,
        light_passes: bool,
    ) -> Result<Self> {
        check_limits(device, memory, virtual_resolution)?;
        let with_data = |submitter: &mut Submitter, entry: &MemoryEntry, bytes: &[u8]| -> Result<Buffer> {
            let buffer = Buffer::new(device, entry.buffer_desc())?;
            submitter.upload(&buffer, bytes)?;
            Ok(buffer)
        };
        let vertices = with_data(submitter, &memory.vertices, bytemuck::cast_slice(&texels.vertices))?;
        let (raster_indices, glossy_indices_start) = matte_then_glossy(texels);
        let indices = with_data(submitter, &memory.indices, bytemuck::cast_slice(&raster_indices))?;
        let lightmap_infos =
            with_data(submitter, &memory.lightmap_infos, bytemuck::cast_slice(&texels.lightmap_infos()))?;
        let lights = with_data(submitter, &memory.lights, bytemuck::cast_slice(lights))?;
        let tessellation =
            with_data(submitter, &memory.tessellation, bytemuck::cast_slice(&texels.tessellator.params))?;
        let displacement =
            with_data(submitter, &memory.displacement, bytemuck::cast_slice(&texels.tessellator.displacement.texels))?;
        let cut_outs = with_data(submitter, &memory.cut_outs, bytemuck::cast_slice(&texels.cut_outs.params))?;
        let cut_out_texels =
            with_data(submitter, &memory.cut_out_texels, bytemuck::cast_slice(&texels.cut_outs.texels))?;
        let radiance_cache = Buffer::new(device, memory.radiance_cache.buffer_desc())?;
        let (fragment_append, fragment_stage) = if subgroup_append && device.info.fragment_subgroup_ballot {
            (FragmentAppend::PerSubgroup, shaders::BUNDLE_SUBGROUP_APPEND_FRAG)
        } else {
            (FragmentAppend::PerFragment, shaders::BUNDLE_FRAG)
        };
        // The fragment stage keeps the alpha test and the transfer atlas
        // only where the bake's surfaces need them.
        let surfaces = if texels.cut_outs.params.is_empty() { 0 } else { shared::SURFACES_CUT_OUTS }
            | if texels.glossy_lobes.is_some() { shared::SURFACES_GLOSSY } else { 0 };
        let fragment_constants = [(shared::SPECIALIZATION_BUNDLE_SURFACES, surfaces)];
        let matte_constants = [(shared::SPECIALIZATION_BUNDLE_SURFACES, surfaces & !shared::SURFACES_GLOSSY)];
        let glossy_split = surfaces & shared::SURFACES_GLOSSY != 0
            && (1..texels.tessellated_indices_start).contains(&glossy_indices_start);
        let desc = GraphicsDesc {
            fragment_constants: if glossy_split { &matte_constants } else { &fragment_constants },
            ..GraphicsDesc::attachmentless("trace bundle", shaders::BUNDLE_VERT, fragment_stage)
        };
        let glossy_desc = GraphicsDesc {
            fragment_constants: &fragment_constants,
            ..GraphicsDesc::attachmentless("trace glossy bundle", shaders::BUNDLE_VERT, fragment_stage)
        };
        let tessellated_desc = GraphicsDesc {
            vertex: shaders::BUNDLE_PATCH_VERT,
            tessellation: Some(TessellationStages {
                control: shaders::BUNDLE_TESC,
                evaluation: shaders::BUNDLE_TESE,
                patch_control_points: shared::PATCH_CONTROL_POINTS,
            }),
            fragment_constants: &fragment_constants,
            ..GraphicsDesc::attachmentless("trace tessellated bundle", shaders::BUNDLE_PATCH_VERT, fragment_stage)
        };
        // Light passes read no radiance, so no atlas; holes still let light through.
        let occluder_constants = [(
            shared::SPECIALIZATION_BUNDLE_SURFACES,
            surfaces & shared::SURFACES_CUT_OUTS | shared::SURFACES_OCCLUDERS_ONLY,
        )];
        let occluder_desc = GraphicsDesc {
            fragment_constants: &occluder_constants,
            ..GraphicsDesc::attachmentless("trace light bundle", shaders::BUNDLE_VERT, shaders::BUNDLE_FRAG)
        };
        let tessellated_occluder_desc = GraphicsDesc {
            fragment_constants: &occluder_constants,
            fragment: shaders::BUNDLE_FRAG,
            name: "trace tessellated light bundle",
            ..tessellated_desc
        };
        let tessellates = !texels.tessellated_draws.is_empty();
        let pool = Buffer::new(device, memory.pool.buffer_desc())?;
        let texel_limit = u64::from(device.info.max_texel_buffer_elements);
        let nodes = memory.node_capacity();
        let fragment_reads = if node_texels && device.info.uint3_texel_buffers && nodes <= texel_limit {
            FragmentReads::Texels
        } else {
            FragmentReads::Address
        };
        let node_texels = match fragment_reads {
            FragmentReads::Texels => TexelView::uvec3s_prefix(device, &pool, nodes)?,
            FragmentReads::Address => TexelView::uints_prefix(device, &pool, texel_limit)?,
        };
        Ok(BundleResources {
            fragment_append,
            fragment_reads,
            node_texels,
            raster: GraphicsPipeline::new(device, layout, &desc)?,
            glossy_raster: glossy_split.then(|| GraphicsPipeline::new(device, layout, &glossy_desc)).transpose()?,
            tessellated_raster: tessellates
                .then(|| GraphicsPipeline::new(device, layout, &tessellated_desc))
                .transpose()?,
            occluder_raster: light_passes.then(|| GraphicsPipeline::new(device, layout, &occluder_desc)).transpose()?,
            tessellated_occluder_raster: (light_passes && tessellates)
                .then(|| GraphicsPipeline::new(device, layout, &tessellated_occluder_desc))
                .transpose()?,
            pool,
            heads: Buffer::new(device, memory.heads.buffer_desc())?,
            fragment_counter: Buffer::new(device, memory.fragment_counter.buffer_desc())?,
            fragment_counts: Buffer::new(device, memory.fragment_counts.buffer_desc())?,
            vertices,
            indices,
            lightmap_infos,
            radiance_cache_texels: TexelView::vec4s(device, &radiance_cache)?,
            radiance_cache,
            light_texels: TexelView::vec4s(device, &lights)?,
            lights,
            sky_radiance: Buffer::new(device, memory.sky_radiance.buffer_desc())?,
            tessellation,
            displacement,
            cut_outs,
            cut_out_texels,
            glossy_indices_start,
            tessellated_indices_start: texels.tessellated_indices_start,
            tessellated_draws: texels.tessellated_draws.clone(),
        })
    }

    /// What the shaders bind of these resources.
    pub fn bindings(&self) -> Vec<(u32, &Buffer)> {
        vec![
            (shared::BINDING_VERTICES, &self.vertices),
            (shared::BINDING_LIGHTMAPS, &self.lightmap_infos),
            (shared::BINDING_HEADS, &self.heads),
            (shared::BINDING_FRAGMENT_COUNTER, &self.fragment_counter),
            (shared::BINDING_SKY_RADIANCE, &self.sky_radiance),
            (shared::BINDING_TESSELLATION, &self.tessellation),
            (shared::BINDING_DISPLACEMENT, &self.displacement),
            (shared::BINDING_CUT_OUTS, &self.cut_outs),
            (shared::BINDING_CUT_OUT_TEXELS, &self.cut_out_texels),
        ]
    }

    /// The texel views the raster and the gathers' lists bind, by binding
    /// number.
    pub fn texel_views(&self) -> Vec<(u32, &TexelView)> {
        vec![
            (shared::BINDING_RADIANCE_CACHE, &self.radiance_cache_texels),
            (shared::BINDING_FRAGMENT_NODES, &self.node_texels),
            (shared::BINDING_LIGHTS, &self.light_texels),
        ]
    }

    /// Writes `lights`, the bake's point lights so far, over the lights
    /// buffer (which has room for them: the memory plan's).
    pub fn upload_lights(&self, submitter: &mut Submitter, lights: &[LightParams]) -> Result<()> {
        let bytes: &[u8] = bytemuck::cast_slice(lights);
        if bytes.len() as u64 > self.lights.size() {
            return Err(BakeError::Gpu {
                resource: "point lights".into(),
                problem: format!("{} lights do not fit the buffer planned for them", lights.len()),
            });
        }
        submitter.upload(&self.lights, bytes)
    }

    pub fn fragment_append(&self) -> FragmentAppend {
        self.fragment_append
    }

    pub fn fragment_reads(&self) -> FragmentReads {
        self.fragment_reads
    }

    /// The specialization constant of every pipeline that walks the lists
    /// (`glsl/lists.glsl`): how it reads the nodes.
    pub fn node_reads_constant(&self) -> (u32, u32) {
        (shared::SPECIALIZATION_FRAGMENT_NODES, u32::from(self.fragment_reads == FragmentReads::Texels))
    }

    pub fn pool_address(&self) -> [u32; 2] {
        let address = self.pool.device_address();
        [address as u32, (address >> 32) as u32]
    }

    /// The outgoing radiance the next passes rasterize.
    pub fn upload_cache(&self, submitter: &mut Submitter, cache: &[[f32; 4]]) -> Result<()> {
        submitter.upload(&self.radiance_cache, bytemuck::cast_slice(cache))
    }

    /// What escaped rays see, along +d and −d of each direction.
    pub fn upload_sky(&self, submitter: &mut Submitter, sky: &[[f32; 4]]) -> Result<()> {
        submitter.upload(&self.sky_radiance, bytemuck::cast_slice(sky))
    }

    /// Records clearing the lists of the tile `push` names (only its own
    /// heads: a small tile clears little).
    pub fn record_clear_lists(&self, recorder: &mut CommandRecorder<'_>, push: &BundlePush) {
        let (_, extent) = push.raster_rect();
        let heads = u64::from(extent[0]) * u64::from(extent[1]);
        recorder.fill_words(&self.heads, heads, shared::LIST_END);
        recorder.fill(&self.fragment_counter, 0);
        recorder.barrier();
    }

    /// Records "trace a bundle": the whole scene rasterized into the lists
    /// of the tile that `push` names.
    pub fn record_raster(
        &self,
        recorder: &mut CommandRecorder<'_>,
        layout: &PipelineLayout,
        set: &DescriptorSet,
        push: &BundlePush,
    ) {
        let light_pass = push.mode & shared::MODE_MASK != shared::MODE_SAMPLE;
        let ranges = match &self.occluder_raster {
            Some(occluders) if light_pass => draw_ranges(
                self.tessellated_indices_start,
                &self.tessellated_draws,
                occluders,
                self.tessellated_occluder_raster.as_ref(),
            ),
            _ => {
                debug_assert!(!light_pass, "a light pass in a bake built without light passes");
                self.list_ranges()
            }
        };
        let draw = IndexedDraw {
            layout,
            set,
            push_constants: bytemuck::bytes_of(push),
            indices: &self.indices,
            ranges: &ranges,
        };
        let (origin, extent) = push.raster_rect();
        recorder.draw_attachmentless(&draw, push.virtual_resolution, origin, extent);
    }

    /// What a direction pass draws with which pipeline: the matte base
    /// meshes, the glossy ones with the atlas, the tessellated ones.
    fn list_ranges(&self) -> Vec<DrawRange<'_>> {
        let mut ranges = draw_ranges(
            self.tessellated_indices_start,
            &self.tessellated_draws,
            &self.raster,
            self.tessellated_raster.as_ref(),
        );
        if let Some(pipeline) = &self.glossy_raster {
            let (start, end) = (self.glossy_indices_start as u32, self.tessellated_indices_start as u32);
            ranges[0].index_count = start;
            ranges.insert(1, DrawRange { pipeline, first_index: start, index_count: end - start });
        }
        ranges
    }

    /// Copies the fragment counts of the pass just rasterized to log `slot`.
    pub fn record_count(&self, recorder: &mut CommandRecorder<'_>, slot: usize) {
        recorder.copy(&self.fragment_counter, 0, &self.fragment_counts, slot as u64 * 8, 8);
    }

    /// The fragment counts of the first `passes` log slots.
    pub fn fragment_counts(&self, passes: usize) -> Result<Vec<PassFragments>> {
        let counts: &[u32] = bytemuck::cast_slice(&self.fragment_counts.read()?[..passes * 8]);
        Ok(counts.chunks_exact(2).map(|c| PassFragments { all: u64::from(c[0]), apron: u64::from(c[1]) }).collect())
    }
}

/// Refuses a bundle screen or pool the device cannot serve.
fn check_limits(device: &Device, memory: &BundleMemory, virtual_resolution: u32) -> Result<()> {
    let info = &device.info;
    let max_screen = info.max_screen();
    if memory.heads.bytes > info.max_storage_buffer_range {
        return Err(BakeError::InvalidSetting {
            setting: "--bundle-resolution",
            problem: format!("the list heads exceed the largest storage buffer {} binds", info.name),
        });
    }
    if virtual_resolution > max_screen {
        return Err(BakeError::InvalidSetting {
            setting: "--bundle-resolution/--ray-spacing/--rays-per-texel",
            problem: format!(
                "a bundle of {virtual_resolution}² rays (tiles included) is more than {} can rasterize ({max_screen}); ask for fewer rays",
                info.name
            ),
        });
    }
    if memory.node_capacity() >= 1 << 31 {
        return Err(BakeError::InvalidSetting {
            setting: "--fragment-pool-mib",
            problem: format!(
                "node indices are 31-bit: at most {} MiB",
                ((1u64 << 31) - 1) * u64::from(shared::FRAGMENT_NODE_BYTES) / MIB
            ),
        });
    }
    Ok(())
}
