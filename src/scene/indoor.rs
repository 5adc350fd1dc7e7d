//! A generated production-size interior for `bundlebake bench --suite
//! indoor`: a closed hall lit only through its windows, with furniture, at
//! the albedos of real interiors (0.5–0.8), so that the light takes many
//! bounces to converge.
//!
//! The hall is 7 m wide (x), 3.2 m high (y) and 9 m deep (z). The east
//! wall (x = 7) has three windows, the south wall (z = 0) one; everything
//! else is closed. Inside: a pillar, a long table on four legs, two tall
//! shelves against the west wall, a low bench under the windows and a
//! sofa block. Every face is a quad of its own instance with lightmap UVs
//! over [0, 1]², and faces that meet share their edges, so every junction
//! of the room is a crease the bake must not leak through. Walls are one
//! sided, facing in: from outside, only the windows let light in.
//!
//! At the bench's 36 texels per metre the hall holds 0.34 M texels in 79
//! lightmaps.

use std::path::PathBuf;

use glam::{Mat4, Vec2, Vec3, Vec4};

use crate::scene::{Material, MeshInstance, Scene, SceneNode};

/// The hall's inner size, metres.
pub const SIZE: Vec3 = Vec3::new(7.0, 3.2, 9.0);

/// A window in a wall: its span along the wall's first and second edge,
/// as fractions of them.
struct Window {
    along: (f32, f32),
    up: (f32, f32),
}

struct Builder {
    instances: Vec<MeshInstance>,
    nodes: Vec<SceneNode>,
    materials: Vec<Material>,
}

impl Builder {
    fn material(&mut self, name: &str, albedo: Vec3) -> u32 {
        self.materials.push(Material::diffuse(name, albedo));
        (self.materials.len() - 1) as u32
    }

    /// The parallelogram from `corner` spanned by `u` and `v`, facing
    /// u × v.
    fn quad(&mut self, name: &str, corner: Vec3, u: Vec3, v: Vec3, material: u32) {
        let normal = u.cross(v).normalize();
        let index = self.nodes.len();
        self.nodes.push(SceneNode { name: name.into(), index, world: Mat4::IDENTITY });
        let uv = vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
        self.instances.push(MeshInstance {
            node_name: name.into(),
            node_index: index,
            mesh_name: name.into(),
            mesh_index: index,
            positions: vec![corner, corner + u, corner + u + v, corner + v],
            normals: vec![normal; 4],
            texcoords: vec![uv.clone()],
            lightmap_uv: Some(uv),
            lightmap_size: None,
            colors: vec![Vec4::ONE; 4],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            triangle_materials: vec![material; 2],
        });
    }

    /// A wall from `corner` spanned by `u` and `v`, with `windows` cut out:
    /// the rectangles between the windows' edges that no window covers.
    fn wall(&mut self, name: &str, corner: Vec3, u: Vec3, v: Vec3, windows: &[Window], material: u32) {
        let mut columns: Vec<f32> = vec![0.0, 1.0];
        let mut rows: Vec<f32> = vec![0.0, 1.0];
        for w in windows {
            columns.extend([w.along.0, w.along.1]);
            rows.extend([w.up.0, w.up.1]);
        }
        for breaks in [&mut columns, &mut rows] {
            breaks.sort_by(f32::total_cmp);
            breaks.dedup();
        }
        let mut piece = 0;
        for c in columns.windows(2) {
            for r in rows.windows(2) {
                let middle = Vec2::new(0.5 * (c[0] + c[1]), 0.5 * (r[0] + r[1]));
                let open = windows
                    .iter()
                    .any(|w| (w.along.0..w.along.1).contains(&middle.x) && (w.up.0..w.up.1).contains(&middle.y));
                if !open {
                    self.quad(
                        &format!("{name}_{piece}"),
                        corner + u * c[0] + v * r[0],
                        u * (c[1] - c[0]),
                        v * (r[1] - r[0]),
                        material,
                    );
                    piece += 1;
                }
            }
        }
    }

    /// A solid box: its faces facing out, but for those against the
    /// floor, a wall or the ceiling, and the top where `covered` (a leg
    /// under a table top), which are hidden.
    fn block(&mut self, name: &str, lo: Vec3, hi: Vec3, covered: bool, material: u32) {
        let s = hi - lo;
        let (x, y, z) = (Vec3::X * s.x, Vec3::Y * s.y, Vec3::Z * s.z);
        let faces = [
            ("top", hi.y < SIZE.y && !covered, lo + y, z, x),
            ("bottom", lo.y > 0.0, lo, x, z),
            ("x0", lo.x > 0.0, lo, z, y),
            ("x1", hi.x < SIZE.x, lo + x, y, z),
            ("z0", lo.z > 0.0, lo, y, x),
            ("z1", hi.z < SIZE.z, lo + z, x, y),
        ];
        for (face, seen, corner, u, v) in faces {
            if seen {
                self.quad(&format!("{name}_{face}"), corner, u, v, material);
            }
        }
    }
}

