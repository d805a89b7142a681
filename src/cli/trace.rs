//! `gridray trace`: rays from a file, hits to a file, on gridray's GPU or CPU backend or on a peer
//! (Embree, the driver's ray-tracing pipeline).

use super::args::TraceArgs;
use crate::grid::{build_cpu, BuildOptions, GpuGrid, GpuScene, Grid};
use crate::peers::{embree::EmbreeScene, khr_rt::KhrRt};
use crate::scene::Scene;
use crate::traverse::io::{encode_hits, AtomicWriter, RayReader};
use crate::traverse::{trace_cpu_all, Hit, Intersector, Query, Ray, TraceOptions, Tracer};
use crate::vk::Context;
use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// The Vulkan grid build and traversal kernel.
    Gpu,
    /// The CPU mirror of both, over all cores.
    Cpu,
    /// Intel Embree 3 on all cores (cargo feature `embree`).
    Embree,
    /// The driver's Vulkan ray-tracing pipeline and acceleration structures.
    KhrRt,
}

/// A scene made ready by one backend: it traces one batch of rays at a time. There is one per
/// command, so the size of its variants does not matter.
#[allow(clippy::large_enum_variant)]
enum Engine {
    Gpu {
        ctx: Context,
        gs: GpuScene,
        grid: GpuGrid,
        tracer: Box<Tracer>,
        opts: TraceOptions,
    },
    Cpu {
        grid: Grid,
    },
    Embree(EmbreeScene),
    KhrRt {
        ctx: Context,
        rt: Box<KhrRt>,
    },
}

impl Engine {
    /// Builds the backend's structure; returns it with its device and build time in ms.
    fn new(a: &TraceArgs, scene: &Scene) -> Result<(Engine, String, f64)> {
        Ok(match a.backend {
            Backend::Gpu => {
                let (ctx, kernels) = super::open_gpu(&a.gpu, 256)?;
                let gs = GpuScene::upload(&ctx, scene)?;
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
                let name = ctx.info.name.clone();
                let e = Engine::Gpu {
                    ctx,
                    gs,
                    grid,
                    tracer: Box::default(),
                    opts,
                };
                (e, name, t.gpu_total_ms)
            }
            Backend::Cpu => {
                let t0 = Instant::now();
                let grid = build_cpu(scene, a.density, a.max_cells);
                let ms = t0.elapsed().as_secs_f64() * 1e3;
                let name = format!("CPU, {} threads", rayon::current_num_threads());
                (Engine::Cpu { grid }, name, ms)
            }
            Backend::Embree => {
                // The watertight default maps to Embree's robust mode, `mt` to its fast default.
                let es = EmbreeScene::build(scene, a.intersect == Intersector::Watertight)?;
                let mode = if es.robust { "robust" } else { "default flags" };
                let (name, ms) = (
                    format!("Embree 3 ({mode}), {} threads", es.threads),
                    es.build_ms,
                );
                (Engine::Embree(es), name, ms)
            }
            Backend::KhrRt => {
                let (ctx, _) = super::open_gpu_with(&a.gpu, 256, true)?;
                let gs = GpuScene::upload(&ctx, scene)?;
                let rt = KhrRt::build(&ctx, &gs)?;
                let (name, ms) = (ctx.info.name.clone(), rt.build_ms());
                (
                    Engine::KhrRt {
                        ctx,
                        rt: Box::new(rt),
                    },
                    name,
                    ms,
                )
            }
        })
    }

    /// Rays per batch: what was asked, lowered to what one launch can bind.
    fn batch(&self, asked: usize) -> usize {
        match self {
            Engine::Gpu { ctx, .. } => asked.min((ctx.max_binding_bytes() / 32) as usize),
            Engine::KhrRt { ctx, .. } => asked.min(KhrRt::max_batch(ctx)),
            _ => asked,
        }
        .max(1)
    }

    /// Hits of one batch and the time it took (GPU time on a device, wall time on the CPU).
    fn trace(&mut self, scene: &Scene, rays: &[Ray], q: Query) -> Result<(Vec<Hit>, f64)> {
        match self {
            Engine::Gpu {
                ctx,
                gs,
                grid,
                tracer,
                opts,
            } => {
                let r = tracer.trace_rays(ctx, gs, grid, rays, opts)?;
                Ok((r.hits, r.gpu_ms))
            }
            Engine::Cpu { grid } => {
                let t = Instant::now();
                let hits = trace_cpu_all(scene, grid, rays, q);
                Ok((hits, t.elapsed().as_secs_f64() * 1e3))
            }
            Engine::Embree(es) => {
                let p = es.trace(rays, q.any_hit);
                Ok((p.hits, p.ms))
            }
            Engine::KhrRt { ctx, rt } => {
                let p = rt.trace(ctx, rays, q.any_hit)?;
                Ok((p.hits, p.ms))
            }
        }
    }

    fn finish(&self) -> Result<()> {
        match self {
            Engine::Gpu { ctx, .. } | Engine::KhrRt { ctx, .. } => ctx.check_validation(),
            _ => Ok(()),
        }
    }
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
    let (mut engine, device, build_ms) = Engine::new(a, &scene)?;
    let per_batch = engine.batch(a.batch);
    let mut bytes = Vec::new();
    let (mut hits, mut batches, mut trace_ms) = (0u64, 0u32, 0.0f64);
    loop {
        let rays = reader.next_batch(per_batch)?;
        if rays.is_empty() {
            break;
        }
        let (out, ms) = engine.trace(&scene, &rays, query)?;
        trace_ms += ms;
        hits += out.iter().filter(|h| h.is_hit()).count() as u64;
        bytes.clear();
        encode_hits(&out, &mut bytes);
        writer.write(&bytes)?;
        batches += 1;
        bar.inc(rays.len() as u64);
    }
    engine.finish()?;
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
