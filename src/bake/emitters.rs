//! Bake stage "sample emitters": small emissive surfaces become lights.
//!
//! Every receiver shares each global direction, so a direction either sees
//! a small emitter or misses it for a whole region at once: a lamp that
//! subtends 1% of the hemisphere prints bands that many more directions
//! only thin out. Such emitters are sampled as lights instead. Points on
//! them become one-sided lights of the emitter's radiance, each standing
//! for a patch of its surface, traced as point lights are (cube faces from
//! the point, skipping the faces behind its plane and, in the others, the
//! window of rays behind it: `lights::light_templates`). Their emission leaves
//! the radiance cache, so the direction bundles carry only the light that
//! is not sampled and nothing is counted twice.
//!
//! **Which emitters.** An emitter is the emitting surface of one
//! (instance, material): the area where its emission is not black,
//! measured per element (a triangle; for textured emission, sub-triangles
//! about [`ELEMENT_TEXELS`] texels of the emissive texture across, or the
//! whole triangle where the texture emits evenly over it). It is sampled
//! when both hold:
//! - it subtends at most [`MAX_SAMPLED_HEMISPHERE`] of the hemisphere seen
//!   from across the scene, `A / (2π r²)` with r the scene's bounding
//!   radius: a larger emitter is met by enough bundles (at 10% and 1,200
//!   directions, about 120 of them);
//! - it carries at least [`MIN_POWER_SHARE`] of all emitted power: a dimmer
//!   one adds little noise, and its light passes would cost more than it.
//!
//! **Patches.** Each sample stands for a patch of its emitter. Where an
//! emitter has no more elements than the samples its power earns it, every
//! element is a patch. Where it has more (the LED strips of a texture mask:
//! a quarter of a million elements a few millimetres across in
//! `vr-gallery`), its elements are merged, per plane, into as many patches
//! as it has samples: the patch with the most power × length over the
//! share of its rectangle its elements fill is split in two at the power
//! median of its elements along the side or diagonal of its rectangle that
//! leaves the halves the least area, until there are enough
//! (a plane's strips along four walls, a ring, first become single
//! strips, not rectangles across the room that spread their light over
//! it). A merged patch is the least-area rectangle around its
//! elements brighter than [`BRIGHT_SHARE`] of its brightest, and it emits
//! their power evenly over it: the mask's detail within a patch is blurred, its power kept, and a
//! receiver beside a strip still gets the exact light of a strip. (Isolated
//! samples on the elements would print spots along it; the direction
//! bundles alone, streaks across the room.) A plane with less than
//! [`MIN_POWER_SHARE`] of the emitter's power, or past the most powerful
//! planes that its samples can give a patch each, stays with the bundles
//! (its triangles' emission stays in the radiance cache); an emitter left
//! with no plane stays with them whole.
//!
//! **Samples.** `--emitter-samples` are split over the sampled emitters in
//! proportion to power, at least [`MIN_SAMPLES`] each. Within an emitter
//! every patch gets its share by weight, power × (u + [`USEFULNESS_FLOOR`]),
//! and at least [`PATCH_SAMPLES`], u being the power-weighted share of
//! [`USEFULNESS_RAYS`] cosine rays from its elements' triangles that meet
//! the front of a surface (the top of a ceiling lamp, flush with the
//! ceiling, lights nothing); the floor keeps every patch in. An emitter
//! merged into as many patches as its share of samples so takes four times
//! its share (`vr-gallery`'s strips: 48 patches, 192 samples). A patch's
//! points are a randomly shifted lattice over the two coordinates of its
//! elements' triangles, spread over both (the first, on a merged patch,
//! stratified by power over its elements).
//!
//! **What a sample carries.** A sample is a light that stands for a share
//! w = 1/k of its patch's light, one of k samples on it. A receiver adds w
//! times the patch's exact unshadowed irradiance, Lambert's polygon formula
//! clipped to its hemisphere (`triangle_irradiance`, over the patch's one
//! or two triangles), where the sample's point is visible. That is exact
//! where the whole patch is visible, however near (a 1 cm strip beside the
//! ceiling it lights), and its shadows are the average of the samples'
//! hard shadows. A patch with four samples or more (every emitter's; a lit
//! surface's may have fewer, `bounce_lights.rs`) lights each footprint
//! sample of a texel with every fourth of them in turn, as the direction
//! gather does, a quarter of the work; one with fewer lights all four, so
//! that its few samples do not print a pattern along it.

use std::collections::{HashMap, HashSet};

use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::Serialize;

use crate::bake::scene_bvh::{cosine_direction, SceneBvh};
use crate::bake::settings::BakeSettings;
use crate::bake::texels::{bounding_sphere, TexelData};
use crate::gpu::shared;
use crate::scene::{EmitterPatch, LightKind, MeshInstance, PunctualLight, Scene};

/// Emitters that subtend more of the hemisphere than this, seen from the
/// scene's bounding radius, stay with the direction bundles.
pub const MAX_SAMPLED_HEMISPHERE: f32 = 0.1;

/// Emitters with less than this share of the emitted power stay with the
/// direction bundles.
pub const MIN_POWER_SHARE: f32 = 0.01;

/// Every sampled emitter gets at least this many samples.
pub const MIN_SAMPLES: u32 = 4;

/// Every patch of an emitter gets at least this many samples, the most a
/// receiver's footprint samples see in turn, one each (`gather.comp`): its
/// shadows are then the average of four points' at about the gather of
/// one. A strip merged into patches of one sample each printed a fan of
/// its points' shadow lines where it lights the next wall past a cove's
/// edge (`vr-gallery`'s corners).
pub const PATCH_SAMPLES: u32 = shared::ROTATED_EMITTER_SAMPLES;

/// Textured emission is measured on sub-triangles about this many texels of
/// the emissive texture across.
pub const ELEMENT_TEXELS: f32 = 2.0;

/// A textured triangle whose sub-triangles' luminance stays within this
/// share of their mean is taken as one element of the mean radiance.
const UNIFORM_EMISSION: f32 = 0.1;

