//! Repetition and summary statistics: a warm-up run, a settle, then the timed runs, and median /
//! min / max.

use crate::backend::BuildReport;
use serde::Serialize;

/// Runs `f` once as a warm-up, then `settle`, then `runs` more times, and returns the timed runs'
/// results. The settle (the GPU brought to its working clocks, `clock::ClockSettler`) follows the
/// warm-up because a warm-up that creates pipelines can spend seconds compiling them on the host,
/// in which the GPU drops to idle clocks: settled before it, the first bench of a fresh machine
/// timed its first ray set at about a quarter of its speed (docs/results.md §33).
pub fn after_warmup_settled<T>(
    runs: u32,
    mut settle: impl FnMut() -> anyhow::Result<()>,
    mut f: impl FnMut() -> anyhow::Result<T>,
) -> anyhow::Result<Vec<T>> {
    f()?;
    settle()?;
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

/// Rays of a set whose walk `bench` counts on the CPU mirror (evenly spaced through the set).
pub const WORK_SAMPLE: usize = 65_536;

/// The work per ray of a ray set's walk, from the CPU mirror (which walks as the kernel does):
/// cells visited and triangle tests per ray, over `rays` sampled rays.
#[derive(Serialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct WorkStats {
    pub rays: usize,
    /// Top cells per ray (two-level and irregular grids).
    pub top_cells_mean: f64,
    pub cells_mean: f64,
    pub tests_mean: f64,
    pub tests_p50: u32,
    pub tests_p99: u32,
    pub tests_max: u32,
    /// Lane use of a subgroup of `width` rays that run together (consecutive sampled rays): the
    /// work of all batches over what they cost, a batch costing `width` times its longest lane,
    /// for the walk's steps (top and leaf cells) and for its triangle tests. 1.0: every lane busy
    /// to the end; a batch takes as long as its busiest lane, so 1 / this is the cost of
    /// divergence. Weighted by cost, so that batches with nothing to do (rays that miss the box)
    /// do not count as well used.
    pub lane_use_steps: f64,
    pub lane_use_tests: f64,
    pub width: u32,
}

impl WorkStats {
    pub fn of(work: &[crate::traverse::Work], width: u32) -> WorkStats {
        if work.is_empty() {
            return WorkStats::default();
        }
        let n = work.len();
        let mut tests: Vec<u32> = work.iter().map(|w| w.tests).collect();
        tests.sort_unstable();
        // Nearest rank: the smallest value with at least p of the rays at or below it.
        let rank = |p: f64| tests[((p * n as f64).ceil() as usize).clamp(1, n) - 1];
        WorkStats {
            rays: n,
            top_cells_mean: work.iter().map(|w| w.top_cells as f64).sum::<f64>() / n as f64,
            cells_mean: work.iter().map(|w| w.cells as f64).sum::<f64>() / n as f64,
            tests_mean: tests.iter().map(|&t| t as f64).sum::<f64>() / n as f64,
            tests_p50: rank(0.5),
            tests_p99: rank(0.99),
            tests_max: tests[n - 1],
            lane_use_steps: lane_use(work, width, |w| w.cells + w.top_cells),
            lane_use_tests: lane_use(work, width, |w| w.tests),
            width,
        }
    }
}

/// Over batches of `width` consecutive rays: the sum of `f` over the sum of `width` times each
/// batch's largest `f` (1.0 where no batch has any work). A batch with nothing to do costs
/// nothing and adds nothing; an earlier mean of each batch's own ratio counted it as fully used,
/// which made sets of mostly missing rays look well balanced (docs/results.md §24).
fn lane_use(
    work: &[crate::traverse::Work],
    width: u32,
    f: impl Fn(&crate::traverse::Work) -> u32,
) -> f64 {
    let (done, cost) = work
        .chunks(width.max(1) as usize)
        .fold((0u64, 0u64), |(done, cost), b| {
            let max = b.iter().map(&f).max().unwrap_or(0) as u64;
            let sum: u64 = b.iter().map(|w| f(w) as u64).sum();
            (done + sum, cost + width as u64 * max)
        });
    if cost == 0 {
        1.0
    } else {
        done as f64 / cost as f64
    }
}

