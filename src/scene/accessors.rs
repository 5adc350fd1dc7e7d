//! Reading glTF accessors, with the checks that the gltf crate's readers
//! assume unchecked: types, counts, ranges and finite values.

use glam::{Vec2, Vec3, Vec4};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Semantic;

use crate::scene::import::{PrimitiveData, Topology, WorldTransform};

const TEXCOORD_TYPES: &[(DataType, Dimensions)] =
    &[(DataType::F32, Dimensions::Vec2), (DataType::U8, Dimensions::Vec2), (DataType::U16, Dimensions::Vec2)];
const COLOR_TYPES: &[(DataType, Dimensions)] = &[
    (DataType::F32, Dimensions::Vec3),
    (DataType::U8, Dimensions::Vec3),
    (DataType::U16, Dimensions::Vec3),
    (DataType::F32, Dimensions::Vec4),
    (DataType::U8, Dimensions::Vec4),
    (DataType::U16, Dimensions::Vec4),
];
const INDEX_TYPES: &[(DataType, Dimensions)] =
    &[(DataType::U8, Dimensions::Scalar), (DataType::U16, Dimensions::Scalar), (DataType::U32, Dimensions::Scalar)];

/// Reads one primitive into world space. Errors are the problem text of an
/// [`BakeError::InvalidMesh`].
pub(super) fn read_primitive(
    primitive: &gltf::Primitive,
    topology: Topology,
    transform: &WorldTransform,
    set_count: usize,
    buffers: &[gltf::buffer::Data],
) -> Result<PrimitiveData, String> {
    let reader = primitive.reader(|buffer| buffers.get(buffer.index()).map(|data| data.0.as_slice()));

    let accessor = primitive.get(&Semantic::Positions).ok_or("it has no POSITION attribute")?;
    let local = read_attribute(&accessor, "POSITION", &[(DataType::F32, Dimensions::Vec3)], None, buffers, || {
        reader.read_positions()
    })?;
    check_finite(&local, "POSITION")?;
    let vertex_count = local.len();
    let positions = local
        .into_iter()
        .enumerate()
        .map(|(vertex, p)| {
            let p = transform.matrix.transform_point3(Vec3::from(p));
            if p.is_finite() {
                Ok(p)
            } else {
                Err(format!(
                    "vertex {vertex} is not finite in world space; check the transforms of its \
                     node and the node's ancestors"
                ))
            }
        })
        .collect::<Result<Vec<_>, _>>()?;

    let (normals, invalid_normals) = match primitive.get(&Semantic::Normals) {
        None => (None, false),
        Some(accessor) => {
            let file = read_attribute(
                &accessor,
                "NORMAL",
                &[(DataType::F32, Dimensions::Vec3)],
                Some(vertex_count),
                buffers,
                || reader.read_normals(),
            )?;
            let world = file
                .into_iter()
                .map(|n| (transform.normal * Vec3::from(n)).try_normalize())
                .collect::<Option<Vec<_>>>();
            let invalid = world.is_none();
            (world, invalid)
        }
    };

    let texcoords = (0..set_count)
        .map(|set| {
            let name = format!("TEXCOORD_{set}");
            // set_count came from a u32 set number plus one.
            let set = set as u32;
            primitive
                .get(&Semantic::TexCoords(set))
                .map(|accessor| {
                    let uv = read_attribute(&accessor, &name, TEXCOORD_TYPES, Some(vertex_count), buffers, || {
                        reader.read_tex_coords(set).map(|uv| uv.into_f32())
                    })?;
                    check_finite(&uv, &name)?;
                    Ok(uv.into_iter().map(Vec2::from).collect())
                })
                .transpose()
        })
        .collect::<Result<Vec<_>, String>>()?;

    let colors = primitive
        .get(&Semantic::Colors(0))
        .map(|accessor| {
            let colors = read_attribute(&accessor, "COLOR_0", COLOR_TYPES, Some(vertex_count), buffers, || {
                reader.read_colors(0).map(|c| c.into_rgba_f32())
            })?;
            check_finite(&colors, "COLOR_0")?;
            Ok::<_, String>(colors.into_iter().map(Vec4::from).collect())
        })
        .transpose()?;

    let indices = match primitive.indices() {
        Some(accessor) => read_attribute(&accessor, "indices", INDEX_TYPES, None, buffers, || {
            reader.read_indices().map(|indices| indices.into_u32())
        })?,
        None => {
            let count = u32::try_from(vertex_count)
                .map_err(|_| format!("{vertex_count} vertices are more than 32-bit indices address"))?;
            (0..count).collect()
        }
    };
    if let Some(index) = indices.iter().find(|&&i| i as usize >= vertex_count) {
        return Err(format!("index {index} is out of range: the primitive has {vertex_count} vertices"));
    }
    if matches!(topology, Topology::List) && indices.len() % 3 != 0 {
        let what = if primitive.indices().is_some() { "indices" } else { "vertices" };
        return Err(format!("a triangle list needs a multiple of 3 {what}, but it has {}", indices.len()));
    }
    let mut triangles = topology.triangles(&indices);
    if transform.mirrored {
        for triangle in &mut triangles {
            triangle.swap(1, 2);
        }
    }

    Ok(PrimitiveData { positions, normals, invalid_normals, texcoords, colors, triangles })
}

