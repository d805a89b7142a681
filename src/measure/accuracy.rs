//! The accuracy experiment: every variant (intersector x traversal x backend, and each peer
//! available here) on the same rays, speed beside error against the float64 reference, with the
//! vertex/edge-aimed rays reported apart.

use super::judge::{spread_sample, Accuracy, Reference};
use super::runner::{trace_timed, Plan};
use super::stats::mrays_per_s;
use crate::backend::{self, BackendKind, BackendOptions, Gpu};
use crate::ray::{Hit, Ray};
use crate::scene::Scene;
use crate::traverse::{Intersector, TraceMode, TraceOptions};
use anyhow::Result;
use serde::Serialize;
use std::ops::Range;
use std::time::Instant;

#[derive(Serialize)]
pub struct VariantRow {
    pub backend: String,
    /// gridray's `watertight` or `mt`; for the peers, Embree's `default` or `robust` flags and the
    /// driver's own test (`driver`).
    pub intersector: String,
    pub traversal: String,
    pub trace_ms: f64,
    pub mrays_per_s: f64,
    pub all: Accuracy,
    /// The same measures over the rays aimed exactly at vertices and edge midpoints.
    pub aimed: Option<Accuracy>,
}

#[derive(Serialize)]
pub struct AccuracyReport {
    pub device: String,
    pub scene: String,
    pub triangles: usize,
    pub rays: usize,
    pub reference_rays: usize,
    pub runs: u32,
    pub variants: Vec<VariantRow>,
    /// Backends left out, with the reason.
    pub unavailable: Vec<String>,
}

/// The rays to judge and which of them are which kind (primary, random, aimed; any may be empty).
pub struct Rays {
    pub rays: Vec<Ray>,
    pub kinds: [Range<usize>; 3],
}

/// The reference for `reference_rays` rays split evenly over the kinds present.
pub fn reference(scene: &Scene, r: &Rays, reference_rays: usize, explain: bool) -> Reference {
    let present: Vec<_> = r.kinds.iter().filter(|k| !k.is_empty()).cloned().collect();
    let per = reference_rays / present.len().max(1);
    let picks: Vec<usize> = present
        .iter()
        .flat_map(|k| {
            spread_sample(k.len(), per)
                .into_iter()
                .map(move |i| k.start + i)
        })
        .collect();
    let t0 = Instant::now();
    let mut reference = Reference::with_picks(scene, &r.rays, picks);
    reference.explain = explain;
    eprintln!(
        "gridray: float64 reference for {} rays in {:.1} s",
        reference.picks.len(),
        t0.elapsed().as_secs_f64()
    );
    reference
}

/// One variant to run: the backend, its options, and how its row names it.
struct Variant {
    kind: BackendKind,
    opts: BackendOptions,
    intersector: &'static str,
    traversal: &'static str,
}

fn variants(base: &BackendOptions) -> Vec<Variant> {
    let mut v = Vec::new();
    let opts = |intersector, mode| BackendOptions {
        intersector,
        trace: TraceOptions {
            mode,
            ..Default::default()
        },
        ..base.clone()
    };
    for (intersector, name) in [
        (Intersector::Watertight, "watertight"),
        (Intersector::Mt, "mt"),
    ] {
        for (mode, traversal) in [
            (TraceMode::Plain, "plain"),
            (TraceMode::Subgroup, "subgroup"),
        ] {
            let opts = opts(intersector, mode);
            v.push(Variant {
                kind: BackendKind::Gpu,
                opts,
                intersector: name,
                traversal,
            });
        }
        let opts = opts(intersector, TraceMode::Plain);
        v.push(Variant {
            kind: BackendKind::Cpu,
            opts,
            intersector: name,
            traversal: "-",
        });
    }
    for (intersector, name) in [
        (Intersector::Mt, "default"),
        (Intersector::Watertight, "robust"),
    ] {
        let opts = opts(intersector, TraceMode::Plain);
        v.push(Variant {
            kind: BackendKind::Embree,
            opts,
            intersector: name,
            traversal: "BVH",
        });
    }
    let opts = opts(Intersector::Watertight, TraceMode::Plain);
    v.push(Variant {
        kind: BackendKind::KhrRt,
        opts,
        intersector: "driver",
        traversal: "BVH",
    });
    v
}