/// Rays of a set, in runs of `WORK_RUN` consecutive rays spaced evenly through it (all of them
/// for sets up to `WORK_SAMPLE`): runs, so that the rays of one subgroup (up to 64 consecutive
/// rays of the ray buffer) stay together for the lane use.
pub fn work_sample<T: Clone>(rays: &[T]) -> Vec<T> {
    let runs = rays.len().div_ceil(WORK_RUN);
    let step = runs.div_ceil(WORK_SAMPLE / WORK_RUN).max(1);
    rays.chunks(WORK_RUN)
        .step_by(step)
        .flatten()
        .cloned()
        .collect()
}

/// Consecutive rays per run of the work sample.
pub const WORK_RUN: usize = 64;

#[cfg(test)]
mod work_tests {
    use super::*;
    use crate::traverse::Work;

    #[test]
    fn work_stats_by_rank() {
        let w: Vec<Work> = (1..=100)
            .map(|t| Work {
                cells: 2,
                tests: t,
                top_cells: 3,
            })
            .collect();
        let s = WorkStats::of(&w, 4);
        // Batches of 4 rays with 4k+1..4k+4 tests: work 16k + 10, cost 4 (4k + 4), k < 25.
        let (done, cost) = (0..25).fold((0.0, 0.0), |(d, c), k| {
            (d + 16.0 * k as f64 + 10.0, c + 16.0 * k as f64 + 16.0)
        });
        assert!((s.lane_use_tests - done / cost).abs() < 1e-12);
        assert_eq!((s.lane_use_steps, s.width), (1.0, 4));
        // An idle batch adds nothing: one ray of 4 tests among 8 rays in batches of 4 uses a
        // quarter of the one batch that works.
        let mut idle = vec![Work::default(); 8];
        idle[4].tests = 4;
        assert_eq!(WorkStats::of(&idle, 4).lane_use_tests, 0.25);
        assert_eq!(WorkStats::of(&[Work::default(); 8], 4).lane_use_tests, 1.0);
        assert_eq!(
            (s.rays, s.tests_p50, s.tests_p99, s.tests_max),
            (100, 50, 99, 100)
        );
        assert_eq!(
            (s.top_cells_mean, s.cells_mean, s.tests_mean),
            (3.0, 2.0, 50.5)
        );
        assert_eq!(WorkStats::of(&[], 32), WorkStats::default());
        assert_eq!(work_sample(&(0..10).collect::<Vec<_>>()).len(), 10);
        let many: Vec<u32> = (0..(3 * WORK_SAMPLE as u32 + 1)).collect();
        let s = work_sample(&many);
        assert!(s.len() <= WORK_SAMPLE && s.len() > WORK_SAMPLE / 2);
        assert_eq!((s[63], s[64], s[65]), (63, 256, 257));
    }
}

#[cfg(test)]
mod repeat_tests {
    use super::*;
    use std::cell::RefCell;

    /// The settle comes after the warm-up (which may compile pipelines for seconds) and before
    /// every timed run, and only the timed runs are returned.
    #[test]
    fn settle_follows_the_warmup() {
        let log = RefCell::new(Vec::new());
        let mut n = 0;
        let runs = after_warmup_settled(
            3,
            || {
                log.borrow_mut().push("settle".to_string());
                Ok(())
            },
            || {
                n += 1;
                log.borrow_mut().push(format!("run {n}"));
                Ok(n)
            },
        )
        .unwrap();
        assert_eq!(runs, vec![2, 3, 4]);
        assert_eq!(
            *log.borrow(),
            ["run 1", "settle", "run 2", "run 3", "run 4"]
        );
    }
}
