//! `gridray accuracy`: every variant (intersector x traversal variant x backend) on the same rays,
//! speed beside error against the float64 reference.

use super::accuracy::{generate_rays, spread_sample, Accuracy, Reference};
use super::args::AccuracyArgs;
use super::report::{after_warmup, median};
use crate::grid::{build_cpu_with, BuildOptions, GpuScene};
use crate::peers::{embree::EmbreeScene, khr_rt::KhrRt};
use crate::render::Camera;
use crate::traverse::io::RayReader;
use crate::traverse::{trace_cpu_all, Hit, Intersector, Query, TraceMode, TraceOptions, Tracer};
use anyhow::{bail, Context as _, Result};
use serde::Serialize;
use std::time::Instant;

#[derive(Serialize)]
pub struct VariantRow {
    pub backend: String,
    /// gridray's `Watertight` or `Mt`; for the peers, Embree's `default` or `robust` flags and the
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
struct AccuracyReport {
    device: String,
    scene: String,
    triangles: usize,
    rays: usize,
    reference_rays: usize,
    runs: u32,
    variants: Vec<VariantRow>,
}

pub fn run(a: &AccuracyArgs) -> Result<()> {
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let scene = super::load_scene(Some(&a.scene))?;
    let camera = scene.camera.unwrap_or_else(|| {
        let (lo, hi) = scene.bounds();
        Camera::framing(lo, hi)
    });
    let (rays, kinds) = match &a.rays {
        Some(path) => {
            let mut r = RayReader::open(path)?;
            let rays = r.next_batch(r.total as usize)?;
            let n = rays.len();
            (rays, [0..n, n..n, n..n])
        }
        None => generate_rays(&scene, &camera, a.side, a.per_kind),
    };
    // Reference rays split evenly over the ray kinds present.
    let present: Vec<_> = kinds.iter().filter(|k| !k.is_empty()).cloned().collect();
    let per = a.reference_rays / present.len().max(1);
    let picks: Vec<usize> = present
        .iter()
        .flat_map(|k| {
            spread_sample(k.len(), per)
                .into_iter()
                .map(move |i| k.start + i)
        })
        .collect();
    let t0 = Instant::now();
    let mut reference = Reference::with_picks(&scene, &rays, picks);
    reference.explain = a.explain;
    eprintln!(
        "gridray: float64 reference for {} rays in {:.1} s",
        reference.picks.len(),
        t0.elapsed().as_secs_f64()
    );
    let aimed = kinds[2].clone();

    let (ctx, kernels) = super::open_gpu_with(&a.gpu, 256, true)?;
    let gs = GpuScene::upload(&ctx, &scene)?;
    let (grid, _) = kernels.build(
        &ctx,
        &gs,
        &BuildOptions {
            density: a.density,
            ..Default::default()
        },
    )?;
    let cpu_grid = build_cpu_with(&scene, grid.params);
    let mut tracer = Tracer::default();
    // The float64 reference leaves the GPU idle long enough for its clocks to drop.
    let mut clock = super::clock::ClockSettler::new(&ctx)?;
    let mut rows = Vec::new();
    let evaluate = |hits: &[crate::traverse::Hit]| {
        let all = reference.evaluate(&scene, &rays, hits);
        let aimed_acc = (!aimed.is_empty())
            .then(|| reference.evaluate_where(&scene, &rays, hits, |i| aimed.contains(&i)));
        (all, aimed_acc)
    };
    for intersector in [Intersector::Watertight, Intersector::Mt] {
        for mode in [TraceMode::Plain, TraceMode::Subgroup] {
            let opts = TraceOptions {
                mode,
                intersector,
                ..Default::default()
            };
            let mut hits = Vec::new();
            clock.settle(&ctx)?;
            let times = after_warmup(a.runs, || {
                let r = tracer
                    .trace_rays(&ctx, &gs, &grid, &rays, &opts)
                    .context("GPU trace")?;
                hits = r.hits;
                Ok(r.gpu_ms)
            })?;
            let ms = median(times);
            let (all, aimed_acc) = evaluate(&hits);
            rows.push(VariantRow {
                backend: "gpu".into(),
                intersector: format!("{intersector:?}"),
                traversal: format!("{mode:?}").to_lowercase(),
                trace_ms: ms,
                mrays_per_s: rays.len() as f64 / (ms * 1e3),
                all,
                aimed: aimed_acc,
            });
        }
        let mut times = Vec::new();
        let mut hits = Vec::new();
        for _ in 0..a.runs.min(3) {
            let t = Instant::now();
            hits = trace_cpu_all(
                &scene,
                &cpu_grid,
                &rays,
                Query {
                    intersector,
                    any_hit: false,
                },
            );
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let ms = median(times);
        let (all, aimed_acc) = evaluate(&hits);
        rows.push(VariantRow {
            backend: format!("cpu ({} threads)", rayon::current_num_threads()),
            intersector: format!("{intersector:?}"),
            traversal: "-".into(),
            trace_ms: ms,
            mrays_per_s: rays.len() as f64 / (ms * 1e3),
            all,
            aimed: aimed_acc,
        });
    }
    // The peers, where this build and device have them, on the same rays and reference.
    let mut peer_row = |backend: String, intersector: &str, times: Vec<f64>, hits: &[Hit]| {
        let ms = median(times);
        let (all, aimed_acc) = evaluate(hits);
        rows.push(VariantRow {
            backend,
            intersector: intersector.into(),
            traversal: "BVH".into(),
            trace_ms: ms,
            mrays_per_s: rays.len() as f64 / (ms * 1e3),
            all,
            aimed: aimed_acc,
        });
    };
    match crate::peers::embree::unavailable_reason() {
        Some(why) => eprintln!("gridray: no Embree rows: {why}"),
        None => {
            for robust in [false, true] {
                let es = EmbreeScene::build(&scene, robust)?;
                let mut hits = Vec::new();
                let times = after_warmup(a.runs, || {
                    let p = es.trace(&rays, false);
                    hits = p.hits;
                    Ok(p.ms)
                })?;
                let name = format!("embree ({} threads)", es.threads);
                peer_row(
                    name,
                    if robust { "robust" } else { "default" },
                    times,
                    &hits,
                );
            }
        }
    }
    match ctx.ray_tracing_unavailable() {
        Some(why) => eprintln!("gridray: no khr-rt row: {why}"),
        None => {
            let mut rt = KhrRt::build(&ctx, &gs)?;
            let mut hits = Vec::new();
            clock.settle(&ctx)?;
            let times = after_warmup(a.runs, || {
                let p = rt.trace(&ctx, &rays, false)?;
                hits = p.hits;
                Ok(p.ms)
            })?;
            peer_row("khr-rt".into(), "driver", times, &hits);
        }
    }
    ctx.check_validation()?;
    let report = AccuracyReport {
        device: ctx.info.name.clone(),
        scene: scene.name.clone(),
        triangles: scene.triangle_count(),
        rays: rays.len(),
        reference_rays: reference.picks.len(),
        runs: a.runs,
        variants: rows,
    };
    let table = markdown(&report);
    if let Some(path) = &a.markdown {
        std::fs::write(path, &table)
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{table}");
    }
    Ok(())
}

fn markdown(r: &AccuracyReport) -> String {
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
            v.backend,
            v.intersector,
            v.traversal,
            v.trace_ms,
            v.mrays_per_s,
            a.false_miss_rate(),
            a.false_misses,
            a.must_hit,
            a.false_hit_rate(),
            a.wrong_id_rate(),
            a.t_rel_err_median,
            a.t_rel_err_p99,
            a.t_rel_err_max,
            a.ambiguous,
            aimed
        ));
    }
    s
}