/// `gpu`, `khr-rt`, or `cpu (N threads)` / `embree (N threads)` for those on the host's cores.
fn row_name(kind: BackendKind) -> String {
    match kind {
        BackendKind::Cpu | BackendKind::Embree => {
            format!(
                "{} ({} threads)",
                backend::name(kind),
                rayon::current_num_threads()
            )
        }
        _ => backend::name(kind).into(),
    }
}

/// Runs every variant available on `gpu` over `r`, judged by `reference`.
pub fn run(
    gpu: &Gpu,
    scene: &Scene,
    r: &Rays,
    reference: &Reference,
    plan: &mut Plan<'_>,
    base: &BackendOptions,
) -> Result<AccuracyReport> {
    let aimed = r.kinds[2].clone();
    let evaluate = |hits: &[Hit]| {
        let all = reference.evaluate(scene, &r.rays, hits);
        let aimed_acc = (!aimed.is_empty())
            .then(|| reference.evaluate_where(scene, &r.rays, hits, |i| aimed.contains(&i)));
        (all, aimed_acc)
    };
    let mut rows = Vec::new();
    let mut unavailable = Vec::new();
    let mut params = None;
    for v in variants(base) {
        if let Some(e) = backend::unavailable(v.kind, Some(gpu)) {
            let e = e.to_string();
            if !unavailable.contains(&e) {
                eprintln!("gridray: no {} rows: {e}", backend::name(v.kind));
                unavailable.push(e);
            }
            continue;
        }
        // The CPU mirror walks the GPU grid's cells.
        let opts = BackendOptions {
            grid_params: params,
            ..v.opts
        };
        let mut b = backend::create(v.kind, scene, Some(gpu), &opts)?;
        params = params.or(b.grid_params());
        let t = trace_timed(b.as_mut(), &r.rays, plan)?;
        b.finish()?;
        let (all, aimed) = evaluate(&t.hits);
        rows.push(VariantRow {
            backend: row_name(v.kind),
            intersector: v.intersector.into(),
            traversal: v.traversal.into(),
            trace_ms: t.ms.median_ms,
            mrays_per_s: mrays_per_s(r.rays.len(), t.ms.median_ms),
            all,
            aimed,
        });
    }
    Ok(AccuracyReport {
        device: gpu.ctx.info.name.clone(),
        scene: scene.name.clone(),
        triangles: scene.triangle_count(),
        rays: r.rays.len(),
        reference_rays: reference.picks.len(),
        runs: plan.runs,
        variants: rows,
        unavailable,
    })
}

pub fn markdown(r: &AccuracyReport) -> String {
    let mut s = format!(
        "{} ({} triangles) on {}: {} rays, {} checked against the float64 reference; GPU times median of {} runs after a warm-up. \
         Rates count the checked rays whose answer is not ambiguous at float precision (column 'ambiguous': right only for the ray moved by 2^-16 of the scene diagonal).\n\n",
        r.scene, r.triangles, r.device, r.rays, r.reference_rays, r.runs
    );
    s.push_str("| backend | intersector | traversal | ms | Mrays/s | false-miss rate | false-hit rate | wrong-id rate | t rel err median / p99 / max | ambiguous | vertex/edge-aimed rays: escapes |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for v in &r.variants {
        let a = &v.all;
        // An escape: the ray passed through the surface it was aimed at (a miss, or a hit on
        // something behind it).
        let aimed = v
            .aimed
            .as_ref()
            .map(|x| format!("{} of {}", x.false_misses + x.wrong_ids, x.must_hit))
            .unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "| {} | {} | {} | {:.3} | {:.1} | {:.2e} ({}/{}) | {:.2e} | {:.2e} | {:.1e} / {:.1e} / {:.1e} | {} | {} |\n",
            v.backend, v.intersector, v.traversal, v.trace_ms, v.mrays_per_s,
            a.false_miss_rate(), a.false_misses, a.must_hit, a.false_hit_rate(), a.wrong_id_rate(),
            a.t_rel_err_median, a.t_rel_err_p99, a.t_rel_err_max, a.ambiguous, aimed
        ));
    }
    s
}