/// 1/φ: the second coordinate's step in a patch's lattice of points
/// ([`allocate`]), the most evenly spread of such steps.
const INVERSE_GOLDEN_RATIO: f32 = 0.618_034;

/// Sub-triangles of one triangle stop at 4^this.
const MAX_SUBDIVISION: u32 = 7;

/// The rule of the emitters sampled as lights.
const SAMPLED: &str = "sampled: small and bright";

/// The rule of those whose elements are merged into patches.
const MERGED: &str = "sampled: small and bright, its elements merged into patches";

/// A merged patch bounds the elements at least this share as bright as
/// its brightest: the faint halo of a soft mask does not widen it.
pub const BRIGHT_SHARE: f32 = 0.01;

/// A merged patch's share of its rectangle that its elements fill counts
/// down to this in choosing the next to split.
const MIN_FILL: f32 = 1e-3;

/// Elements whose normals agree to this and whose planes lie within this
/// share of the scene's radius of each other lie in one plane.
const PLANE_TOLERANCE: f32 = 1e-3;

/// Rays per triangle that measure which of its elements light anything.
pub const USEFULNESS_RAYS: u32 = 16;

/// Elements whose rays all miss still get this much of the usefulness
/// weight: a few rays can miss the receivers a face does light.
pub const USEFULNESS_FLOOR: f32 = 0.1;

/// One emitter as `bake.json` reports it.
#[derive(Debug, Clone, Serialize)]
pub struct EmitterRecord {
    pub node: String,
    pub material: String,
    /// World area of the surface that emits, m².
    pub emitting_area: f32,
    /// Emitted power π·Le·A, in the lightmaps' units × m² (luminance).
    pub power: f32,
    /// `A / (2π r²)`: the share of the hemisphere it subtends from across
    /// the scene.
    pub hemisphere_share: f32,
    /// Light samples on it, at least [`PATCH_SAMPLES`] per patch; 0 when
    /// the direction bundles carry it.
    pub samples: u32,
    /// The pieces its emission was measured in.
    pub elements: usize,
    /// The patches its samples stand for: its elements, or fewer where
    /// they were merged; 0 when it is not sampled.
    pub patches: usize,
    /// The share of its power that its samples carry (the rest, in planes
    /// left with the bundles, stays in the radiance cache).
    pub sampled_power_share: f32,
    /// Why it is or is not sampled.
    pub rule: &'static str,
}

/// A patch of an emitter's surface, one side of it.
#[derive(Debug, Clone, Copy)]
struct Element {
    corners: [Vec3; 3],
    normal: Vec3,
    radiance: Vec3,
    area: f32,
    /// The triangle of the bundle geometry it lies on.
    triangle: usize,
}

/// A planar piece of an emitter that samples stand for: one element, or
/// elements of one plane merged.
#[derive(Debug, Clone)]
struct Patch {
    shape: EmitterPatch,
    normal: Vec3,
    /// Its elements' power spread evenly over its area.
    radiance: Vec3,
    /// The elements it stands for, where its samples' points lie.
    members: Vec<usize>,
}

#[derive(Debug, Clone)]
struct Emitter {
    instance: usize,
    material: u32,
    /// The bundle geometry's index of the instance's first triangle.
    first_triangle: usize,
    elements: Vec<Element>,
    /// The patches of a sampled emitter.
    patches: Vec<Patch>,
    /// The instance's triangles, by their own index, whose emission stays
    /// with the bundles although the emitter is sampled.
    bundled_triangles: HashSet<usize>,
    record: EmitterRecord,
}

/// Which emitters are sampled as lights, and their surfaces.
#[derive(Debug, Clone, Default)]
pub struct EmitterSelection {
    emitters: Vec<Emitter>,
}

