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

    /// Appends a vertex whose every attribute is the `blend` of existing
    /// vertices' (index, weight; weights summing to 1), the normal
    /// renormalized, and returns its index.
    pub fn push_blended_vertex(&mut self, blend: &[(u32, f32)]) -> u32 {
        fn mix<T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f32, Output = T>>(
            values: &[T],
            blend: &[(u32, f32)],
        ) -> T {
            let (first, weight) = blend[0];
            blend[1..].iter().fold(values[first as usize] * weight, |sum, &(v, w)| sum + values[v as usize] * w)
        }
        self.positions.push(mix(&self.positions, blend));
        let normal = mix(&self.normals, blend).normalize_or(self.normals[blend[0].0 as usize]);
        self.normals.push(normal);
        for set in &mut self.texcoords {
            set.push(mix(set, blend));
        }
        if let Some(uv) = &mut self.lightmap_uv {
            uv.push(mix(uv, blend));
        }
        self.colors.push(mix(&self.colors, blend));
        (self.positions.len() - 1) as u32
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
            let mut midpoint = |i: u32, j: u32| instance.push_blended_vertex(&[(i, 0.5), (j, 0.5)]);
            let (ab, bc, ca) = (midpoint(a, b), midpoint(b, c), midpoint(c, a));
            triangles.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            materials.extend([instance.triangle_materials[t]; 4]);
        }
        instance.triangles = triangles;
        instance.triangle_materials = materials;
    }
    out
}
