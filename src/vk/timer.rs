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
        // SAFETY: the pool was created on this device, and every submission writing it has been
        // waited for (`submit_and_wait`) before the timer can be dropped by its owner.
        unsafe { self.shared.device.destroy_query_pool(self.pool, None) };
    }
}

impl Context {
    pub fn timer(&self, count: u32) -> Result<Timer> {
        let started = std::time::Instant::now();
        let made = self.create_timer(count);
        super::context::HostCounters::add(&self.shared.host.timer_ns, started);
        made
    }

    fn create_timer(&self, count: u32) -> Result<Timer> {
        // SAFETY: a valid create info on a live device.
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
    /// Raw tick values of the first `n` queries. They are read once the submissions that wrote
    /// them have completed (every caller reads after `submit_and_wait`), so each is available;
    /// one that is not was never written, an error rather than a wait that would never end.
    fn ticks(&self, n: u32) -> Result<Vec<u64>> {
        let n = n.min(self.count);
        // Each query's value, then its availability word.
        let mut out = vec![[0u64; 2]; n as usize];
        // SAFETY: `out` holds exactly `n` pairs of 64-bit words from query 0, the layout the
        // flags ask for (a value and its availability per query).
        let read = unsafe {
            self.shared.device.get_query_pool_results(
                self.pool,
                0,
                &mut out,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WITH_AVAILABILITY,
            )
        };
        match read {
            Ok(()) | Err(vk::Result::NOT_READY) => {}
            Err(e) => return Err(e).context("reading timestamp queries"),
        }
        if let Some(q) = out.iter().position(|v| v[1] == 0) {
            anyhow::bail!(
                "timestamp query {q} of {n} was never written (its submission did not run)"
            );
        }
        Ok(out.into_iter().map(|v| v[0] & self.mask).collect())
    }

    /// Milliseconds between query `a` and query `b` for each pair; wraps of a narrow counter are
    /// undone with the valid-bit mask.
    pub fn elapsed_ms(&self, pairs: &[(u32, u32)]) -> Result<Vec<f64>> {
        let n = pairs.iter().map(|&(a, b)| a.max(b) + 1).max().unwrap_or(0);
        if n == 0 {
            return Ok(Vec::new());
        }
        let started = std::time::Instant::now();
        let t = self.ticks(n);
        super::context::HostCounters::add(&self.shared.host.timer_ns, started);
        let t = t?;
        Ok(pairs
            .iter()
            .map(|&(a, b)| {
                let d = t[b as usize].wrapping_sub(t[a as usize]) & self.mask;
                d as f64 * self.period_ns * 1e-6
            })
            .collect())
    }
}

/// GPU passes, each timed by a begin/end timestamp pair and labelled for debuggers and the
/// validation layer: record them with [`Recorder::pass`](super::Recorder::pass), in any number of
/// command buffers, then read every pass's time by name. No caller numbers a query.
pub struct PassTimer {
    timer: Timer,
    /// The timed passes' names, in recording order.
    names: Vec<&'static str>,
    /// Whether each submission is timed whole (from its first pass to its end), its passes
    /// without timestamps of their own (`Context::submission_timer`).
    whole: bool,
}

/// The name of a span that times a whole submission.
pub const WHOLE_SUBMISSION: &str = "whole submission";

/// One timed pass.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PassTime {
    pub name: &'static str,
    pub ms: f64,
}

impl Context {
    /// A pass timer for up to `capacity` passes.
    pub fn pass_timer(&self, capacity: u32) -> Result<PassTimer> {
        Ok(PassTimer {
            timer: self.timer(2 * capacity)?,
            names: Vec::new(),
            whole: false,
        })
    }

    /// A timer of up to `capacity` submissions, each timed whole from its first pass to its end.
    /// The passes write no timestamps between them, as a driver's one-command build has none: a
    /// timestamp costs a little, and a pass timer writes two per pass.
    pub fn submission_timer(&self, capacity: u32) -> Result<PassTimer> {
        Ok(PassTimer {
            whole: true,
            ..self.pass_timer(capacity)?
        })
    }
}

impl PassTimer {
    /// Claims the query pair of a new pass named `name`: (begin, end, whether it is the first).
    pub(super) fn claim(&mut self, name: &'static str) -> Result<(u32, u32, bool)> {
        let k = self.names.len() as u32;
        if 2 * k + 2 > self.timer.count {
            anyhow::bail!(
                "pass '{name}': the timer holds {} passes ({:?})",
                self.timer.count / 2,
                self.names
            );
        }
        self.names.push(name);
        Ok((2 * k, 2 * k + 1, k == 0))
    }

    pub(super) fn whole_submissions(&self) -> bool {
        self.whole
    }

    pub(super) fn timer(&self) -> &Timer {
        &self.timer
    }

    /// GPU milliseconds of every pass in recording order (waits for all of them).
    pub fn times(&self) -> Result<Vec<PassTime>> {
        let pairs: Vec<(u32, u32)> = (0..self.names.len() as u32)
            .map(|k| (2 * k, 2 * k + 1))
            .collect();
        let ms = self.timer.elapsed_ms(&pairs)?;
        Ok(self
            .names
            .iter()
            .zip(ms)
            .map(|(&name, ms)| PassTime { name, ms })
            .collect())
    }
}
