//! The memory plan: every buffer a bake allocates, sized before any GPU
//! work, so that a bake that cannot fit says so up front, and names the
//! setting to change, instead of failing halfway or overflowing silently.
//!
//! Each owner of buffers (the bundle resources, each gather) states its
//! memory as a typed struct of [`MemoryEntry`]s, computed once from the
//! scene and settings; the plan lists those entries for the check and the
//! report, and the owner allocates each buffer from its own entry, so the
//! size that was checked is the size that is allocated.

use serde::Serialize;

use crate::error::{BakeError, Result};
use crate::gpu::{BufferDesc, DeviceInfo};

pub const MIB: u64 = 1 << 20;

/// Where a buffer lives and how the bake uses it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum BufferUse {
    /// Device-local storage, bound through a descriptor.
    Storage,
    /// Device-local storage that shaders also read as a texel buffer.
    StorageTexels,
    /// Device-local storage that is also the index buffer of draws.
    Indices,
    /// Device-local storage reached by its device address (the fragment
    /// pool, which may exceed the largest binding).
    Addressed,
    /// Host-visible memory the host reads back.
    Readback,
    /// Host-visible memory the host writes before a copy.
    Staging,
    /// Host-visible storage the host writes and shaders read.
    HostStorage,
}

/// One buffer of the plan.
#[derive(Debug, Clone, Serialize)]
pub struct MemoryEntry {
    pub name: &'static str,
    pub category: &'static str,
    pub bytes: u64,
    /// Device-local (true) or host-visible (false).
    pub device_local: bool,
    #[serde(skip)]
    pub buffer_use: BufferUse,
}

impl MemoryEntry {
    /// A buffer of `bytes` (at least 16, so that empty inputs still bind).
    pub fn new(name: &'static str, category: &'static str, bytes: u64, buffer_use: BufferUse) -> Self {
        let device_local = matches!(
            buffer_use,
            BufferUse::Storage | BufferUse::StorageTexels | BufferUse::Indices | BufferUse::Addressed
        );
        MemoryEntry { name, category, bytes: bytes.max(16), device_local, buffer_use }
    }

    /// The description to allocate this entry's buffer from.
    pub fn buffer_desc(&self) -> BufferDesc {
        match self.buffer_use {
            BufferUse::Storage => BufferDesc::storage(self.name, self.bytes),
            BufferUse::StorageTexels => BufferDesc::storage_texels(self.name, self.bytes),
            BufferUse::Indices => {
                let mut desc = BufferDesc::storage(self.name, self.bytes);
                desc.usage |= ash::vk::BufferUsageFlags::INDEX_BUFFER;
                desc
            }
            BufferUse::Addressed => BufferDesc::addressable(self.name, self.bytes),
            BufferUse::Readback => BufferDesc::readback(self.name, self.bytes),
            BufferUse::Staging => BufferDesc::staging(self.name, self.bytes),
            BufferUse::HostStorage => BufferDesc::host_storage(self.name, self.bytes),
        }
    }
}

/// Every buffer a bake allocates, with its size.
#[derive(Debug, Clone, Serialize)]
pub struct MemoryPlan {
    pub entries: Vec<MemoryEntry>,
    pub device_local_bytes: u64,
    pub host_visible_bytes: u64,
    /// The fragment pool's share of the device-local bytes.
    #[serde(skip)]
    pub pool_bytes: u64,
}

impl MemoryPlan {
    /// The plan of these entries, of which `pool_bytes` are the fragment pool.
    pub fn new(entries: Vec<MemoryEntry>, pool_bytes: u64) -> Self {
        let sum = |local: bool| entries.iter().filter(|e| e.device_local == local).map(|e| e.bytes).sum();
        MemoryPlan { device_local_bytes: sum(true), host_visible_bytes: sum(false), entries, pool_bytes }
    }

    /// A bake that allocates no device memory (the CPU backend).
    pub fn empty() -> Self {
        MemoryPlan::new(Vec::new(), 0)
    }

    /// Refuses a plan over the budget or the device's memory.
    pub fn check(&self, budget_mib: Option<u64>, device: Option<&DeviceInfo>) -> Result<()> {
        let pool = self.pool_bytes;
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