/// Reads exactly `count` elements of an accessor, after checking what the
/// gltf crate's readers assume unchecked (they panic, or never end, on
/// anything else): an expected type, at least one element, and data inside
/// its buffer view and buffer. `vertex_count` is the length a vertex
/// attribute must have.
fn read_attribute<T, I>(
    accessor: &gltf::Accessor,
    name: &str,
    allowed: &[(DataType, Dimensions)],
    vertex_count: Option<usize>,
    buffers: &[gltf::buffer::Data],
    read: impl FnOnce() -> Option<I>,
) -> Result<Vec<T>, String>
where
    I: Iterator<Item = T>,
{
    let what = format!("{name} (accessor {})", accessor.index());
    let kind = (accessor.data_type(), accessor.dimensions());
    if !allowed.contains(&kind) {
        return Err(format!("{what} is {:?} {:?}, which glTF does not allow for it", kind.0, kind.1));
    }
    let count = accessor.count();
    if count == 0 {
        return Err(format!("{what} has no elements"));
    }
    if let Some(vertex_count) = vertex_count {
        if count != vertex_count {
            return Err(format!("{what} has {count} elements but POSITION has {vertex_count}"));
        }
    }
    let size = accessor.size();
    if let Some(view) = accessor.view() {
        check_view_range(&view, accessor.offset(), count, size, buffers)
            .map_err(|problem| format!("{what}: {problem}"))?;
    }
    if let Some(sparse) = accessor.sparse() {
        if sparse.count() == 0 {
            return Err(format!("{what} is sparse with no elements"));
        }
        let indices = sparse.indices();
        check_view_range(&indices.view(), indices.offset(), sparse.count(), indices.index_type().size(), buffers)
            .map_err(|problem| format!("{what}, sparse indices: {problem}"))?;
        let values = sparse.values();
        check_view_range(&values.view(), values.offset(), sparse.count(), size, buffers)
            .map_err(|problem| format!("{what}, sparse values: {problem}"))?;
    }
    let mut elements = read().ok_or_else(|| format!("{what} cannot be read"))?;
    // from_fn hides the reader's size_hint, which gltf 1.4 computes for
    // sparse accessors with a subtraction that overflows.
    let values: Vec<T> = std::iter::from_fn(|| elements.next()).take(count).collect();
    if values.len() == count {
        Ok(values)
    } else {
        Err(format!("{what} yields {} of its {count} elements", values.len()))
    }
}

/// Whether `count` elements of `size` bytes from `offset` lie inside the
/// buffer view, and the view inside its buffer.
fn check_view_range(
    view: &gltf::buffer::View,
    offset: usize,
    count: usize,
    size: usize,
    buffers: &[gltf::buffer::Data],
) -> Result<(), String> {
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format!(
            "buffer view {} has a byte stride of {stride}, less than the {size}-byte element",
            view.index()
        ));
    }
    let end = stride
        .checked_mul(count.saturating_sub(1))
        .and_then(|bytes| bytes.checked_add(offset))
        .and_then(|bytes| bytes.checked_add(size));
    if end.is_none_or(|end| end > view.length()) {
        return Err(format!("the data runs past the end of buffer view {}", view.index()));
    }
    let buffer_length = buffers.get(view.buffer().index()).map_or(0, |data| data.0.len());
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|end| end > buffer_length) {
        return Err(format!("buffer view {} runs past the end of buffer {}", view.index(), view.buffer().index()));
    }
    Ok(())
}

fn check_finite<const N: usize>(values: &[[f32; N]], name: &str) -> Result<(), String> {
    match values.iter().position(|value| !value.iter().all(|x| x.is_finite())) {
        Some(vertex) => Err(format!("vertex {vertex} has a non-finite {name} {:?}", values[vertex])),
        None => Ok(()),
    }
}