/// Rec. 709 luminance, by which power is measured.
pub fn luminance(c: Vec3) -> f32 {
    c.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

/// The sub-triangles of `corners` on a regular grid of `n` per edge, as
/// barycentric corner triples.
fn sub_triangles(n: u32) -> Vec<[[f32; 3]; 3]> {
    let step = 1.0 / n as f32;
    let point = |i: u32, j: u32| {
        let (a, b) = (i as f32 * step, j as f32 * step);
        [1.0 - a - b, a, b]
    };
    let mut out = Vec::with_capacity((n * n) as usize);
    for j in 0..n {
        for i in 0..n - j {
            out.push([point(i, j), point(i + 1, j), point(i, j + 1)]);
            if i + j + 1 < n {
                out.push([point(i + 1, j), point(i + 1, j + 1), point(i, j + 1)]);
            }
        }
    }
    out
}

fn mix<T: std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T> + Copy>(v: [T; 3], b: [f32; 3]) -> T {
    v[0] * b[0] + v[1] * b[1] + v[2] * b[2]
}

/// The emitting elements of one triangle, each side it emits from.
fn triangle_elements(scene: &Scene, instance: &MeshInstance, triangle: usize, global: usize) -> Vec<Element> {
    let material = &scene.materials[instance.triangle_materials[triangle] as usize];
    if material.emissive.max_element() <= 0.0 {
        return Vec::new();
    }
    let t = instance.triangles[triangle].map(|i| i as usize);
    let p = t.map(|i| instance.positions[i]);
    let face = (p[1] - p[0]).cross(p[2] - p[0]);
    let Some(normal) = face.try_normalize() else {
        return Vec::new();
    };
    let sets: Vec<[Vec2; 3]> = instance.texcoords.iter().map(|set| t.map(|i| set[i])).collect();
    let n = material.emissive_texture.as_ref().map_or(1, |texture| {
        let Some(uv) = sets.get(texture.tex_coord as usize) else {
            return 1;
        };
        let size = Vec2::new(texture.width as f32, texture.height as f32);
        let extent =
            [(0, 1), (1, 2), (2, 0)].iter().map(|&(a, b)| ((uv[a] - uv[b]) * size).length()).fold(0.0f32, f32::max);
        let levels = (extent / ELEMENT_TEXELS).max(1.0).log2().ceil() as u32;
        1u32 << levels.min(MAX_SUBDIVISION)
    });
    let parts: Vec<([Vec3; 3], Vec3)> = sub_triangles(n)
        .into_iter()
        .map(|b| {
            let centroid = [0, 1, 2].map(|k| (b[0][k] + b[1][k] + b[2][k]) / 3.0);
            let texcoords: Vec<Vec2> = sets.iter().map(|uv| mix(*uv, centroid)).collect();
            (b.map(|w| mix(p, w)), material.emission(&texcoords))
        })
        .collect();
    // A triangle whose texture emits evenly over it is one element.
    let mean = parts.iter().map(|(_, l)| *l).sum::<Vec3>() / parts.len() as f32;
    let even = parts.iter().all(|(_, l)| (luminance(*l) - luminance(mean)).abs() <= UNIFORM_EMISSION * luminance(mean));
    let parts = if even { vec![(p, mean)] } else { parts };
    let sides: &[f32] = if material.double_sided { &[1.0, -1.0] } else { &[1.0] };
    let mut elements = Vec::new();
    for (corners, radiance) in parts.into_iter().filter(|(_, l)| l.max_element() > 0.0) {
        let area = 0.5 * (corners[1] - corners[0]).cross(corners[2] - corners[0]).length();
        for &side in sides {
            elements.push(Element { corners, normal: normal * side, radiance, area, triangle: global });
        }
    }
    elements
}

impl EmitterSelection {
    /// Finds the scene's emitters and decides, by the rules of the module
    /// doc, which are sampled with `settings.emitter_samples` in all.
    pub fn select(scene: &Scene, settings: &BakeSettings) -> Self {
        let (min, max) = scene.bounds();
        let (_, radius) = bounding_sphere(min, max);
        let mut emitters: Vec<Emitter> = Vec::new();
        let mut global = 0usize;
        for (index, instance) in scene.instances.iter().enumerate() {
            let mut by_material: HashMap<u32, Vec<Element>> = HashMap::new();
            for triangle in 0..instance.triangles.len() {
                let elements = triangle_elements(scene, instance, triangle, global + triangle);
                if !elements.is_empty() {
                    by_material.entry(instance.triangle_materials[triangle]).or_default().extend(elements);
                }
            }
            let first_triangle = global;
            global += instance.triangles.len();
            let mut materials: Vec<_> = by_material.into_iter().collect();
            materials.sort_by_key(|(m, _)| *m);
            for (material, elements) in materials {
                let sides = if scene.materials[material as usize].double_sided { 2.0 } else { 1.0 };
                let emitting_area = elements.iter().map(|e| e.area).sum::<f32>() / sides;
                let power: f32 = elements.iter().map(|e| std::f32::consts::PI * luminance(e.radiance) * e.area).sum();
                let record = EmitterRecord {
                    node: instance.node_name.clone(),
                    material: scene.materials[material as usize].name.clone(),
                    emitting_area,
                    power,
                    hemisphere_share: emitting_area / (std::f32::consts::TAU * radius * radius),
                    samples: 0,
                    elements: elements.len(),
                    patches: 0,
                    sampled_power_share: 0.0,
                    rule: "",
                };
                emitters.push(Emitter {
                    instance: index,
                    material,
                    first_triangle,
                    elements,
                    patches: Vec::new(),
                    bundled_triangles: HashSet::new(),
                    record,
                });
            }
        }
        let total_power: f32 = emitters.iter().map(|e| e.record.power).sum();
        for e in &mut emitters {
            e.record.rule = if settings.emitter_samples == 0 {
                "bundles: --emitter-samples 0"
            } else if e.record.hemisphere_share > MAX_SAMPLED_HEMISPHERE {
                "bundles: large enough for the direction bundles"
            } else if e.record.power < MIN_POWER_SHARE * total_power {
                "bundles: too dim to be worth its light passes"
            } else {
                SAMPLED
            };
        }
        // Samples go by power; the emitters left with no plane to sample
        // stay with the bundles, and the others share the samples again.
        let planes: Vec<Vec<(f32, Vec<usize>)>> =
            emitters.iter().map(|e| plane_groups(&e.elements, PLANE_TOLERANCE * radius)).collect();
        loop {
            let sampled_power: f32 = emitters.iter().filter(|e| e.record.rule == SAMPLED).map(|e| e.record.power).sum();
            let mut dropped = false;
            for (e, planes) in emitters.iter_mut().zip(&planes).filter(|(e, _)| e.record.rule == SAMPLED) {
                let share = e.record.power / sampled_power;
                e.record.samples = ((settings.emitter_samples as f32 * share).round() as u32).max(MIN_SAMPLES);
                if e.elements.len() > e.record.samples as usize
                    && sampled_planes(&e.elements, planes, e.record.samples as usize).is_empty()
                {
                    e.record.rule = "bundles: no plane of it bright enough to sample (see --emitter-samples)";
                    e.record.samples = 0;
                    dropped = true;
                }
            }
            if !dropped {
                break;
            }
        }
        for (e, planes) in emitters.iter_mut().zip(&planes).filter(|(e, _)| e.record.samples > 0) {
            let count = e.record.samples as usize;
            e.patches = if e.elements.len() <= count {
                e.elements.iter().enumerate().map(|(i, element)| element_patch(element, i)).collect()
            } else {
                e.record.rule = MERGED;
                let planes = sampled_planes(&e.elements, planes, count);
                let kept: HashSet<usize> = planes.iter().flatten().map(|&i| e.elements[i].triangle).collect();
                e.bundled_triangles = e
                    .elements
                    .iter()
                    .filter(|element| !kept.contains(&element.triangle))
                    .map(|element| element.triangle - e.first_triangle)
                    .collect();
                merged_patches(&e.elements, planes, count)
            };
            let sampled: f32 = e.patches.iter().flat_map(|p| &p.members).map(|&i| element_power(&e.elements[i])).sum();
            let all: f32 = e.elements.iter().map(element_power).sum();
            e.record.sampled_power_share = sampled / all;
            e.record.patches = e.patches.len();
            e.record.samples = sample_total(e.record.samples, PATCH_SAMPLES, e.patches.len());
        }
        EmitterSelection { emitters }
    }

    /// Whether the emission of `triangle` (of `material`) on `instance` is
    /// sampled as light, and so left out of the radiance cache.
    pub fn is_sampled(&self, instance: usize, material: u32, triangle: usize) -> bool {
        self.emitters.iter().any(|e| {
            e.instance == instance
                && e.material == material
                && e.record.samples > 0
                && !e.bundled_triangles.contains(&triangle)
        })
    }

    /// Every emitter, sampled or not, for `bake.json`.
    pub fn records(&self) -> Vec<EmitterRecord> {
        self.emitters.iter().map(|e| e.record.clone()).collect()
    }

    /// The light samples of the sampled emitters.
    pub fn lights(&self, texels: &TexelData, settings: &BakeSettings) -> Vec<PunctualLight> {
        if self.emitters.iter().all(|e| e.record.samples == 0) {
            return Vec::new();
        }
        let bvh = SceneBvh::new(texels);
        let mut rng = Pcg64::seed_from_u64(settings.seed ^ 0xE417_7E25);
        let mut lights = Vec::new();
        for emitter in self.emitters.iter().filter(|e| e.record.samples > 0) {
            let usefulness = usefulness(&bvh, &emitter.elements, &mut rng);
            let weights: Vec<f32> = emitter
                .patches
                .iter()
                .map(|patch| {
                    let power = |i: &usize| element_power(&emitter.elements[*i]);
                    let total: f32 = patch.members.iter().map(power).sum();
                    let useful = match patch.members[..] {
                        [only] => usefulness[only],
                        _ => patch.members.iter().map(|i| power(i) * usefulness[*i]).sum::<f32>() / total,
                    };
                    total * (useful + USEFULNESS_FLOOR)
                })
                .collect();
            let name = format!("{} emitter sample", emitter.record.node);
            let offset = texels.radius * 1e-4;
            lights.extend(patch_lights(
                &emitter.elements,
                &emitter.patches,
                &weights,
                (emitter.record.samples, PATCH_SAMPLES),
                (&name, offset),
                &uniform_on_triangle,
                &mut rng,
            ));
        }
        lights
    }
}

/// `count` samples on `patches` (of `elements`), at least `least` each,
/// shared by `weights`: the lights, named `name` and their number, each at
/// the point `place` puts on its element for two uniform numbers, lifted
/// `offset` off its patch's plane.
fn patch_lights(
    elements: &[Element],
    patches: &[Patch],
    weights: &[f32],
    (count, least): (u32, u32),
    (name, offset): (&str, f32),
    place: &dyn Fn(&Element, f32, f32) -> Vec3,
    rng: &mut Pcg64,
) -> Vec<PunctualLight> {
    let samples = allocate(weights, count, least, rng);
    samples
        .into_iter()
        .enumerate()
        .map(|(k, (chosen, weight, [r1, r2]))| {
            let patch = &patches[chosen];
            let (member, u) = match patch.members[..] {
                [only] => (only, r1),
                _ => member_by_power(elements, &patch.members, r1),
            };
            let point = place(&elements[member], u, r2);
            PunctualLight {
                name: format!("{name} {k}"),
                kind: LightKind::EmitterSample { patch: patch.shape, weight },
                intensity: patch.radiance,
                range: None,
                position: point + patch.normal * offset,
                direction: patch.normal,
            }
        })
        .collect()
}

/// A uniform point on `element`'s triangle for the numbers `u` and `v`.
fn uniform_on_triangle(element: &Element, u: f32, v: f32) -> Vec3 {
    let s = u.sqrt();
    mix(element.corners, [1.0 - s, s * (1.0 - v), s * v])
}

/// A square of a lit surface, its front: what [`sample_squares`] samples.
#[derive(Debug, Clone)]
pub struct SurfaceSquare {
    pub center: Vec3,
    pub normal: Vec3,
    pub side: f32,
    /// Its outgoing radiance, even over it.
    pub radiance: Vec3,
    /// Points on the surface it stands for, where its samples go: a square
    /// turned in its plane may reach past the surface into a wall beside
    /// it.
    pub points: Vec<Vec3>,
}

/// Two elements per square, numbered (as `triangle`) by their square.
fn square_elements(squares: &[SurfaceSquare]) -> Vec<Element> {
    squares
        .iter()
        .enumerate()
        .flat_map(|(i, square)| {
            let (t, b) = square.normal.any_orthonormal_pair();
            let (t, b) = (t * (0.5 * square.side), b * (0.5 * square.side));
            let c = square.center;
            let (p00, p10, p11, p01) = (c - t - b, c + t - b, c + t + b, c - t + b);
            let area = 0.5 * square.side * square.side;
            [[p00, p10, p11], [p00, p11, p01]].map(|corners| Element {
                corners,
                normal: square.normal,
                radiance: square.radiance,
                area,
                triangle: i,
            })
        })
        .collect()
}

/// The samples of a surface made of `squares`, `count` of them, as an
/// emitter's (module doc: planes, merged patches, samples by power, no
/// usefulness rays) in a scene of bounding radius `radius`: the lights,
/// named `name` and their number; per square, whether they stand for it
/// (those in planes too dim to sample are left out); and the patches.
pub fn sample_squares(
    squares: &[SurfaceSquare],
    count: u32,
    radius: f32,
    name: &str,
    rng: &mut Pcg64,
) -> (Vec<PunctualLight>, Vec<bool>, usize) {
    let elements = square_elements(squares);
    let count_usize = count as usize;
    let patches = if elements.len() <= count_usize {
        elements.iter().enumerate().map(|(i, element)| element_patch(element, i)).collect()
    } else {
        let planes = plane_groups(&elements, PLANE_TOLERANCE * radius);
        merged_patches(&elements, sampled_planes(&elements, &planes, count_usize), count_usize)
    };
    let mut sampled = vec![false; squares.len()];
    for &member in patches.iter().flat_map(|p| &p.members) {
        sampled[elements[member].triangle] = true;
    }
    let weights: Vec<f32> =
        patches.iter().map(|p| p.members.iter().map(|&i| element_power(&elements[i])).sum()).collect();
    if patches.is_empty() {
        return (Vec::new(), sampled, 0);
    }
    let on_surface = |element: &Element, _: f32, v: f32| {
        let points = &squares[element.triangle].points;
        points[((v * points.len() as f32) as usize).min(points.len() - 1)]
    };
    let lights = patch_lights(&elements, &patches, &weights, (count, 1), (name, radius * 1e-4), &on_surface, rng);
    (lights, sampled, patches.len())
}

fn element_power(element: &Element) -> f32 {
    element.area * luminance(element.radiance)
}

/// An element as a patch of its own.
fn element_patch(element: &Element, index: usize) -> Patch {
    Patch {
        shape: EmitterPatch::triangle(element.corners),
        normal: element.normal,
        radiance: element.radiance,
        members: vec![index],
    }
}

/// The elements, by index, grouped by the plane they lie in (normals that
/// agree to [`PLANE_TOLERANCE`], plane offsets within `tolerance`), each
/// plane with its power, the most powerful first.
fn plane_groups(elements: &[Element], tolerance: f32) -> Vec<(f32, Vec<usize>)> {
    let mut groups: HashMap<([i32; 3], i64), Vec<usize>> = HashMap::new();
    for (i, e) in elements.iter().enumerate() {
        let normal = (e.normal / PLANE_TOLERANCE).round().as_ivec3().to_array();
        let offset = (e.normal.dot(e.corners[0]) / tolerance).round() as i64;
        groups.entry((normal, offset)).or_default().push(i);
    }
    let power = |members: &[usize]| members.iter().map(|&i| element_power(&elements[i])).sum::<f32>();
    let mut planes: Vec<(f32, Vec<usize>)> = groups.into_values().map(|members| (power(&members), members)).collect();
    planes.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1[0].cmp(&b.1[0])));
    planes
}