/// The hall with its furniture.
pub fn indoor_hall() -> Scene {
    let mut b = Builder { instances: Vec::new(), nodes: Vec::new(), materials: Vec::new() };
    let plaster = b.material("plaster", Vec3::new(0.78, 0.75, 0.70));
    let ceiling = b.material("ceiling", Vec3::splat(0.80));
    let floor = b.material("oak floor", Vec3::new(0.62, 0.50, 0.38));
    let wood = b.material("walnut", Vec3::new(0.55, 0.45, 0.36));
    let fabric = b.material("blue fabric", Vec3::new(0.50, 0.58, 0.70));
    let stone = b.material("stone", Vec3::new(0.68, 0.66, 0.62));

    let (x, y, z) = (Vec3::X * SIZE.x, Vec3::Y * SIZE.y, Vec3::Z * SIZE.z);
    b.quad("floor", Vec3::ZERO, z, x, floor);
    b.quad("ceiling", y, x, z, ceiling);
    b.quad("west_wall", Vec3::ZERO, y, z, plaster);
    let east_windows = [(0.12, 0.30), (0.41, 0.59), (0.70, 0.88)].map(|along| Window { along, up: (0.28, 0.78) });
    b.wall("east_wall", x, z, y, &east_windows, plaster);
    b.wall("south_wall", Vec3::ZERO, x, y, &[Window { along: (0.35, 0.65), up: (0.25, 0.80) }], plaster);
    b.quad("north_wall", z, y, x, plaster);

    b.block("pillar", Vec3::new(3.2, 0.0, 4.2), Vec3::new(3.8, SIZE.y, 4.8), false, stone);
    // The table: a top on four legs.
    let (top_lo, top_hi) = (Vec3::new(1.6, 0.72, 1.5), Vec3::new(2.6, 0.78, 3.9));
    b.block("table_top", top_lo, top_hi, false, wood);
    for (i, (lx, lz)) in [
        (top_lo.x, top_lo.z),
        (top_hi.x - 0.08, top_lo.z),
        (top_lo.x, top_hi.z - 0.08),
        (top_hi.x - 0.08, top_hi.z - 0.08),
    ]
    .into_iter()
    .enumerate()
    {
        b.block(
            &format!("table_leg{i}"),
            Vec3::new(lx, 0.0, lz),
            Vec3::new(lx + 0.08, top_lo.y, lz + 0.08),
            true,
            wood,
        );
    }
    b.block("shelf_north", Vec3::new(0.0, 0.0, 5.6), Vec3::new(0.45, 2.2, 7.4), false, wood);
    b.block("shelf_south", Vec3::new(0.0, 0.0, 0.9), Vec3::new(0.45, 1.8, 2.3), false, wood);
    b.block("window_bench", Vec3::new(6.4, 0.0, 1.0), Vec3::new(SIZE.x, 0.45, 8.0), false, stone);
    b.block("sofa_seat", Vec3::new(4.4, 0.0, 6.6), Vec3::new(6.0, 0.45, 7.5), false, fabric);
    b.block("sofa_back", Vec3::new(4.4, 0.45, 7.5), Vec3::new(6.0, 0.95, 7.8), false, fabric);

    Scene {
        path: PathBuf::from("generated indoor hall"),
        instances: b.instances,
        materials: b.materials,
        cameras: Vec::new(),
        lights: Vec::new(),
        nodes: b.nodes,
        warnings: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hall_is_closed_but_for_its_windows() {
        let hall = indoor_hall();
        let area = |prefix: &str| -> f32 {
            hall.instances.iter().filter(|i| i.node_name.starts_with(prefix)).map(|i| i.world_area()).sum()
        };
        let east_open = 3.0 * (0.18 * SIZE.z) * (0.5 * SIZE.y);
        let south_open = (0.30 * SIZE.x) * (0.55 * SIZE.y);
        assert!((area("east_wall") - (SIZE.z * SIZE.y - east_open)).abs() < 1e-3);
        assert!((area("south_wall") - (SIZE.x * SIZE.y - south_open)).abs() < 1e-3);
        // Every wall faces into the hall.
        let centre = SIZE * 0.5;
        for instance in hall.instances.iter().filter(|i| i.node_name.contains("wall")) {
            let p = instance.positions[0];
            assert!(instance.normals[0].dot(centre - p) > 0.0, "{} faces out", instance.node_name);
        }
        // Blocks face out of themselves.
        for instance in hall.instances.iter().filter(|i| i.node_name.starts_with("pillar")) {
            let p = (instance.positions[0] + instance.positions[2]) * 0.5;
            assert!(instance.normals[0].dot(p - Vec3::new(3.5, 1.6, 4.5)) > 0.0, "{}", instance.node_name);
        }
    }
}
