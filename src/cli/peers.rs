//! `gridray bench --peers`: Embree and the driver's ray-tracing pipeline on the same scene and the
//! same rays as gridray, in the same run, each with its error against the float64 reference on the
//! same sampled rays, and gridray's speed as a ratio of each.

use super::accuracy::{Accuracy, Reference};
use super::bench::{stat, Stat};
use super::clock::ClockSettler;
use super::report::after_warmup;
use crate::grid::GpuScene;
use crate::peers::{embree::EmbreeScene, khr_rt::KhrRt, PeerTrace};
use crate::scene::Scene;
use crate::traverse::{Hit, Ray};
use crate::vk::Context;
use anyhow::Result;
use serde::Serialize;

/// One ray set as a backend traced it.
#[derive(Serialize)]
pub struct BackendSet {
    pub name: &'static str,
    pub ms: Stat,
    pub mrays_per_s: f64,
    pub hits: usize,
    pub accuracy: Accuracy,
}

/// One backend on one scene: its build, every ray set, or why it did not run.
#[derive(Serialize)]
pub struct BackendResult {
    pub backend: &'static str,
    pub device: String,
    /// What the times are: GPU timestamps or host wall time.
    pub clock: &'static str,
    pub unavailable: Option<String>,
    pub build_ms: Option<Stat>,
    /// The driver's `PREFER_FAST_BUILD` build, timed but not traced.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fast_build_ms: Option<Stat>,
    pub memory_bytes: Option<u64>,
    pub sets: Vec<BackendSet>,
}

impl BackendResult {
    /// A backend that ran: its build times, structure size where known, and ray sets.
    pub fn measured(
        backend: &'static str,
        device: String,
        clock: &'static str,
        builds: &[f64],
        memory_bytes: Option<u64>,
        sets: Vec<BackendSet>,
    ) -> Self {
        BackendResult {
            backend,
            device,
            clock,
            unavailable: None,
            build_ms: Some(stat(builds)),
            fast_build_ms: None,
            memory_bytes,
            sets,
        }
    }

    fn unavailable(backend: &'static str, why: String) -> Self {
        BackendResult {
            backend,
            device: String::new(),
            clock: "",
            unavailable: Some(why),
            build_ms: None,
            fast_build_ms: None,
            memory_bytes: None,
            sets: Vec::new(),
        }
    }
}

/// The scene's ray sets with their float64 reference answers on a sample of each.
pub struct Judged<'a> {
    pub scene: &'a Scene,
    pub sets: &'a [(&'static str, Vec<Ray>)],
    pub references: Vec<Reference>,
}

