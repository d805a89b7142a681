//! Timestamp queries: GPU time between pairs of points in a command stream, honouring the device's
//! `timestampPeriod` and `timestampValidBits`.

use super::context::{Context, Shared};
use anyhow::{Context as _, Result};
use ash::vk;
use std::sync::Arc;

pub struct Timer {
    shared: Arc<Shared>,
    pub(crate) pool: vk::QueryPool,
    pub count: u32,
    period_ns: f64,
    mask: u64,
}

impl Drop for Timer {
    fn drop(&mut self) {
        unsafe { self.shared.device.destroy_query_pool(self.pool, None) };
    }
}

impl Context {
    pub fn timer(&self, count: u32) -> Result<Timer> {
        let pool = unsafe {
            self.shared.device.create_query_pool(
                &vk::QueryPoolCreateInfo::default()
                    .query_type(vk::QueryType::TIMESTAMP)
                    .query_count(count.max(1)),
                None,
            )
        }
        .context("creating the timestamp query pool")?;
        let bits = self.info.timestamp_valid_bits;
        Ok(Timer {
            shared: self.shared.clone(),
            pool,
            count,
            period_ns: self.info.timestamp_period_ns as f64,
            mask: if bits >= 64 {
                u64::MAX
            } else {
                (1u64 << bits) - 1
            },
        })
    }
}

impl Timer {
    /// Raw tick values of every query (waits for all of them).
    fn ticks(&self) -> Result<Vec<u64>> {
        let mut out = vec![0u64; self.count as usize];
        unsafe {
            self.shared.device.get_query_pool_results(
                self.pool,
                0,
                &mut out,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .context("reading timestamp queries")?;
        Ok(out.into_iter().map(|t| t & self.mask).collect())
    }

    /// Milliseconds between query `a` and query `b` for each pair; wraps of a narrow counter are
    /// undone with the valid-bit mask.
    pub fn elapsed_ms(&self, pairs: &[(u32, u32)]) -> Result<Vec<f64>> {
        let t = self.ticks()?;
        Ok(pairs
            .iter()
            .map(|&(a, b)| {
                let d = t[b as usize].wrapping_sub(t[a as usize]) & self.mask;
                d as f64 * self.period_ns * 1e-6
            })
            .collect())
    }
}
