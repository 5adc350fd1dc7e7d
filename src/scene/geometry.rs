//! Transforms of imported geometry that keep every surface where it is.

use crate::scene::{MeshInstance, Scene};

impl MeshInstance {
    /// The world area of the instance's triangles.
    pub fn world_area(&self) -> f32 {
        self.triangles
            .iter()
            .map(|t| {
                let p = t.map(|i| self.positions[i as usize]);
                0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
            })
            .sum()
    }
}

/// Each triangle split in four at its edge midpoints, every attribute
/// interpolated: the same surfaces with 4× the triangles.
pub fn subdivided(scene: &Scene) -> Scene {
    let mut out = scene.clone();
    for instance in &mut out.instances {
        let mut triangles = Vec::with_capacity(instance.triangles.len() * 4);
        let mut materials = Vec::with_capacity(instance.triangles.len() * 4);
        for (t, &[a, b, c]) in instance.triangles.clone().iter().enumerate() {
            let mut midpoint = |i: u32, j: u32| {
                let (i, j) = (i as usize, j as usize);
                instance.positions.push((instance.positions[i] + instance.positions[j]) * 0.5);
                instance.normals.push((instance.normals[i] + instance.normals[j]).normalize_or(instance.normals[i]));
                for set in &mut instance.texcoords {
                    set.push((set[i] + set[j]) * 0.5);
                }
                if let Some(uv) = &mut instance.lightmap_uv {
                    uv.push((uv[i] + uv[j]) * 0.5);
                }
                instance.colors.push((instance.colors[i] + instance.colors[j]) * 0.5);
                (instance.positions.len() - 1) as u32
            };
            let (ab, bc, ca) = (midpoint(a, b), midpoint(b, c), midpoint(c, a));
            triangles.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            materials.extend([instance.triangle_materials[t]; 4]);
        }
        instance.triangles = triangles;
        instance.triangle_materials = materials;
    }
    out
}
