//! Triangles partly buried in other geometry, split so that their buried
//! parts can be packed small ([`crate::scene::unwrap`]).
//!
//! A triangle has one affine UV map, so a floor triangle that runs on
//! under a column keeps the full density over the part no ray reaches.
//! Before unwrapping, every triangle that is partly buried and holds at
//! least [`MIN_SPLIT_TEXELS`] texels is split in four at its edges'
//! midpoints, its pieces tested again, and so on for up to
//! [`UnwrapSettings::buried_split_levels`] levels; pieces buried whole
//! then go to the small charts.
//!
//! **No T-junctions.** The split is red–green refinement: an edge a split
//! triangle cuts is cut on its other side too (a triangle with one cut
//! edge is halved toward the opposite corner, one with two is split in
//! four as well), edges matched by bit-identical positions. A new vertex
//! is its input triangle's corners blended with dyadic weights, and a
//! point on an edge blends only that edge's two ends, so both sides
//! compute the same position to the bit: the mesh a runtime gets from
//! `--write-gltf` stays watertight, and so does the one the bundles
//! rasterize. Every attribute (normal, texture coordinates, colour) is
//! blended from the triangle's own corners, so seams in them stay.

use std::collections::{HashMap, HashSet};

use glam::Vec3;

use crate::scene::unwrap::UnwrapSettings;
use crate::scene::MeshInstance;

/// Triangles smaller than this many texels at the bake's density are not
/// split: their buried part would save less than a chart's padding costs.
pub const MIN_SPLIT_TEXELS: f32 = 8.0;

/// Where a triangle lies against other geometry, as the caller's test
/// (`crate::bake::buried_samples`) found at points of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Burial {
    Clear,
    Partly,
    Whole,
}

impl Burial {
    /// One triangle's burial over the instances that share an unwrap: it is
    /// buried whole only where it is in all of them, and worth splitting
    /// only where no instance sees all of it.
    fn shared(self, other: Burial) -> Burial {
        match (self, other) {
            (Burial::Clear, _) | (_, Burial::Clear) => Burial::Clear,
            (Burial::Whole, Burial::Whole) => Burial::Whole,
            _ => Burial::Partly,
        }
    }
}

/// The caller's test: for an instance (its index) and triangles given by
/// their world corners, each one's [`Burial`]; `None` where the instance
/// cannot be tested.
pub type BurialTest<'a> = dyn Fn(usize, &[[Vec3; 3]]) -> Option<Vec<Burial>> + 'a;

/// One triangle of the refined mesh: the input triangle it lies in and
/// its corners' barycentric coordinates there.
#[derive(Debug, Clone, Copy)]
struct Piece {
    parent: u32,
    corners: [[f32; 3]; 3],
}

const WHOLE: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// How the triangles of the instances that share one unwrap were split,
/// and which pieces are buried whole.
#[derive(Debug, Clone)]
pub struct Refinement {
    pieces: Vec<Piece>,
    pub buried: Vec<bool>,
    /// Input triangles split into more than one piece.
    pub split_triangles: usize,
}

/// The point with barycentric coordinates `b` in the triangle `p`. Zero
/// weights are skipped, so a point on an edge is the same two products
/// summed on either side of it (addition of two terms commutes exactly).
fn blend(p: [Vec3; 3], b: [f32; 3]) -> Vec3 {
    (0..3).filter(|&k| b[k] != 0.0).fold(Vec3::ZERO, |sum, k| sum + p[k] * b[k])
}

fn midpoint(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    std::array::from_fn(|k| (a[k] + b[k]) * 0.5)
}

fn corners(instance: &MeshInstance, parent: u32) -> [Vec3; 3] {
    instance.triangles[parent as usize].map(|v| instance.positions[v as usize])
}

fn world_corners(instance: &MeshInstance, pieces: &[Piece]) -> Vec<[Vec3; 3]> {
    pieces
        .iter()
        .map(|piece| {
            let p = corners(instance, piece.parent);
            piece.corners.map(|b| blend(p, b))
        })
        .collect()
}

/// The shared burial of `pieces` over the instances `members`.
fn test_pieces(instances: &[MeshInstance], members: &[usize], pieces: &[Piece], test: &BurialTest<'_>) -> Vec<Burial> {
    let mut shared: Option<Vec<Burial>> = None;
    for &member in members {
        let found = test(member, &world_corners(&instances[member], pieces))
            .filter(|found| found.len() == pieces.len())
            .unwrap_or_else(|| vec![Burial::Clear; pieces.len()]);
        shared = Some(match shared {
            None => found,
            Some(before) => before.into_iter().zip(found).map(|(a, b)| a.shared(b)).collect(),
        });
    }
    shared.unwrap_or_default()
}