/// The elements of the planes ([`plane_groups`]) that are sampled: at most
/// `count`, the most powerful, each with at least [`MIN_POWER_SHARE`] of
/// the elements' power; a triangle whose other side's plane is not sampled
/// is not sampled either.
fn sampled_planes(elements: &[Element], planes: &[(f32, Vec<usize>)], count: usize) -> Vec<Vec<usize>> {
    let total: f32 = elements.iter().map(element_power).sum();
    let (kept, left): (Vec<_>, Vec<_>) =
        planes.iter().enumerate().partition(|(rank, (p, _))| *rank < count && *p >= MIN_POWER_SHARE * total);
    let left: HashSet<usize> = left.iter().flat_map(|(_, (_, m))| m).map(|&i| elements[i].triangle).collect();
    kept.into_iter()
        .map(|(_, (_, members))| members.iter().copied().filter(|&i| !left.contains(&elements[i].triangle)).collect())
        .filter(|members: &Vec<usize>| !members.is_empty())
        .collect()
}

/// The member of `members` in whose stretch of their cumulative power the
/// stratified coordinate `r` falls, and where within it, in [0, 1).
fn member_by_power(elements: &[Element], members: &[usize], r: f32) -> (usize, f32) {
    let total: f32 = members.iter().map(|&i| element_power(&elements[i])).sum();
    let mut target = r * total;
    for &i in members {
        let power = element_power(&elements[i]);
        if target < power {
            return (i, (target / power).clamp(0.0, 1.0 - f32::EPSILON));
        }
        target -= power;
    }
    let last = *members.last().expect("a patch has members");
    (last, 1.0 - f32::EPSILON)
}

