//! Split bakes: one part of the scene at full resolution while the rest
//! carries low-resolution stand-ins, as the seed talk's "split bake with
//! LOD" and "partial re-bake" do.
//!
//! A bake with a region gives every lightmapped instance a
//! [`LightmapRole`]:
//! - **baked**: in the region (`--region MIN:MAX`: its bounds intersect
//!   the box; `--only`: named), at full resolution, and the only
//!   lightmaps written;
//! - **proxy**: outside it, laid out at `--proxy-scale` of its resolution
//!   per side and baked along, so that the region sees its surroundings
//!   lit by the same bounces at a sixteenth of the texels;
//! - **frozen** (with `--previous DIR`): outside it, and its lightmap is the
//!   previous bake's, held fixed. Its receivers emit `ρ/π·E_previous`
//!   (plus their own emission) and reflect nothing more, since the previous
//!   irradiance already holds every bounce: the region's light meets them
//!   and comes back as it did in the previous bake. What that cannot
//!   update: shadows and light that a moved object casts onto frozen
//!   surfaces, and light reflected by frozen surfaces' glossy lobes.
//! - **neighbour** (with `--previous`): a frozen instance whose box touches
//!   a region instance's box (within 0.1% of the scene's diagonal) is baked
//!   along at full resolution instead, but not written: a moved object's
//!   contact shadow on the floor it stands on is then what its own
//!   lightmap sees (with the floor frozen, the object's base read 46%
//!   too bright in `tests/split_bake.rs`).
//!
//! Meshes without lightmaps stay receivers per vertex, baked along.
//!
//! [`partition`] cuts a scene into regions that each fit a memory budget:
//! instances split by the median of their centres along the longest side of
//! their box, weighed by their texels, into 2, 3, 4, 6, 8, … regions until
//! every region's memory plan
//! (its own lightmaps at full resolution, the rest as proxies) fits.

use std::collections::HashMap;
use std::path::PathBuf;

use glam::Vec3;
use serde::Serialize;

use crate::bake::memory::{MemoryPlan, MIB};
use crate::bake::settings::BakeSettings;
use crate::bake::texels::TexelData;
use crate::error::{BakeError, Result};
use crate::scene::{bounds_of, Scene};

/// Automatic regions stop doubling here.
const MAX_AUTO_REGIONS: usize = 256;

/// The default side scale of proxy lightmaps.
pub const DEFAULT_PROXY_SCALE: f32 = 0.25;

/// The smallest side a proxy lightmap gets.
pub const MIN_PROXY_RESOLUTION: u32 = 4;

/// What a bake does with one lightmapped instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LightmapRole {
    Baked,
    Proxy,
    Frozen,
    /// A partial re-bake's frozen lightmap that touches the region, baked
    /// along at full resolution but not written.
    Neighbour,
}

/// Which part of the scene a bake bakes at full resolution.
#[derive(Debug, Clone, PartialEq)]
pub enum RegionSpec {
    /// Instances whose world bounds intersect the box.
    Box { min: Vec3, max: Vec3 },
    /// Instances by node name, or `#N` for the N-th instance (as
    /// `bake.json` numbers them).
    Nodes(Vec<String>),
}

/// One previous lightmap, held fixed.
#[derive(Debug, Clone)]
pub struct FrozenLightmap {
    pub width: u32,
    pub height: u32,
    /// Irradiance per texel, row-major, row 0 at v = 0.
    pub irradiance: Vec<Vec3>,
}

impl FrozenLightmap {
    /// The mean irradiance over the previous texels that the texel `(x, y)`
    /// of a `width` × `height` grid covers (the previous maps are dilated,
    /// so texels outside the charts hold their neighbours' light).
    pub fn box_filtered(&self, x: u32, y: u32, width: u32, height: u32) -> Vec3 {
        let span = |i: u32, n: u32, m: u32| {
            let lo = (i as u64 * m as u64 / n as u64) as u32;
            let hi = (((i as u64 + 1) * m as u64).div_ceil(n as u64) as u32).max(lo + 1).min(m);
            lo..hi
        };
        let (xs, ys) = (span(x, width, self.width), span(y, height, self.height));
        let mut sum = Vec3::ZERO;
        let mut count = 0u32;
        for py in ys {
            for px in xs.clone() {
                sum += self.irradiance[(py * self.width + px) as usize];
                count += 1;
            }
        }
        sum / count.max(1) as f32
    }
}

