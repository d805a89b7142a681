//! Repetition and summary statistics: a warm-up run then the timed runs, and median / min / max.

use crate::backend::BuildReport;
use serde::Serialize;

/// Runs `f` once as a warm-up, then `runs` more times, and returns the timed runs' results.
pub fn after_warmup<T>(
    runs: u32,
    mut f: impl FnMut() -> anyhow::Result<T>,
) -> anyhow::Result<Vec<T>> {
    f()?;
    (0..runs).map(|_| f()).collect()
}

pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median, min and max of repeated timings, in milliseconds.
#[derive(Serialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Stat {
    pub median_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
}

impl Stat {
    pub fn of(v: &[f64]) -> Stat {
        if v.is_empty() {
            return Stat::default();
        }
        Stat {
            median_ms: median(v.to_vec()),
            min_ms: v.iter().copied().fold(f64::INFINITY, f64::min),
            max_ms: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// One stage's (or pass's) times over repeated runs: the one shape stage times have in every
/// report.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct StageStat {
    pub name: &'static str,
    #[serde(flatten)]
    pub ms: Stat,
}

/// Per-stage statistics over builds that ran the same stages, in stage order.
pub fn stage_stats(builds: &[BuildReport]) -> Vec<StageStat> {
    let Some(first) = builds.first() else {
        return Vec::new();
    };
    first
        .stages
        .iter()
        .enumerate()
        .map(|(i, s)| StageStat {
            name: s.name,
            ms: Stat::of(&builds.iter().map(|b| b.stages[i].ms).collect::<Vec<_>>()),
        })
        .collect()
}

/// Statistics of the builds' totals.
pub fn total_stat(builds: &[BuildReport]) -> Stat {
    Stat::of(&builds.iter().map(|b| b.ms).collect::<Vec<_>>())
}

/// Millions of rays per second for `rays` traced in `ms` (0 when nothing was timed).
pub fn mrays_per_s(rays: usize, ms: f64) -> f64 {
    if ms > 0.0 {
        rays as f64 / (ms * 1e3)
    } else {
        0.0
    }
}

/// The median of each host-time part over `builds` (and the submissions of the first).
pub fn host_stats(builds: &[BuildReport]) -> crate::vk::HostStats {
    crate::vk::HostStats {
        alloc_ms: median(builds.iter().map(|r| r.host.alloc_ms).collect()),
        wait_ms: median(builds.iter().map(|r| r.host.wait_ms).collect()),
        submissions: builds.first().map_or(0, |r| r.host.submissions),
        timer_ms: median(builds.iter().map(|r| r.host.timer_ms).collect()),
    }
}
