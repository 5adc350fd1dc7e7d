//! Stage "check tessellation": the receivers of tessellated surfaces are
//! placed by the host's port of `glsl/tessellation.glsl`, and the bundles
//! rasterize the device's evaluation of it. Before any bundle is traced,
//! `tessellation_check.comp` evaluates the device's surface at three points
//! of up to [`CHECKED_PATCHES`] tessellated triangles, from the same vertex
//! buffer the raster reads, and the host compares its own evaluation of the
//! same inputs. A device (or shader compiler) whose tessellation disagrees
//! by more than [`TOLERANCE_OF_RADIUS`] of the scene radius would put
//! receivers off the surface the bundles draw: the bake refuses it.
//! `bake.json` records the largest difference.

use std::sync::Arc;

use glam::{Vec2, Vec3};

use crate::bake::memory::{BufferUse, MemoryEntry};
use crate::bake::tessellation::{patch_position, unpack_octahedral_normal, PatchCorners};
use crate::bake::texels::TexelData;
use crate::error::{BakeError, Result};
use crate::gpu::interface::{BundlePush, PatchQuery};
use crate::gpu::{shaders, shared, Buffer, ComputePipeline, DescriptorSet, Device, PipelineLayout, Submitter};

/// Tessellated triangles checked, evenly spread over the scene's.
pub const CHECKED_PATCHES: usize = 1024;
/// The largest difference accepted, as a fraction of the scene radius.
pub const TOLERANCE_OF_RADIUS: f32 = 1e-5;
/// The corner weights checked in each triangle.
const COORDINATES: [[f32; 3]; 3] = [[1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0], [0.7, 0.2, 0.1], [0.05, 0.15, 0.8]];

/// The queries: three points of each checked triangle.
fn queries(texels: &TexelData) -> Vec<PatchQuery> {
    let tessellated = &texels.indices[texels.tessellated_indices_start..];
    let triangles = tessellated.len() / 3;
    let stride = triangles.div_ceil(CHECKED_PATCHES).max(1);
    (0..triangles)
        .step_by(stride)
        .flat_map(|t| {
            let v = [tessellated[3 * t], tessellated[3 * t + 1], tessellated[3 * t + 2]];
            COORDINATES.map(|b| PatchQuery { vertices: [v[0], v[1], v[2], 0], coordinates: [b[0], b[1], b[2], 0.0] })
        })
        .collect()
}

/// The host's evaluation of a query, from the bundle vertices themselves.
fn host_point(texels: &TexelData, query: &PatchQuery) -> Vec3 {
    let v = [0, 1, 2].map(|i| &texels.vertices[query.vertices[i] as usize]);
    let corners = PatchCorners {
        position: v.map(|v| Vec3::from(v.position)),
        normal: v.map(|v| unpack_octahedral_normal(v.normal)),
        lightmap_uv: v.map(|v| Vec2::from(v.lightmap_uv)),
        displacement_uv: v.map(|v| Vec2::from(v.displacement_uv)),
    };
    let params = &texels.tessellator.params[v[0].tessellation as usize];
    let b = query.coordinates;
    patch_position(&corners, params, &texels.tessellator.displacement, Vec3::new(b[0], b[1], b[2]))
}

/// The check's buffers.
#[derive(Debug, Clone)]
pub struct TessellationCheckMemory {
    pub queries: MemoryEntry,
    pub points: MemoryEntry,
}

impl TessellationCheckMemory {
    pub fn new(texels: &TexelData) -> Self {
        let count = queries(texels).len() as u64;
        TessellationCheckMemory {
            queries: MemoryEntry::new(
                "tessellation check queries",
                "tessellation",
                count * u64::from(shared::PATCH_QUERY_BYTES),
                BufferUse::Storage,
            ),
            points: MemoryEntry::new("tessellation check points", "tessellation", count * 16, BufferUse::Storage),
        }
    }

    pub fn entries(&self) -> Vec<MemoryEntry> {
        vec![self.queries.clone(), self.points.clone()]
    }
}

/// `tessellation_check.comp` and its buffers.
pub struct TessellationCheck {
    pipeline: Option<ComputePipeline>,
    queries: Buffer,
    points: Buffer,
    query_list: Vec<PatchQuery>,
}

impl TessellationCheck {
    /// Uploads the queries; the pipeline only when something tessellates.
    pub fn new(
        device: &Arc<Device>,
        submitter: &mut Submitter,
        layout: &PipelineLayout,
        memory: &TessellationCheckMemory,
        texels: &TexelData,
    ) -> Result<Self> {
        let query_list = queries(texels);
        let queries = Buffer::new(device, memory.queries.buffer_desc())?;
        submitter.upload(&queries, bytemuck::cast_slice(&query_list))?;
        let pipeline = (!query_list.is_empty())
            .then(|| ComputePipeline::new(device, layout, shaders::TESSELLATION_CHECK_COMP))
            .transpose()?;
        Ok(TessellationCheck {
            pipeline,
            queries,
            points: Buffer::new(device, memory.points.buffer_desc())?,
            query_list,
        })
    }

    pub fn bindings(&self) -> Vec<(u32, &Buffer)> {
        vec![(shared::BINDING_PATCH_QUERIES, &self.queries), (shared::BINDING_PATCH_POINTS, &self.points)]
    }

    /// Runs the check: the largest distance between the device's points
    /// and the host's, or `None` when nothing tessellates.
    pub fn run(
        &self,
        submitter: &mut Submitter,
        layout: &PipelineLayout,
        set: &DescriptorSet,
        template: &BundlePush,
        texels: &TexelData,
        device_name: &str,
    ) -> Result<Option<f32>> {
        let Some(pipeline) = &self.pipeline else {
            return Ok(None);
        };
        let count = self.query_list.len() as u32;
        let push = BundlePush { texel_count: count, ..*template };
        submitter.submit("check tessellation", |recorder| {
            recorder.dispatch(
                pipeline,
                layout,
                set,
                bytemuck::bytes_of(&push),
                count.div_ceil(shared::GATHER_WORKGROUP_SIZE),
            );
            Ok(())
        })?;
        let bytes = submitter.download(&self.points)?;
        let points: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        let (mut worst, mut worst_query) = (0.0f32, 0);
        for (k, query) in self.query_list.iter().enumerate() {
            let device_point = Vec3::new(points[k][0], points[k][1], points[k][2]);
            // A NaN from the device counts as the worst difference.
            let difference = device_point.distance(host_point(texels, query));
            let difference = if difference.is_nan() { f32::INFINITY } else { difference };
            if difference > worst {
                (worst, worst_query) = (difference, k);
            }
        }
        if worst > TOLERANCE_OF_RADIUS * texels.radius {
            let q = &self.query_list[worst_query];
            return Err(BakeError::Gpu {
                resource: "check tessellation".into(),
                problem: format!(
                    "{device_name} tessellates differently from the host: {worst:e} m apart at weights {:?} of the \
                     triangle of vertices {:?} (at most {:e} m is accepted); receivers would lie off the surface \
                     the bundles draw. Bake with --tessellation off, or on another device",
                    &q.coordinates[..3],
                    &q.vertices[..3],
                    TOLERANCE_OF_RADIUS * texels.radius
                ),
            });
        }
        Ok(Some(worst))
    }
}
