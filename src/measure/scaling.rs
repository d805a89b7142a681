//! The scaling experiment: build stages and traversal against triangle count for procedural scene
//! families, each size checked against the device's memory before it is generated.

use super::clock::ClockSettler;
use super::stats::{after_warmup_settled, mrays_per_s, stage_stats, total_stat, StageStat, Stat};
use crate::backend::gpu_grid::GpuGridBackend;
use crate::backend::{Backend, BackendOptions, Gpu};
use crate::scene::cameras;
use crate::scene::procedural::{generate, Family};
use crate::traverse::{TraceMode, TraceOptions};
use anyhow::Result;
use serde::Serialize;

#[derive(Serialize, Clone, Debug)]
pub struct Point {
    pub family: Family,
    pub triangles: usize,
    /// Why this size was not built (device limits), if it was not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refused: Option<String>,
    pub grid: [u32; 3],
    pub references: u64,
    pub structure_bytes: u64,
    pub stages: Vec<StageStat>,
    pub build: Stat,
    pub trace: Stat,
    pub mrays_per_s: f64,
}

impl Point {
    fn refused(family: Family, triangles: usize, why: String) -> Point {
        Point {
            family,
            triangles,
            refused: Some(why),
            grid: [0; 3],
            references: 0,
            structure_bytes: 0,
            stages: Vec::new(),
            build: Stat::default(),
            trace: Stat::default(),
            mrays_per_s: 0.0,
        }
    }
}

pub struct ScalingOptions {
    pub families: Vec<Family>,
    pub sizes: Vec<usize>,
    pub size: [u32; 2],
    pub runs: u32,
    /// The structure built (and its parameters).
    pub backend: BackendOptions,
}

/// The traversal launch every scaling point uses.
pub const LAUNCH: ([u32; 2], TraceMode) = ([16, 16], TraceMode::Plain);

pub fn run(gpu: &Gpu, o: &ScalingOptions, bar: &indicatif::ProgressBar) -> Result<Vec<Point>> {
    // Generating a large scene leaves the GPU idle long enough for its clocks to drop.
    let mut clock = ClockSettler::new(&gpu.ctx)?;
    let mut out = Vec::new();
    bar.set_length((o.families.len() * o.sizes.len()) as u64);
    for &family in &o.families {
        for &n in &o.sizes {
            bar.set_message(format!("{family:?} {n}"));
            out.push(point(gpu, family, n, o, &mut clock)?);
            bar.inc(1);
        }
    }
    gpu.ctx.check_validation()?;
    Ok(out)
}

fn point(
    gpu: &Gpu,
    family: Family,
    n: usize,
    o: &ScalingOptions,
    clock: &mut ClockSettler,
) -> Result<Point> {
    let ctx = &gpu.ctx;
    let scene = generate(family, n);
    let tris = scene.triangle_count();
    let opts = BackendOptions {
        trace: TraceOptions {
            workgroup: LAUNCH.0,
            mode: LAUNCH.1,
            ..Default::default()
        },
        ..o.backend.clone()
    };
    // Refusals (device memory, index limits) are this point's result, not the run's end.
    let mut b = match GpuGridBackend::new(gpu, &scene, &opts) {
        Ok(b) => b,
        Err(e) => return Ok(Point::refused(family, tris, format!("{e:#}"))),
    };
    let builds = match after_warmup_settled(o.runs, clock.settler(ctx), || b.rebuild()) {
        Ok(v) => v,
        Err(e) => return Ok(Point::refused(family, tris, format!("{e:#}"))),
    };
    let cam = cameras::default_view(&scene);
    let [w, h] = o.size;
    let times = after_warmup_settled(o.runs, clock.settler(ctx), || {
        Ok(b.trace_camera(&cam, w, h)?.gpu_ms)
    })?;
    b.finish()?;
    let trace = Stat::of(&times);
    let p = b.built().accel().params();
    Ok(Point {
        family,
        triangles: tris,
        refused: None,
        grid: [p.res[0], p.res[1], p.res[2]],
        references: p.total_refs(),
        structure_bytes: b.built().memory_bytes(),
        stages: stage_stats(&builds),
        build: total_stat(&builds),
        mrays_per_s: mrays_per_s((w * h) as usize, trace.median_ms),
        trace,
    })
}