/// The previous bake a partial re-bake freezes: its lightmaps by instance.
#[derive(Debug, Clone, Default)]
pub struct FrozenCache {
    pub dir: PathBuf,
    pub lightmaps: HashMap<usize, FrozenLightmap>,
}

impl FrozenCache {
    /// The lightmaps of the bake written in `dir`.
    pub fn load(scene: &Scene, dir: &std::path::Path) -> Result<Self> {
        let lightmaps = crate::output::read_lightmaps(scene, dir, "--previous")?
            .into_iter()
            .map(|l| {
                let irradiance = l.rgba.iter().map(|t| Vec3::new(t[0], t[1], t[2])).collect();
                (l.instance, FrozenLightmap { width: l.width, height: l.height, irradiance })
            })
            .collect();
        Ok(FrozenCache { dir: dir.to_owned(), lightmaps })
    }
}

/// The split of a bake, as `bake.json` records it.
#[derive(Debug, Clone, Serialize)]
pub struct RegionReport {
    /// The nodes baked at full resolution (and written).
    pub baked: Vec<String>,
    /// Nodes laid out at `proxy_scale` and baked along.
    pub proxies: Vec<String>,
    /// Nodes whose previous lightmaps were the frozen radiance cache.
    pub frozen: Vec<String>,
    /// Frozen nodes touching the region, baked along at full resolution
    /// (not written).
    pub neighbours: Vec<String>,
    pub proxy_scale: f32,
    /// The previous bake the frozen lightmaps came from.
    pub previous: Option<String>,
}

impl RegionReport {
    /// What a partial re-bake cannot update, when it froze anything.
    pub fn partial_warning(&self) -> Option<String> {
        let kept: Vec<&str> = self.frozen.iter().chain(&self.neighbours).map(String::as_str).collect();
        (!kept.is_empty()).then(|| {
            format!(
                "partial re-bake: {} node(s) keep their previous lightmaps ({}{}); the shadows and light that the \
                 re-baked nodes now cast or reflect onto them, and glossy reflections off them, are not updated: \
                 re-bake those nodes too where that matters",
                kept.len(),
                kept.iter().take(4).copied().collect::<Vec<_>>().join(", "),
                if kept.len() > 4 { ", …" } else { "" }
            )
        })
    }
}

/// What `bake.json` records of a split bake.
pub fn region_report(scene: &Scene, texels: &TexelData, settings: &BakeSettings) -> RegionReport {
    let names = |role: LightmapRole| {
        texels
            .lightmaps
            .iter()
            .filter(|l| l.role == role)
            .map(|l| scene.instances[l.instance].node_name.clone())
            .collect::<Vec<_>>()
    };
    RegionReport {
        baked: names(LightmapRole::Baked),
        proxies: names(LightmapRole::Proxy),
        frozen: names(LightmapRole::Frozen),
        neighbours: names(LightmapRole::Neighbour),
        proxy_scale: settings.proxy_scale,
        previous: settings.frozen.as_ref().map(|f| f.dir.display().to_string()),
    }
}

/// One region of an automatic split: the instances it bakes.
#[derive(Debug, Clone, Serialize)]
pub struct Region {
    /// Instance indices, in scene order.
    pub instances: Vec<usize>,
    /// Their world box.
    pub min: [f32; 3],
    pub max: [f32; 3],
    /// The device memory its bake plans.
    pub device_local_bytes: u64,
}

impl Region {
    /// The `--only` list that names this region's instances.
    pub fn only(&self) -> Vec<String> {
        self.instances.iter().map(|k| format!("#{k}")).collect()
    }

    /// `base` restricted to this region, the `index`-th: the irradiance
    /// volume, which every region's bundles could gather, is gathered by
    /// the first only, and each region keeps its checkpoint apart.
    pub fn settings(&self, base: &BakeSettings, index: usize) -> BakeSettings {
        BakeSettings {
            region: Some(RegionSpec::Nodes(self.only())),
            volume: if index == 0 { base.volume.clone() } else { None },
            checkpoint: base.checkpoint.as_ref().map(|c| crate::bake::checkpoint::CheckpointSettings {
                dir: c.dir.join(format!("region-{index:03}")),
                ..c.clone()
            }),
            ..base.clone()
        }
    }
}

/// The regions a scene too large for its budget is baked in.
#[derive(Debug, Clone, Serialize)]
pub struct RegionPlan {
    pub regions: Vec<Region>,
    /// The memory plan of the region that needs the most device memory.
    pub largest: MemoryPlan,
}

