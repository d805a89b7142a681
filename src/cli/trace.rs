//! `gridray trace`: rays from a file, hits to a file, on the GPU or the CPU backend.

use super::args::TraceArgs;
use crate::grid::{build_cpu, BuildOptions, GpuScene};
use crate::traverse::io::{encode_hits, AtomicWriter, RayReader};
use crate::traverse::{trace_cpu_all, Query, TraceOptions, Tracer};
use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
pub enum Backend {
    /// The Vulkan grid build and traversal kernel.
    Gpu,
    /// The CPU mirror of both, over all cores.
    Cpu,
}

#[derive(Serialize)]
struct TraceSummary {
    backend: Backend,
    device: String,
    rays: u64,
    hits: u64,
    batches: u32,
    build_ms: f64,
    trace_ms: f64,
    wall_ms: f64,
    mrays_per_s: f64,
}

pub fn run(a: &TraceArgs) -> Result<()> {
    if a.batch == 0 {
        bail!("--batch must be at least 1");
    }
    let scene = super::load_scene(Some(&a.scene))?;
    let mut reader = RayReader::open(&a.rays)?;
    let mut writer = AtomicWriter::create(&a.hits)?;
    let bar = ProgressBar::new(reader.total);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} rays {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let query = Query {
        intersector: a.intersect,
        any_hit: a.any_hit,
    };
    let start = Instant::now();
    let mut bytes = Vec::new();
    let (mut hits, mut batches, mut trace_ms) = (0u64, 0u32, 0.0f64);
    let (device, build_ms) = match a.backend {
        Backend::Gpu => {
            let (ctx, kernels) = super::open_gpu(&a.gpu, 256)?;
            let gs = GpuScene::upload(&ctx, &scene)?;
            let (grid, t) = kernels.build(
                &ctx,
                &gs,
                &BuildOptions {
                    density: a.density,
                    max_cells: a.max_cells,
                    workgroup: 256,
                },
            )?;
            let opts = TraceOptions {
                workgroup: a.workgroup,
                mode: a.mode,
                persistent_groups: a.persistent_groups,
                intersector: a.intersect,
                any_hit: a.any_hit,
                ..Default::default()
            };
            let per_batch = a.batch.min((ctx.max_binding_bytes() / 32) as usize).max(1);
            let mut tracer = Tracer::default();
            loop {
                let rays = reader.next_batch(per_batch)?;
                if rays.is_empty() {
                    break;
                }
                let r = tracer.trace_rays(&ctx, &gs, &grid, &rays, &opts)?;
                trace_ms += r.gpu_ms;
                hits += r.hits.iter().filter(|h| h.is_hit()).count() as u64;
                bytes.clear();
                encode_hits(&r.hits, &mut bytes);
                writer.write(&bytes)?;
                batches += 1;
                bar.inc(rays.len() as u64);
            }
            ctx.check_validation()?;
            (ctx.info.name.clone(), t.gpu_total_ms)
        }
        Backend::Cpu => {
            let t0 = Instant::now();
            let grid = build_cpu(&scene, a.density, a.max_cells);
            let build_ms = t0.elapsed().as_secs_f64() * 1e3;
            loop {
                let rays = reader.next_batch(a.batch)?;
                if rays.is_empty() {
                    break;
                }
                let t = Instant::now();
                let out = trace_cpu_all(&scene, &grid, &rays, query);
                trace_ms += t.elapsed().as_secs_f64() * 1e3;
                hits += out.iter().filter(|h| h.is_hit()).count() as u64;
                bytes.clear();
                encode_hits(&out, &mut bytes);
                writer.write(&bytes)?;
                batches += 1;
                bar.inc(rays.len() as u64);
            }
            (
                format!("CPU, {} threads", rayon::current_num_threads()),
                build_ms,
            )
        }
    };
    writer.finish()?;
    bar.finish_and_clear();
    let s = TraceSummary {
        backend: a.backend,
        device,
        rays: reader.total,
        hits,
        batches,
        build_ms,
        trace_ms,
        wall_ms: start.elapsed().as_secs_f64() * 1e3,
        mrays_per_s: if trace_ms > 0.0 {
            reader.total as f64 / (trace_ms * 1e3)
        } else {
            0.0
        },
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        println!(
            "{} rays, {} hits ({:?} backend on {}, {} batch{}): build {:.3} ms, trace {:.3} ms = {:.2} Mrays/s, wall {:.1} ms; hits in {}",
            s.rays, s.hits, s.backend, s.device, s.batches, if s.batches == 1 { "" } else { "es" }, s.build_ms, s.trace_ms, s.mrays_per_s, s.wall_ms, a.hits.display()
        );
    }
    Ok(())
}