/// Splits the triangles of the instances `members` (one shared unwrap)
/// that are partly buried, by `test`, as the module doc says.
pub fn refine_buried(
    instances: &[MeshInstance],
    members: &[usize],
    settings: &UnwrapSettings,
    test: &BurialTest<'_>,
) -> Refinement {
    let first = &instances[members[0]];
    let mut pieces: Vec<Piece> =
        (0..first.triangles.len() as u32).map(|parent| Piece { parent, corners: WHOLE }).collect();
    let mut burial = test_pieces(instances, members, &pieces, test);
    let min_area = MIN_SPLIT_TEXELS / (settings.texels_per_meter * settings.texels_per_meter);
    for _ in 0..settings.buried_split_levels {
        let positions = world_corners(first, &pieces);
        let candidates: Vec<bool> = positions
            .iter()
            .zip(&burial)
            .map(|(p, &b)| b == Burial::Partly && 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length() >= min_area)
            .collect();
        if !candidates.contains(&true) {
            break;
        }
        let (split, kept) = split_pieces(&pieces, &positions, &candidates);
        let new_pieces: Vec<Piece> = split.iter().zip(&kept).filter(|(_, k)| k.is_none()).map(|(p, _)| *p).collect();
        let mut retested = test_pieces(instances, members, &new_pieces, test).into_iter();
        burial = kept
            .iter()
            .map(|k| k.map_or_else(|| retested.next().unwrap_or(Burial::Clear), |old| burial[old]))
            .collect();
        pieces = split;
    }
    let split_triangles = {
        let mut count = vec![0u32; first.triangles.len()];
        pieces.iter().for_each(|p| count[p.parent as usize] += 1);
        count.iter().filter(|&&c| c > 1).count()
    };
    Refinement { buried: burial.iter().map(|&b| b == Burial::Whole).collect(), pieces, split_triangles }
}

/// One level of red–green refinement of `pieces` (world corners
/// `positions`), splitting the `candidates` in four: the new pieces, and
/// for each the index of the piece it was where it was not split.
fn split_pieces(pieces: &[Piece], positions: &[[Vec3; 3]], candidates: &[bool]) -> (Vec<Piece>, Vec<Option<usize>>) {
    // Vertices welded by position (−0 as +0), edges by their welded ends.
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let welded: Vec<[u32; 3]> = positions
        .iter()
        .map(|p| {
            p.map(|q| {
                let next = ids.len() as u32;
                *ids.entry((q + Vec3::ZERO).to_array().map(f32::to_bits)).or_insert(next)
            })
        })
        .collect();
    let edge = |w: &[u32; 3], k: usize| {
        let (a, b) = (w[k], w[(k + 1) % 3]);
        [a.min(b), a.max(b)]
    };
    let mut cut: HashSet<[u32; 2]> = HashSet::new();
    for (w, _) in welded.iter().zip(candidates).filter(|(_, &c)| c) {
        cut.extend((0..3).map(|k| edge(w, k)));
    }
    // Closure: a piece with two cut edges is split in four, which cuts its
    // third edge and may make a neighbour's second.
    loop {
        let mut grew = false;
        for w in &welded {
            if (0..3).filter(|&k| cut.contains(&edge(w, k))).count() == 2 {
                for k in 0..3 {
                    grew |= cut.insert(edge(w, k));
                }
            }
        }
        if !grew {
            break;
        }
    }
    let (mut split, mut kept) = (Vec::with_capacity(pieces.len()), Vec::with_capacity(pieces.len()));
    for (index, (piece, w)) in pieces.iter().zip(&welded).enumerate() {
        let cuts: Vec<usize> = (0..3).filter(|&k| cut.contains(&edge(w, k))).collect();
        let c = piece.corners;
        let child = |corners| Piece { parent: piece.parent, corners };
        match cuts.as_slice() {
            [] => {
                split.push(*piece);
                kept.push(Some(index));
                continue;
            }
            &[k] => {
                let (next, opposite) = ((k + 1) % 3, (k + 2) % 3);
                let m = midpoint(c[k], c[next]);
                split.extend([child([c[k], m, c[opposite]]), child([m, c[next], c[opposite]])]);
                kept.extend([None, None]);
            }
            _ => {
                let (m01, m12, m20) = (midpoint(c[0], c[1]), midpoint(c[1], c[2]), midpoint(c[2], c[0]));
                split.extend([
                    child([c[0], m01, m20]),
                    child([m01, c[1], m12]),
                    child([m20, m12, c[2]]),
                    child([m01, m12, m20]),
                ]);
                kept.extend([None; 4]);
            }
        }
    }
    (split, kept)
}

/// `instance` with its triangles replaced by the pieces of `refinement`
/// (made for the instances sharing its unwrap): the input vertices keep
/// their indices, a new vertex blends its triangle's corners' attributes
/// ([`MeshInstance::push_blended_vertex`]), and pieces of one triangle, or
/// of two that share an edge's vertices, share their new vertices.
pub fn apply(instance: &mut MeshInstance, refinement: &Refinement) {
    if refinement.split_triangles == 0 {
        return;
    }
    let mut vertex_of: HashMap<Vec<(u32, u32)>, u32> = HashMap::new();
    let mut triangles = Vec::with_capacity(refinement.pieces.len());
    for piece in &refinement.pieces {
        let t = instance.triangles[piece.parent as usize];
        let mut corners = [0u32; 3];
        for (corner, b) in corners.iter_mut().zip(piece.corners) {
            let mut blend: Vec<(u32, f32)> = Vec::with_capacity(3);
            for k in (0..3).filter(|&k| b[k] != 0.0) {
                match blend.iter_mut().find(|(v, _)| *v == t[k]) {
                    Some((_, w)) => *w += b[k],
                    None => blend.push((t[k], b[k])),
                }
            }
            blend.sort_by_key(|&(v, _)| v);
            *corner = match blend[..] {
                [(v, _)] => v,
                _ => {
                    let key: Vec<(u32, u32)> = blend.iter().map(|&(v, w)| (v, w.to_bits())).collect();
                    *vertex_of.entry(key).or_insert_with(|| instance.push_blended_vertex(&blend))
                }
            };
        }
        triangles.push(corners);
    }
    instance.triangle_materials =
        refinement.pieces.iter().map(|p| instance.triangle_materials[p.parent as usize]).collect();
    instance.triangles = triangles;
}