/// Splits `scene` into the fewest regions (2, 3, 4, 6, 8, 12, …) whose
/// memory plans, as `plan_of` computes them for a region's settings, each
/// fit `settings.vram_budget_mib` (or, without one, come to `count`
/// regions when `count` is given); `weights` is each instance's texels.
pub fn plan_regions(
    scene: &Scene,
    settings: &BakeSettings,
    weights: &[f64],
    count: Option<usize>,
    plan_of: impl Fn(&BakeSettings) -> Result<MemoryPlan>,
) -> Result<RegionPlan> {
    let lightmapped = scene.instances.iter().filter(|i| i.lightmap_uv.is_some()).count();
    if lightmapped == 0 {
        return Err(crate::bake::texels::nothing_to_bake(scene));
    }
    let mut last_problem = String::new();
    // 2, 3, 4, 6, 8, 12, 16, …: at most 1.5 times the fewest that fit.
    let mut counts: Vec<usize> = match count {
        Some(n) => vec![n.clamp(1, lightmapped.max(1))],
        None => std::iter::successors(Some(2usize), |&n| Some(if n.is_power_of_two() { n + n / 2 } else { n / 3 * 4 }))
            .take_while(|&n| n <= MAX_AUTO_REGIONS)
            .collect(),
    };
    counts.dedup();
    for count in counts {
        let parts = partition(scene, &|k| weights[k], count);
        let mut regions = Vec::new();
        let mut largest: Option<MemoryPlan> = None;
        let mut fits = true;
        for instances in parts {
            let (min, max) = bounds_of(instances.iter().flat_map(|&k| <[Vec3; 2]>::from(instance_bounds(scene, k))));
            let mut region = Region { instances, min: min.to_array(), max: max.to_array(), device_local_bytes: 0 };
            let plan = plan_of(&region.settings(settings, regions.len()))?;
            region.device_local_bytes = plan.device_local_bytes;
            if let Err(BakeError::InvalidSetting { problem, .. }) = plan.check(settings.vram_budget_mib, None) {
                fits = false;
                last_problem = problem;
                break;
            }
            if largest.as_ref().is_none_or(|l| l.device_local_bytes < plan.device_local_bytes) {
                largest = Some(plan);
            }
            regions.push(region);
        }
        if fits {
            if let Some(largest) = largest {
                return Ok(RegionPlan { regions, largest });
            }
        }
        if count >= lightmapped {
            break;
        }
    }
    Err(BakeError::InvalidSetting {
        setting: "--vram-budget-mib",
        problem: format!(
            "even a region of one lightmap does not fit {} MiB ({last_problem}); raise the budget, lower \
             --fragment-pool-mib or --proxy-scale",
            settings.vram_budget_mib.unwrap_or(0) * MIB / MIB
        ),
    })
}