/// A merged patch over `members`, all in one plane, and its power ×
/// length over the share of its rectangle they fill, by which the next one
/// to split is chosen: see the module doc.
fn fit_patch(elements: &[Element], members: Vec<usize>) -> (Patch, f32) {
    let normal = elements[members[0]].normal;
    let (t, b) = normal.any_orthonormal_pair();
    let power: f32 = members.iter().map(|&i| element_power(&elements[i])).sum();
    let origin = members.iter().map(|&i| elements[i].corners[0] * (element_power(&elements[i]) / power)).sum::<Vec3>();
    let brightest = members.iter().map(|&i| luminance(elements[i].radiance)).fold(0.0f32, f32::max);
    let points: Vec<Vec2> = members
        .iter()
        .filter(|&&i| luminance(elements[i].radiance) >= BRIGHT_SHARE * brightest)
        .flat_map(|&i| elements[i].corners)
        .map(|c| Vec2::new((c - origin).dot(t), (c - origin).dot(b)))
        .collect();
    let (corner, along, size) = smallest_rectangle(&points);
    let world = |v: Vec2| t * v.x + b * v.y;
    let corner = origin + world(corner);
    let shape = EmitterPatch {
        corners: [corner, corner + world(along) * size.x, corner + world(along.perp()) * size.y],
        parallelogram: true,
    };
    let emitted: Vec3 = members.iter().map(|&i| elements[i].radiance * elements[i].area).sum();
    let radiance = emitted / shape.area().max(f32::MIN_POSITIVE);
    let filled = members.iter().map(|&i| elements[i].area).sum::<f32>() / shape.area().max(f32::MIN_POSITIVE);
    (Patch { shape, normal, radiance, members }, power * size.max_element() / filled.clamp(MIN_FILL, 1.0))
}

