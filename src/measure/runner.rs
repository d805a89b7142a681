//! Measuring one backend the same way whatever it is: its builds (after a warm-up, the GPU's
//! clocks settled first), every ray set traced repeatedly, each set's hits judged against the
//! float64 reference where one is given.

use super::judge::{Accuracy, Reference};
use super::raysets::RaySet;
use super::stats::{
    after_warmup_settled, host_stats, median, mrays_per_s, stage_stats, total_stat, StageStat, Stat,
};
use crate::backend::{Backend, Clock, Repeats};
use crate::ray::Hit;
use crate::scene::Scene;
use anyhow::Result;
use serde::Serialize;

/// One ray set as a backend traced it.
#[derive(Serialize, Clone, Debug)]
pub struct SetResult {
    pub name: &'static str,
    pub rays: usize,
    #[serde(flatten)]
    pub ms: Stat,
    pub mrays_per_s: f64,
    /// Median host wall time of a run, transfers included.
    pub host_ms: f64,
    pub hits: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub accuracy: Option<Accuracy>,
}

/// One backend on one scene: its build, every ray set, or why it did not run.
#[derive(Serialize, Clone, Debug)]
pub struct BackendResult {
    pub backend: &'static str,
    pub device: String,
    /// What the times are: GPU timestamps or host wall time.
    pub clock: Option<Clock>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unavailable: Option<String>,
    pub build: Option<Stat>,
    /// The build's stages, for backends that time them.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StageStat>,
    pub build_host_ms: Option<f64>,
    /// Where the build's host wall time went, for gridray's GPU builds (`HostStats`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub build_host: Option<crate::vk::HostStats>,
    pub build_scratch_bytes: Option<u64>,
    /// The driver's `PREFER_FAST_BUILD` build, timed but not traced.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fast_build: Option<Stat>,
    pub memory_bytes: Option<u64>,
    pub sets: Vec<SetResult>,
}

impl BackendResult {
    pub fn unavailable(backend: &'static str, why: String) -> Self {
        BackendResult {
            backend,
            device: String::new(),
            clock: None,
            unavailable: Some(why),
            build: None,
            stages: Vec::new(),
            build_host_ms: None,
            build_host: None,
            build_scratch_bytes: None,
            fast_build: None,
            memory_bytes: None,
            sets: Vec::new(),
        }
    }
}

/// A measured backend with the hits of its last run on each set.
pub struct Measured {
    pub result: BackendResult,
    pub hits: Vec<Vec<Hit>>,
}

/// The ray sets with their float64 reference answers on a sample of each.
pub struct Judged<'a> {
    pub scene: &'a Scene,
    pub references: Vec<Reference>,
}

impl<'a> Judged<'a> {
    pub fn new(scene: &'a Scene, sets: &[RaySet], samples: usize) -> Self {
        let references = sets
            .iter()
            .map(|s| Reference::new(scene, &s.rays, samples))
            .collect();
        Judged { scene, references }
    }
}

/// How a measurement runs: timed runs per block, and what to do before each timed GPU block.
pub struct Plan<'s> {
    pub runs: u32,
    /// Brings the GPU to its working clocks (see `clock`); called before GPU-timed blocks.
    pub settle: &'s mut dyn FnMut() -> Result<()>,
}

impl Plan<'_> {
    /// `f` repeated as `kind` asks: a warm-up and `runs` (`after_warmup_settled`), or at most
    /// `few` without a warm-up, the GPU settled before the timed runs when `clock` is the GPU's.
    fn repeat<T>(
        &mut self,
        kind: (Clock, Repeats),
        few: u32,
        mut f: impl FnMut() -> Result<T>,
    ) -> Result<Vec<T>> {
        let gpu = kind.0 == Clock::GpuTimestamps;
        match kind.1 {
            Repeats::Full => {
                let settle = &mut self.settle;
                after_warmup_settled(self.runs, || if gpu { settle() } else { Ok(()) }, f)
            }
            Repeats::Few => {
                if gpu {
                    (self.settle)()?;
                }
                (0..self.runs.min(few).max(1)).map(|_| f()).collect()
            }
        }
    }
}

/// Repeated traces of one ray set: GPU or host times, median host wall time, last run's hits.
pub struct TimedTrace {
    pub ms: Stat,
    pub host_ms: f64,
    pub hits: Vec<Hit>,
}

/// Traces `rays` with `b` as often as the plan and the backend ask (closest hits).
pub fn trace_timed(
    b: &mut dyn Backend,
    rays: &[crate::ray::Ray],
    plan: &mut Plan<'_>,
) -> Result<TimedTrace> {
    let kind = (b.clock(), b.repeats());
    let mut hits = Vec::new();
    let times = plan.repeat(kind, 1, || {
        let t = b.trace_all(rays, false)?;
        hits = t.hits;
        Ok((t.ms, t.host_ms))
    })?;
    Ok(TimedTrace {
        ms: Stat::of(&times.iter().map(|t| t.0).collect::<Vec<_>>()),
        host_ms: median(times.iter().map(|t| t.1).collect()),
        hits,
    })
}

/// Builds `b` again repeatedly, then traces every set repeatedly; judges with `judged` if given.
pub fn measure(
    b: &mut dyn Backend,
    sets: &[RaySet],
    plan: &mut Plan<'_>,
    judged: Option<&Judged<'_>>,
) -> Result<Measured> {
    let kind = (b.clock(), b.repeats());
    let builds = plan.repeat(kind, 3, || b.rebuild())?;
    // The first call makes the alternative structure (the warm-up); None: there is none.
    let fast = match b.alternative_build()? {
        None => Vec::new(),
        Some(_) => plan.repeat(kind, 3, || b.alternative_build())?,
    };
    let fast: Vec<f64> = fast.into_iter().flatten().collect();
    let mut out_sets = Vec::new();
    let mut hits = Vec::new();
    for (k, set) in sets.iter().enumerate() {
        let t = trace_timed(b, &set.rays, plan)?;
        out_sets.push(SetResult {
            name: set.name,
            rays: set.rays.len(),
            mrays_per_s: mrays_per_s(set.rays.len(), t.ms.median_ms),
            ms: t.ms,
            host_ms: t.host_ms,
            hits: t.hits.iter().filter(|h| h.is_hit()).count(),
            accuracy: judged.map(|j| j.references[k].evaluate(j.scene, &set.rays, &t.hits)),
        });
        hits.push(t.hits);
    }
    b.finish()?;
    let result = BackendResult {
        backend: b.label(),
        device: b.device(),
        clock: Some(b.clock()),
        unavailable: None,
        build: Some(total_stat(&builds)),
        stages: stage_stats(&builds),
        build_host_ms: Some(median(builds.iter().map(|r| r.host_ms).collect())),
        build_host: (!b.build_report().stages.is_empty()).then(|| host_stats(&builds)),
        build_scratch_bytes: builds.iter().map(|r| r.scratch_bytes).max(),
        fast_build: (!fast.is_empty()).then(|| Stat::of(&fast)),
        memory_bytes: b.memory_bytes(),
        sets: out_sets,
    };
    Ok(Measured { result, hits })
}
