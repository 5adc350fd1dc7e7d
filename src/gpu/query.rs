//! Timestamp queries: where GPU time goes, per bake stage.
//!
//! The bake writes a timestamp before and after each bundle raster and
//! after each gather, reads them back with the batch's fragment counts, and
//! sums the intervals. Devices whose queue has no timestamp bits get no
//! pool, and their per-stage GPU times are reported as absent.

use std::sync::Arc;

use ash::vk;

use crate::error::{vulkan_error, Result};
use crate::gpu::device::Device;

/// A pool of `count` timestamps.
pub struct TimestampQueries {
    pub raw: vk::QueryPool,
    pub count: u32,
    /// Nanoseconds per timestamp tick.
    pub period_ns: f64,
    device: Arc<Device>,
}

impl TimestampQueries {
    /// A pool, or `None` where the device cannot time its queue.
    pub fn new(device: &Arc<Device>, name: &str, count: u32) -> Result<Option<Self>> {
        if !device.info.timestamps || count == 0 {
            return Ok(None);
        }
        let create_info = vk::QueryPoolCreateInfo::default().query_type(vk::QueryType::TIMESTAMP).query_count(count);
        // SAFETY: valid create info; the pool goes straight into its owner.
        let raw = unsafe { device.raw.create_query_pool(&create_info, None) }
            .map_err(vulkan_error("vkCreateQueryPool", name))?;
        device.set_name(raw, name);
        Ok(Some(TimestampQueries {
            raw,
            count,
            period_ns: f64::from(device.info.timestamp_period_ns),
            device: device.clone(),
        }))
    }

    /// The first `count` timestamps of the last submission, in ticks.
    pub fn read(&self, count: u32) -> Result<Vec<u64>> {
        let mut ticks = vec![0u64; count.min(self.count) as usize];
        // SAFETY: the submission that wrote these queries was waited on,
        // and `ticks` has room for every result requested.
        unsafe {
            self.device.raw.get_query_pool_results(
                self.raw,
                0,
                &mut ticks,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .map_err(vulkan_error("vkGetQueryPoolResults", "timestamps"))?;
        Ok(ticks)
    }
}

impl Drop for TimestampQueries {
    fn drop(&mut self) {
        // SAFETY: no pending submission uses the pool when its owner drops it.
        unsafe { self.device.raw.destroy_query_pool(self.raw, None) };
    }
}
