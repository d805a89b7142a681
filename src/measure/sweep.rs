//! The sweep experiment (the paper's Table 3 and beyond): traversal time per workgroup shape and
//! per subgroup size where the device lets one be chosen, and the build stages per workgroup size.

use super::clock::ClockSettler;
use super::stats::{after_warmup_settled, mrays_per_s, stage_stats, total_stat, StageStat, Stat};
use crate::backend::gpu_grid::GpuGridBackend;
use crate::backend::{BackendOptions, BuildReport, Gpu};
use crate::grid::BuildKernels;
use crate::scene::{cameras, Scene};
use crate::traverse::{TraceMode, TraceOptions};
use anyhow::{bail, Result};
use serde::Serialize;

#[derive(Serialize, Clone, Debug)]
pub struct Row {
    pub workgroup: [u32; 2],
    pub subgroup_size: Option<u32>,
    pub invocations: u32,
    pub multiple_of_subgroup: bool,
    #[serde(flatten)]
    pub ms: Stat,
    pub mrays_per_s: f64,
}

#[derive(Serialize, Clone, Debug)]
pub struct BuildRow {
    pub workgroup: u32,
    pub stages: Vec<StageStat>,
    pub total: Stat,
}

#[derive(Serialize, Clone, Debug)]
pub struct SweepResult {
    pub scene: String,
    pub triangles: usize,
    pub size: [u32; 2],
    pub mode: TraceMode,
    pub runs: u32,
    /// The device's own subgroup size (rows without one chosen run at it).
    pub default_subgroup_size: u32,
    pub traversal: Vec<Row>,
    pub build: Vec<BuildRow>,
}

pub struct SweepOptions {
    pub shapes: Vec<[u32; 2]>,
    /// `None` entries run at the device's default size.
    pub subgroups: Vec<Option<u32>>,
    pub size: [u32; 2],
    pub runs: u32,
    pub mode: TraceMode,
    /// The structure traced (and its parameters).
    pub backend: BackendOptions,
}

/// Subgroup sizes the device can be asked for (all of them, by doubling), or its default only.
pub fn selectable_subgroups(gpu: &Gpu) -> Vec<Option<u32>> {
    let info = &gpu.ctx.info;
    if !(info.subgroup_size_control && info.min_subgroup_size < info.max_subgroup_size) {
        return vec![None];
    }
    let mut v = Vec::new();
    let mut s = info.min_subgroup_size;
    while s <= info.max_subgroup_size {
        v.push(Some(s));
        s *= 2;
    }
    v
}

pub fn run(
    gpu: &Gpu,
    scene: &Scene,
    o: &SweepOptions,
    bar: &indicatif::ProgressBar,
) -> Result<SweepResult> {
    let ctx = &gpu.ctx;
    let info = ctx.info.clone();
    let mut b = GpuGridBackend::new(gpu, scene, &o.backend)?;
    // Every row creates its own pipeline in its warm-up (seconds of host work where the driver's
    // cache lacks it), so each row's timed runs follow a settle.
    let mut clock = ClockSettler::new(ctx)?;
    let camera = cameras::default_view(scene);
    let [w, h] = o.size;
    let mut rows = Vec::new();
    bar.set_length((o.shapes.len() * o.subgroups.len()) as u64);
    for sg in &o.subgroups {
        for &wg in &o.shapes {
            bar.inc(1);
            let inv = wg[0] * wg[1];
            if inv > info.max_workgroup_invocations || inv > 1024 {
                continue;
            }
            let opts = TraceOptions {
                workgroup: wg,
                mode: o.mode,
                subgroup_size: *sg,
                ..Default::default()
            };
            let times = after_warmup_settled(o.runs, clock.settler(ctx), || {
                Ok(b.trace_camera_with(&camera, o.size, &opts)?.gpu_ms)
            })?;
            let ms = Stat::of(&times);
            rows.push(Row {
                workgroup: wg,
                subgroup_size: *sg,
                invocations: inv,
                multiple_of_subgroup: inv % sg.unwrap_or(info.subgroup_size) == 0,
                mrays_per_s: mrays_per_s((w * h) as usize, ms.median_ms),
                ms,
            });
        }
    }
    if rows.is_empty() {
        bail!("no workgroup shape fits this device");
    }
    let build = build_rows(gpu, &b, o.runs, &mut clock)?;
    ctx.check_validation()?;
    Ok(SweepResult {
        scene: scene.name.clone(),
        triangles: scene.triangle_count(),
        size: o.size,
        mode: o.mode,
        runs: o.runs,
        default_subgroup_size: info.subgroup_size,
        traversal: rows,
        build,
    })
}

/// Build stages per workgroup size (a multiple of the largest subgroup size, for the scans).
fn build_rows(
    gpu: &Gpu,
    b: &GpuGridBackend<'_>,
    runs: u32,
    clock: &mut ClockSettler,
) -> Result<Vec<BuildRow>> {
    let (ctx, info) = (&gpu.ctx, &gpu.ctx.info);
    let mut out = Vec::new();
    for wg in [64u32, 128, 256, 512, 1024] {
        if wg % info.max_subgroup_size != 0 || wg > info.max_workgroup_invocations {
            continue;
        }
        let k = BuildKernels::new(ctx, wg)?;
        let builds: Vec<BuildReport> =
            after_warmup_settled(runs, clock.settler(ctx), || b.build_with(&k))?;
        out.push(BuildRow {
            workgroup: wg,
            stages: stage_stats(&builds),
            total: total_stat(&builds),
        });
    }
    Ok(out)
}
