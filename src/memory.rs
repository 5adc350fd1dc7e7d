//! The memory plan: every buffer a bake allocates, sized before any GPU
//! work, so that a bake that cannot fit says so up front, and names the
//! setting to change, instead of failing halfway or overflowing silently.

use serde::Serialize;

use crate::error::{BakeError, Result};
use crate::gpu::{shared, DeviceInfo};
use crate::texels::TexelData;

pub const MIB: u64 = 1 << 20;

/// One buffer of the plan.
#[derive(Debug, Clone, Serialize)]
pub struct MemoryEntry {
    pub name: &'static str,
    pub category: &'static str,
    pub bytes: u64,
    /// Device-local (true) or host-visible (false).
    pub device_local: bool,
}

/// Every buffer a bake allocates, with its size.
#[derive(Debug, Clone, Serialize)]
pub struct MemoryPlan {
    pub entries: Vec<MemoryEntry>,
    pub device_local_bytes: u64,
    pub host_visible_bytes: u64,
}

impl MemoryPlan {
    /// The plan for baking `texels` and `probes` lit by `point_lights`
    /// over `directions` per pass, with a `pool_mib` fragment pool, lists
    /// of `heads_side`² heads, and `passes_per_submit` counters read back.
    pub fn new(
        texels: &TexelData,
        probes: usize,
        point_lights: usize,
        directions: u32,
        pool_mib: u64,
        heads_side: u32,
        passes_per_submit: u32,
    ) -> Self {
        let receivers = texels.receivers.len().max(1) as u64;
        let device =
            |name, category, bytes: u64| MemoryEntry { name, category, bytes: bytes.max(16), device_local: true };
        let host =
            |name, category, bytes: u64| MemoryEntry { name, category, bytes: bytes.max(16), device_local: false };
        let vertex_bytes = (texels.vertices.len() as u64) * u64::from(shared::BUNDLE_VERTEX_BYTES);
        let index_bytes = texels.indices.len() as u64 * 4;
        let sample_bytes = texels.receivers.samples.len() as u64 * u64::from(shared::TEXEL_SAMPLE_BYTES);
        let cache_bytes = u64::from(texels.cache_len.max(1)) * u64::from(shared::RADIANCE_ENTRY_BYTES);
        let accumulator_bytes = receivers * u64::from(shared::ACCUMULATOR_BYTES);
        let largest_upload = [vertex_bytes, index_bytes, sample_bytes, cache_bytes].into_iter().max().unwrap_or(0);
        let entries = vec![
            device("fragment pool", "fragment pool", pool_mib * MIB),
            device("list heads", "fragment pool", u64::from(heads_side) * u64::from(heads_side) * 4),
            device("fragment counter", "fragment pool", 4),
            device("bundle vertices", "geometry", vertex_bytes),
            device("bundle indices", "geometry", index_bytes),
            device(
                "lightmap infos",
                "lightmaps",
                texels.lightmaps.len() as u64 * u64::from(shared::LIGHTMAP_INFO_BYTES),
            ),
            device("radiance cache", "lightmaps", cache_bytes),
            device("texel samples", "texel data", sample_bytes),
            device("accumulators", "accumulators", accumulator_bytes),
            device("direct accumulators", "accumulators", accumulator_bytes),
            device("point lights", "lights", point_lights as u64 * u64::from(shared::LIGHT_BYTES)),
            device("sky radiance per direction", "lights", u64::from(directions) * 32),
            device("probe positions", "volume", probes as u64 * u64::from(shared::PROBE_POSITION_BYTES)),
            device("probe accumulators", "volume", probes as u64 * u64::from(shared::PROBE_ACCUMULATOR_BYTES)),
            host("largest staging upload", "staging", largest_upload),
            host("accumulator readback", "readback", accumulator_bytes),
            host("fragment counts per pass", "readback", u64::from(passes_per_submit) * 4),
        ];
        let sum = |local: bool| entries.iter().filter(|e| e.device_local == local).map(|e| e.bytes).sum();
        MemoryPlan { device_local_bytes: sum(true), host_visible_bytes: sum(false), entries }
    }

    /// Refuses a plan over the budget or the device's memory.
    pub fn check(&self, budget_mib: Option<u64>, device: Option<&DeviceInfo>) -> Result<()> {
        let pool = self.entries[0].bytes;
        let total = self.device_local_bytes;
        let advice = |limit: u64| {
            let other = total - pool;
            if other >= limit {
                "the lightmaps and texel data alone exceed it: lower --texels-per-meter or --max-resolution".to_owned()
            } else {
                format!("lower --fragment-pool-mib to at most {} or raise the budget", (limit - other) / MIB)
            }
        };
        if let Some(budget) = budget_mib {
            if total > budget * MIB {
                return Err(BakeError::InvalidSetting {
                    setting: "--vram-budget-mib",
                    problem: format!(
                        "the bake needs {:.1} MiB of device memory but the budget is {budget} MiB; {}",
                        total as f64 / MIB as f64,
                        advice(budget * MIB)
                    ),
                });
            }
        }
        if let Some(device) = device {
            if device.device_local_bytes > 0 && total > device.device_local_bytes {
                return Err(BakeError::InvalidSetting {
                    setting: "--fragment-pool-mib",
                    problem: format!(
                        "the bake needs {:.1} MiB but {} has {} MiB of device memory; {}",
                        total as f64 / MIB as f64,
                        device.name,
                        device.device_local_bytes / MIB,
                        advice(device.device_local_bytes)
                    ),
                });
            }
            if pool > device.max_memory_allocation_size {
                return Err(BakeError::InvalidSetting {
                    setting: "--fragment-pool-mib",
                    problem: format!(
                        "{} MiB is more than {} can allocate at once ({} MiB)",
                        pool / MIB,
                        device.name,
                        device.max_memory_allocation_size / MIB
                    ),
                });
            }
        }
        Ok(())
    }

    /// The plan as a table for the terminal.
    pub fn table(&self) -> String {
        let mut text = String::from("memory plan:\n");
        for e in &self.entries {
            text += &format!(
                "  {:<26} {:>12} {:>10.2} MiB  {}\n",
                e.name,
                e.category,
                e.bytes as f64 / MIB as f64,
                if e.device_local { "device" } else { "host" }
            );
        }
        text += &format!(
            "  {:<26} {:>12} {:>10.2} MiB device, {:.2} MiB host",
            "total",
            "",
            self.device_local_bytes as f64 / MIB as f64,
            self.host_visible_bytes as f64 / MIB as f64
        );
        text
    }
}