/// The rectangle of least area around `points`: its corner, the unit
/// direction of its first side, and its size along that side and the
/// perpendicular one. One of its sides lies along an edge of the points'
/// convex hull (rotating calipers), so a strip gets a rectangle along its
/// own edges, however it lies in the plane, and never reaches past them.
fn smallest_rectangle(points: &[Vec2]) -> (Vec2, Vec2, Vec2) {
    let hull = convex_hull(points);
    let mut best = (Vec2::ZERO, Vec2::X, Vec2::ZERO, f32::INFINITY);
    for k in 0..hull.len() {
        let Some(along) = (hull[(k + 1) % hull.len()] - hull[k]).try_normalize() else {
            continue;
        };
        let frame = |p: Vec2| Vec2::new(p.dot(along), p.dot(along.perp()));
        let (lo, hi) =
            hull.iter().fold((Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)), |(lo, hi), &p| {
                (lo.min(frame(p)), hi.max(frame(p)))
            });
        let size = hi - lo;
        if size.x * size.y < best.3 {
            best = (along * lo.x + along.perp() * lo.y, along, size, size.x * size.y);
        }
    }
    (best.0, best.1, best.2)
}

/// The convex hull of `points`, counter-clockwise (Andrew's monotone chain).
fn convex_hull(points: &[Vec2]) -> Vec<Vec2> {
    let mut sorted = points.to_vec();
    sorted.sort_by(|p, q| p.x.total_cmp(&q.x).then(p.y.total_cmp(&q.y)));
    sorted.dedup();
    if sorted.len() < 3 {
        return sorted;
    }
    let turns_left = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp_dot(b - o) > 0.0;
    let reversed: Vec<Vec2> = sorted.iter().rev().copied().collect();
    let mut hull: Vec<Vec2> = Vec::with_capacity(2 * sorted.len());
    // The lower chain, then the upper, each without its last point (the
    // other's first).
    for chain in [sorted, reversed] {
        let start = hull.len();
        for p in chain {
            while hull.len() >= start + 2 && !turns_left(hull[hull.len() - 2], hull[hull.len() - 1], p) {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// The elements of each plane merged into `count` patches in all (at least
/// one per plane), by splitting the one of most power × length over its
/// fill in two at the power median of its elements along the side or the
/// diagonal of its rectangle that leaves the two halves' rectangles the
/// least area.
fn merged_patches(elements: &[Element], planes: Vec<Vec<usize>>, count: usize) -> Vec<Patch> {
    let mut patches: Vec<(Patch, f32)> = planes.into_iter().map(|members| fit_patch(elements, members)).collect();
    while patches.len() < count {
        let Some(widest) = patches
            .iter()
            .enumerate()
            .filter(|(_, (p, _))| p.members.len() > 1)
            .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .map(|(i, _)| i)
        else {
            break;
        };
        let (patch, _) = patches.swap_remove(widest);
        let [corner, a, b] = patch.shape.corners;
        // Along either side, or either diagonal: an L-shaped piece's
        // least rectangle lies along its hypotenuse, and its arms along
        // the rectangle's diagonals.
        let (a, b) = (a - corner, b - corner);
        let halves = [a, b, a + b, a - b].map(|side| split_at_median(elements, &patch.members, side));
        let area = |h: &[(Patch, f32); 2]| h[0].0.shape.area() + h[1].0.shape.area();
        let [first, second] = halves.into_iter().min_by(|x, y| area(x).total_cmp(&area(y))).expect("two sides");
        patches.push(first);
        patches.push(second);
    }
    patches.into_iter().map(|(patch, _)| patch).collect()
}

/// `members` cut in two at the power median of their elements along
/// `side`, each half a patch.
fn split_at_median(elements: &[Element], members: &[usize], side: Vec3) -> [(Patch, f32); 2] {
    let position = |i: usize| (elements[i].corners.iter().sum::<Vec3>() / 3.0).dot(side);
    let mut members = members.to_vec();
    members.sort_by(|&x, &y| position(x).total_cmp(&position(y)));
    let half = 0.5 * members.iter().map(|&i| element_power(&elements[i])).sum::<f32>();
    let mut cumulative = 0.0;
    let cut = members
        .iter()
        .position(|&i| {
            cumulative += element_power(&elements[i]);
            cumulative >= half
        })
        .map_or(1, |k| k + 1)
        .clamp(1, members.len() - 1);
    let second = members.split_off(cut);
    [fit_patch(elements, members), fit_patch(elements, second)]
}

/// How many samples `allocate` places for `count` asked of `patches` at
/// least `least` each: what `bake.json` reports is what is traced.
fn sample_total(count: u32, least: u32, patches: usize) -> u32 {
    count.max(least * patches as u32)
}

/// The samples of one emitter, `count` of them, or `least` per patch where
/// that is more: for each, its patch, the share of the patch's light it
/// carries, and the two coordinates of its point in [0, 1)². Every patch
/// gets its share of `count` by weight and at least `least` (at least one,
/// so that no patch is missed by the receivers beside it).
///
/// A patch's k points are a randomly shifted lattice, (j/k, j/φ) for
/// j < k, shifted mod 1 by one random pair per patch: each point is
/// uniform, so a patch's light stays unbiased, and together they are
/// spread over both coordinates, where points stratified in the first
/// alone could fall in a line along the second: a shadow edge across
/// the patch then met them all at once (the samples' hard shadows average
/// into the penumbra).
fn allocate(weights: &[f32], count: u32, least: u32, rng: &mut Pcg64) -> Vec<(usize, f32, [f32; 2])> {
    let count = sample_total(count, least, weights.len());
    let total: f32 = weights.iter().sum();
    let shares: Vec<f32> = weights.iter().map(|w| w / total * count as f32).collect();
    let mut per_element: Vec<u32> = shares.iter().map(|s| (s.floor() as u32).max(least)).collect();
    // The ones the minimum added come off the elements with most.
    while per_element.iter().sum::<u32>() > count {
        if let Some(most) = per_element.iter_mut().filter(|k| **k > least).max_by_key(|k| **k) {
            *most -= 1;
        }
    }
    let left = count.saturating_sub(per_element.iter().sum());
    let mut by_remainder: Vec<usize> = (0..shares.len()).collect();
    by_remainder.sort_by(|&a, &b| (shares[b] - shares[b].floor()).total_cmp(&(shares[a] - shares[a].floor())));
    for &e in by_remainder.iter().cycle().take(left as usize) {
        per_element[e] += 1;
    }
    let mut samples = Vec::with_capacity(count as usize);
    for (e, &k) in per_element.iter().enumerate() {
        let shift: [f32; 2] = [rng.random(), rng.random()];
        samples.extend((0..k).map(|j| {
            let lattice = [j as f32 / k as f32, (j as f32 * INVERSE_GOLDEN_RATIO).fract()];
            (e, 1.0 / k as f32, [0, 1].map(|c| (lattice[c] + shift[c]).fract()))
        }));
    }
    samples
}

/// Per element, the share of cosine rays from its triangle's centre, on its
/// side, that meet the front of a surface (or either side of a two-sided
/// one). Measured once per triangle and side.
fn usefulness(bvh: &SceneBvh, elements: &[Element], rng: &mut Pcg64) -> Vec<f32> {
    let mut by_side: HashMap<(usize, bool), f32> = HashMap::new();
    elements
        .iter()
        .map(|e| {
            let key = (e.triangle, e.normal.dot(bvh.face_normal(e.triangle)) >= 0.0);
            *by_side.entry(key).or_insert_with(|| {
                let t = &bvh.texels.indices[e.triangle * 3..e.triangle * 3 + 3];
                let centre =
                    t.iter().map(|&v| Vec3::from(bvh.texels.vertices[v as usize].position)).sum::<Vec3>() / 3.0;
                let origin = centre + e.normal * (bvh.epsilon * 10.0);
                let hits = (0..USEFULNESS_RAYS)
                    .filter(|_| {
                        let d = cosine_direction(e.normal, rng);
                        bvh.first_hit(origin, d, f32::INFINITY).is_some_and(|hit| bvh.meets_surface(hit.triangle, d))
                    })
                    .count();
                hits as f32 / USEFULNESS_RAYS as f32
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_element_gets_its_share_and_at_least_the_least() {
        let mut rng = Pcg64::seed_from_u64(7);
        let weights = [10.0, 0.01, 5.0, 0.2];
        for (count, least, expected) in [(16, 1, 16), (16, 4, 16), (8, 4, 16), (16, 3, 16)] {
            let samples = allocate(&weights, count, least, &mut rng);
            assert_eq!(samples.len(), expected, "{count} samples, at least {least} each");
            for element in 0..weights.len() {
                let on_it = samples.iter().filter(|s| s.0 == element);
                let carried: f32 = on_it.clone().map(|s| s.1).sum();
                assert!((carried - 1.0).abs() < 1e-5, "element {element} carries {carried} of its light");
                assert!(on_it.count() >= least as usize, "element {element}: fewer than {least} samples");
            }
            assert!(samples.iter().all(|s| s.2.iter().all(|x| (0.0..1.0).contains(x))));
        }
    }

    #[test]
    fn a_patch_s_points_spread_over_both_coordinates() {
        let mut rng = Pcg64::seed_from_u64(11);
        let weights = [1.0, 2.0, 4.0, 8.0];
        let samples = allocate(&weights, 60, 4, &mut rng);
        for patch in 0..weights.len() {
            let points: Vec<[f32; 2]> = samples.iter().filter(|s| s.0 == patch).map(|s| s.2).collect();
            let k = points.len();
            // The first coordinate: one point in each of k strata.
            let mut strata: Vec<usize> = points.iter().map(|p| (p[0] * k as f32) as usize).collect();
            strata.sort_unstable();
            strata.dedup();
            assert_eq!(strata.len(), k, "patch {patch}: {k} points share first-coordinate strata");
            // The second: no gap (around the circle) of 2/k or more, where
            // k uniform points leave one of about ln(k)/k.
            let mut v: Vec<f32> = points.iter().map(|p| p[1]).collect();
            v.sort_by(f32::total_cmp);
            let widest = v.windows(2).map(|w| w[1] - w[0]).fold(1.0 - v[k - 1] + v[0], f32::max);
            assert!(widest < 2.0 / k as f32, "patch {patch}: a gap of {widest} among {k} points");
        }
    }

    /// A strip of `n` unit-radiance squares along x at height y, facing
    /// down, two elements each; `first` numbers its triangles.
    fn strip(n: usize, y: f32, radiance: f32, first: usize) -> Vec<Element> {
        (0..n)
            .flat_map(|i| {
                let (x0, x1) = (i as f32 * 0.01, (i + 1) as f32 * 0.01);
                let corners = [
                    [Vec3::new(x0, y, 0.0), Vec3::new(x1, y, 0.0), Vec3::new(x1, y, 0.01)],
                    [Vec3::new(x0, y, 0.0), Vec3::new(x1, y, 0.01), Vec3::new(x0, y, 0.01)],
                ];
                corners.into_iter().enumerate().map(move |(k, corners)| Element {
                    corners,
                    normal: Vec3::NEG_Y,
                    radiance: Vec3::splat(radiance),
                    area: 0.5e-4,
                    triangle: first + 2 * i + k,
                })
            })
            .collect()
    }

    #[test]
    fn merged_patches_keep_the_power_of_their_planes_and_drop_faint_planes() {
        let mut elements = strip(100, 1.0, 1.0, 0);
        elements.extend(strip(100, 2.0, 0.5, 200));
        elements.extend(strip(10, 3.0, 0.1, 400));
        let planes = sampled_planes(&elements, &plane_groups(&elements, 1e-4), 8);
        // The third strip carries 0.1 / 15.1 of the power: under 1%.
        assert_eq!(planes.len(), 2);
        assert!(planes.iter().flatten().all(|&i| elements[i].triangle < 400));
        let patches = merged_patches(&elements, planes, 8);
        assert_eq!(patches.len(), 8);
        for y in [1.0, 2.0] {
            let of_plane: Vec<&Patch> = patches.iter().filter(|p| (p.shape.corners[0].y - y).abs() < 1e-4).collect();
            let power: f32 = of_plane.iter().map(|p| luminance(p.radiance) * p.shape.area()).sum();
            let elements_power: f32 = elements.iter().filter(|e| e.corners[0].y == y).map(element_power).sum();
            assert!((power - elements_power).abs() < 1e-3 * elements_power, "plane {y}: {power} vs {elements_power}");
            // The patches cover the strip, 1 m × 1 cm, overlapping only
            // where a cut parts the two triangles of a square (by one
            // square at most, 1% of the strip, per cut).
            let area: f32 = of_plane.iter().map(|p| p.shape.area()).sum();
            let cuts = (of_plane.len() - 1) as f32;
            assert!(area > 0.01 * (1.0 - 1e-4) && area < 0.01 * (1.0 + 0.01 * cuts), "plane {y}: area {area}");
        }
    }

    #[test]
    fn a_merged_patch_bounds_its_bright_elements_and_keeps_the_halo_s_power() {
        let mut elements = strip(100, 1.0, 1.0, 0);
        // A faint halo beside the strip, a thousandth as bright.
        elements.extend(strip(100, 1.0, 1e-3, 200).into_iter().map(|mut e| {
            e.corners = e.corners.map(|c| c + Vec3::Z * 0.01);
            e
        }));
        let (patch, _) = fit_patch(&elements, (0..elements.len()).collect());
        assert!((patch.shape.area() - 0.01).abs() < 1e-5, "area {}", patch.shape.area());
        let power = luminance(patch.radiance) * patch.shape.area();
        let elements_power: f32 = elements.iter().map(element_power).sum();
        assert!((power - elements_power).abs() < 1e-4 * elements_power, "{power} vs {elements_power}");
    }

    #[test]
    fn the_smallest_rectangle_of_a_turned_strip_is_the_strip() {
        let (along, across) = (Vec2::from_angle(0.3), Vec2::from_angle(0.3).perp());
        let mut rng = Pcg64::seed_from_u64(3);
        let mut points: Vec<Vec2> =
            [(0.0, 0.0), (2.0, 0.0), (2.0, 0.05), (0.0, 0.05)].iter().map(|&(x, y)| along * x + across * y).collect();
        points.extend((0..200).map(|_| along * (2.0 * rng.random::<f32>()) + across * (0.05 * rng.random::<f32>())));
        let (corner, side, size) = smallest_rectangle(&points);
        assert!((size.x * size.y - 0.1).abs() < 1e-5, "area {}", size.x * size.y);
        assert!(side.dot(along).abs() > 1.0 - 1e-5 || side.dot(across).abs() > 1.0 - 1e-5, "side {side}");
        let far = corner + side * size.x + side.perp() * size.y;
        let extent = |p: Vec2| (p.dot(along), p.dot(across));
        let ((x0, y0), (x1, y1)) = (extent(corner), extent(far));
        assert!(x0.min(x1).abs() < 1e-5 && (x0.max(x1) - 2.0).abs() < 1e-5 && y0.min(y1).abs() < 1e-5);
    }

    #[test]
    fn sub_triangles_tile_the_triangle() {
        for n in [1, 2, 8] {
            let parts = sub_triangles(n);
            assert_eq!(parts.len() as u32, n * n);
            let area = |b: &[[f32; 3]; 3]| {
                let p = b.map(|w| Vec2::new(w[1], w[2]));
                0.5 * (p[1] - p[0]).perp_dot(p[2] - p[0]).abs()
            };
            let total: f32 = parts.iter().map(area).sum();
            assert!((total - 0.5).abs() < 1e-5);
        }
    }

    /// `n` squares of side `side` along `along` from `start`, facing down.
    fn row(start: Vec3, along: Vec3, n: usize, side: f32) -> Vec<SurfaceSquare> {
        (0..n)
            .map(|i| {
                let center = start + along * (side * (i as f32 + 0.5));
                SurfaceSquare { center, normal: Vec3::NEG_Y, side, radiance: Vec3::ONE, points: vec![center] }
            })
            .collect()
    }

    #[test]
    fn a_ring_of_squares_becomes_strips_whose_samples_carry_its_power() {
        // A 10 cm strip along the four sides of a 4 m square, in one plane.
        let side = 0.1;
        let mut squares = row(Vec3::new(0.0, 2.0, 0.05), Vec3::X, 40, side);
        squares.extend(row(Vec3::new(0.0, 2.0, 3.95), Vec3::X, 40, side));
        squares.extend(row(Vec3::new(0.05, 2.0, 0.1), Vec3::Z, 38, side));
        squares.extend(row(Vec3::new(3.95, 2.0, 0.1), Vec3::Z, 38, side));
        let elements = square_elements(&squares);
        let planes = sampled_planes(&elements, &plane_groups(&elements, 1e-3), 8);
        for patch in merged_patches(&elements, planes, 8) {
            let filled: f32 = patch.members.iter().map(|&i| elements[i].area).sum::<f32>() / patch.shape.area();
            assert!(filled > 0.5, "a patch of {} m² is {filled} filled", patch.shape.area());
        }
        let mut rng = Pcg64::seed_from_u64(5);
        let (lights, sampled, patches) = sample_squares(&squares, 8, 4.0, "ring", &mut rng);
        assert_eq!((lights.len(), patches), (8, 8));
        assert!(sampled.iter().all(|&s| s));
        let carried: f32 = lights
            .iter()
            .map(|l| match l.kind {
                LightKind::EmitterSample { patch, weight } => weight * luminance(l.intensity) * patch.area(),
                _ => 0.0,
            })
            .sum();
        let power = squares.len() as f32 * side * side;
        assert!((carried - power).abs() < 1e-3 * power, "the samples carry {carried} of {power}");
        for light in &lights {
            let on = squares.iter().any(|s| (light.position - s.points[0] - Vec3::NEG_Y * 4e-4).length() < 1e-5);
            assert!(on, "{} lies on no square's point", light.position);
        }
    }
}