/// Finds the instance a `--only` entry names.
fn named_instance(scene: &Scene, name: &str) -> Result<usize> {
    let unknown = |problem: String| BakeError::InvalidSetting { setting: "--only", problem };
    if let Some(index) = name.strip_prefix('#') {
        let index: usize = index.parse().map_err(|_| unknown(format!("'{name}' is not #N, an instance number")))?;
        return (index < scene.instances.len())
            .then_some(index)
            .ok_or_else(|| unknown(format!("'{name}': the scene has {} mesh instances", scene.instances.len())));
    }
    let matches: Vec<usize> =
        scene.instances.iter().enumerate().filter(|(_, i)| i.node_name == name).map(|(k, _)| k).collect();
    match matches[..] {
        [one] => Ok(one),
        [] => Err(unknown(format!("{}: no node is named '{name}'", scene.path.display()))),
        _ => Err(unknown(format!(
            "{}: {} nodes are named '{name}'; name them by number: {}",
            scene.path.display(),
            matches.len(),
            matches.iter().map(|m| format!("#{m}")).collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// World bounds of one instance.
pub fn instance_bounds(scene: &Scene, instance: usize) -> (Vec3, Vec3) {
    bounds_of(scene.instances[instance].positions.iter().copied())
}

/// Every instance's role under `region` (all baked without one), frozen
/// where `frozen` holds its previous lightmap.
pub fn roles(scene: &Scene, region: Option<&RegionSpec>, frozen: Option<&FrozenCache>) -> Result<Vec<LightmapRole>> {
    let Some(region) = region else {
        return Ok(vec![LightmapRole::Baked; scene.instances.len()]);
    };
    let mut inside = vec![false; scene.instances.len()];
    match region {
        RegionSpec::Box { min, max } => {
            for (k, flag) in inside.iter_mut().enumerate() {
                let (lo, hi) = instance_bounds(scene, k);
                *flag = lo.cmple(*max).all() && hi.cmpge(*min).all();
            }
        }
        RegionSpec::Nodes(names) => {
            for name in names {
                inside[named_instance(scene, name)?] = true;
            }
        }
    }
    let lightmapped = |k: usize| scene.instances[k].lightmap_uv.is_some();
    if !(0..scene.instances.len()).any(|k| inside[k] && lightmapped(k)) {
        return Err(BakeError::InvalidSetting {
            setting: "--region/--only",
            problem: format!("{}: no instance with a lightmap lies in the region", scene.path.display()),
        });
    }
    let bounds: Vec<(Vec3, Vec3)> = (0..scene.instances.len()).map(|k| instance_bounds(scene, k)).collect();
    let (lo, hi) = scene.bounds();
    let touch = 1e-3 * (hi - lo).length();
    let touches_region = |k: usize| {
        let (a, b) = bounds[k];
        (0..bounds.len()).any(|r| {
            inside[r]
                && (a - Vec3::splat(touch)).cmple(bounds[r].1).all()
                && (b + Vec3::splat(touch)).cmpge(bounds[r].0).all()
        })
    };
    Ok((0..scene.instances.len())
        .map(|k| match (inside[k], frozen.is_some_and(|f| f.lightmaps.contains_key(&k))) {
            (true, _) => LightmapRole::Baked,
            (false, true) if touches_region(k) => LightmapRole::Neighbour,
            (false, true) => LightmapRole::Frozen,
            (false, false) => LightmapRole::Proxy,
        })
        .collect())
}

/// The lightmapped instances of `scene` in `count` regions of about equal
/// texels (`weight` per instance), split recursively at the weighted
/// median of their centres along the longest side of their box. Each
/// region lists its instances in scene order.
pub fn partition(scene: &Scene, weight: &dyn Fn(usize) -> f64, count: usize) -> Vec<Vec<usize>> {
    let centres: Vec<(usize, Vec3)> = (0..scene.instances.len())
        .filter(|&k| scene.instances[k].lightmap_uv.is_some())
        .map(|k| {
            let (lo, hi) = instance_bounds(scene, k);
            (k, (lo + hi) * 0.5)
        })
        .collect();
    let mut regions = Vec::new();
    split(centres, weight, count.max(1), &mut regions);
    for region in &mut regions {
        region.sort_unstable();
    }
    regions.retain(|r| !r.is_empty());
    regions
}

fn split(mut items: Vec<(usize, Vec3)>, weight: &dyn Fn(usize) -> f64, count: usize, out: &mut Vec<Vec<usize>>) {
    if count <= 1 || items.len() <= 1 {
        out.push(items.into_iter().map(|(k, _)| k).collect());
        return;
    }
    let (lo, hi) = bounds_of(items.iter().map(|i| i.1));
    let axis = (hi - lo).max_position();
    items.sort_by(|a, b| a.1[axis].total_cmp(&b.1[axis]).then(a.0.cmp(&b.0)));
    let left_count = count / 2;
    let total: f64 = items.iter().map(|i| weight(i.0)).sum();
    let target = total * left_count as f64 / count as f64;
    let mut seen = 0.0;
    let mut cut = items.len() - 1;
    for (n, item) in items.iter().enumerate() {
        seen += weight(item.0);
        if seen >= target {
            // The item that crosses the target goes to whichever side it
            // leaves nearer.
            cut = if seen - target > weight(item.0) / 2.0 { n } else { n + 1 };
            break;
        }
    }
    let cut = cut.clamp(1, items.len() - 1);
    let right = items.split_off(cut);
    split(items, weight, left_count, out);
    split(right, weight, count - left_count, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_coarse_texel_averages_the_previous_texels_it_covers() {
        let irradiance = (0..16).map(|i| Vec3::splat(i as f32)).collect();
        let previous = FrozenLightmap { width: 4, height: 4, irradiance };
        // Texel (1, 0) of a 2 × 2 grid covers previous texels x 2..4, y 0..2.
        assert_eq!(previous.box_filtered(1, 0, 2, 2), Vec3::splat((2.0 + 3.0 + 6.0 + 7.0) / 4.0));
        // A finer grid reads the one texel under it.
        assert_eq!(previous.box_filtered(5, 7, 8, 8), Vec3::splat(14.0));
    }
}