impl<'a> Judged<'a> {
    pub fn new(scene: &'a Scene, sets: &'a [(&'static str, Vec<Ray>)], samples: usize) -> Self {
        let references = sets
            .iter()
            .map(|(_, rays)| Reference::new(scene, rays, samples))
            .collect();
        Judged {
            scene,
            sets,
            references,
        }
    }

    /// A backend's result on set `k` from its timed runs and the hits of the last one.
    pub fn set(&self, k: usize, times: &[f64], hits: &[Hit]) -> BackendSet {
        let (name, rays) = (&self.sets[k].0, &self.sets[k].1);
        let ms = stat(times);
        BackendSet {
            name,
            ms,
            mrays_per_s: rays.len() as f64 / (ms.median * 1e3),
            hits: hits.iter().filter(|h| h.is_hit()).count(),
            accuracy: self.references[k].evaluate(self.scene, rays, hits),
        }
    }

    /// Traces every set `runs` times after a warm-up with `trace`, calling `before` ahead of each.
    fn trace_all(
        &self,
        runs: u32,
        mut before: impl FnMut() -> Result<()>,
        mut trace: impl FnMut(&[Ray]) -> Result<PeerTrace>,
    ) -> Result<Vec<BackendSet>> {
        let mut out = Vec::new();
        for (k, (_, rays)) in self.sets.iter().enumerate() {
            before()?;
            let mut hits = Vec::new();
            let times = after_warmup(runs, || {
                let p = trace(rays)?;
                hits = p.hits;
                Ok(p.ms)
            })?;
            out.push(self.set(k, &times, &hits));
        }
        Ok(out)
    }
}

/// Embree on all cores, with its default flags or in robust mode: build `runs` times after a
/// warm-up, then every set.
pub fn embree(j: &Judged<'_>, runs: u32, robust: bool) -> Result<BackendResult> {
    let backend = if robust { "embree-robust" } else { "embree" };
    if let Some(why) = crate::peers::embree::unavailable_reason() {
        return Ok(BackendResult::unavailable(backend, why));
    }
    let mut es = None;
    let builds = after_warmup(runs, || {
        let s = EmbreeScene::build(j.scene, robust)?;
        let ms = s.build_ms;
        es = Some(s);
        Ok(ms)
    })?;
    let es = es.expect("built");
    let sets = j.trace_all(runs, || Ok(()), |rays| Ok(es.trace(rays, false)))?;
    Ok(BackendResult::measured(
        backend,
        format!("Embree 3, {} threads", es.threads),
        "host wall",
        &builds,
        None,
        sets,
    ))
}

/// The driver's pipeline on `ctx` (opened with ray tracing), on the scene already uploaded as `gs`;
/// the clocks are settled before the builds and before each ray set.
pub fn khr_rt(
    ctx: &Context,
    gs: &GpuScene,
    j: &Judged<'_>,
    runs: u32,
    clock: &mut ClockSettler,
) -> Result<BackendResult> {
    if let Some(why) = ctx.ray_tracing_unavailable() {
        return Ok(BackendResult::unavailable("khr-rt", why));
    }
    let mut rt = KhrRt::build(ctx, gs)?;
    clock.settle(ctx)?;
    let builds = after_warmup(runs, || {
        rt.rebuild(ctx)?;
        Ok(rt.build_ms())
    })?;
    let mut fast = KhrRt::fast_build(ctx, gs)?;
    clock.settle(ctx)?;
    let fast_builds = after_warmup(runs, || fast.rebuild(ctx))?;
    drop(fast);
    let sets = j.trace_all(
        runs,
        || clock.settle(ctx).map(|_| ()),
        |rays| rt.trace(ctx, rays, false),
    )?;
    Ok(BackendResult {
        fast_build_ms: Some(stat(&fast_builds)),
        ..BackendResult::measured(
            "khr-rt",
            ctx.info.name.clone(),
            "GPU timestamps",
            &builds,
            Some(rt.memory_bytes()),
            sets,
        )
    })
}

fn errors(a: &Accuracy) -> String {
    let wrong = a.false_misses + a.false_hits + a.wrong_ids;
    format!("{wrong}/{}", a.rays)
}

/// The side-by-side table: one row per backend per scene, gridray's own rows first; ratios are
/// gridray GPU over the row's backend (above 1: gridray is faster).
pub fn markdown<'a>(scenes: impl Iterator<Item = (&'a str, &'a [BackendResult])>) -> String {
    let mut s = String::from(
        "\nPeers on the same rays (Mrays/s; build ms; errors = false misses + false hits + wrong triangles \
         of the sampled rays with a well-defined float64 answer; x = gridray GPU / backend, above 1 gridray is faster; \
         khr-rt traces its PREFER_FAST_TRACE structure, and its PREFER_FAST_BUILD build is timed beside it):\n\n\
         | scene | backend | device | clock | build ms | inside | outside | random | build x | inside x | outside x | random x | errors inside | errors outside | errors random |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (scene, rows) in scenes {
        let base = rows.first();
        for r in rows {
            if let Some(why) = &r.unavailable {
                s.push_str(&format!(
                    "| {scene} | {} | unavailable: {why} |||||||||||||\n",
                    r.backend
                ));
                continue;
            }
            let mrays: Vec<String> = r
                .sets
                .iter()
                .map(|x| format!("{:.1}", x.mrays_per_s))
                .collect();
            let mut build = r
                .build_ms
                .map(|b| format!("{:.3}", b.median))
                .unwrap_or_else(|| "-".into());
            if let Some(f) = r.fast_build_ms {
                build.push_str(&format!(" (fast build {:.3})", f.median));
            }
            let build_x = match (base.and_then(|b| b.build_ms), r.build_ms) {
                (Some(g), Some(p)) => format!("{:.2}", p.median / g.median),
                _ => "-".into(),
            };
            let ratios: Vec<String> = r
                .sets
                .iter()
                .enumerate()
                .map(|(k, x)| {
                    base.and_then(|b| b.sets.get(k))
                        .map(|g| format!("{:.2}", g.mrays_per_s / x.mrays_per_s))
                        .unwrap_or_else(|| "-".into())
                })
                .collect();
            let errs: Vec<String> = r.sets.iter().map(|x| errors(&x.accuracy)).collect();
            s.push_str(&format!(
                "| {scene} | {} | {} | {} | {build} | {} | {build_x} | {} | {} |\n",
                r.backend,
                r.device,
                r.clock,
                mrays.join(" | "),
                ratios.join(" | "),
                errs.join(" | ")
            ));
        }
    }
    s
}
