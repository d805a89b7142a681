//! `gridray sweep`: traversal time per workgroup shape (the paper's Table 3 and beyond) and per
//! subgroup size where the device lets one be chosen, plus the build stages per workgroup size.

use super::args::SweepArgs;
use super::plot::{line_plot, Series};
use super::report::{after_warmup, median};
use crate::grid::{BuildKernels, BuildOptions, GpuScene, STAGE_NAMES};
use crate::scene::cameras;
use crate::traverse::{TraceOptions, Tracer};
use anyhow::{bail, Context as _, Result};
use serde::Serialize;
use std::fmt::Write as _;

/// The paper's 13 squares, then 1D and non-square shapes.
pub const DEFAULT_SHAPES: &str = "4x4,5x5,6x6,7x7,8x8,9x9,10x10,11x11,12x12,13x13,14x14,15x15,16x16,32x1,64x1,128x1,256x1,8x4,16x4,16x8,32x4,32x8,8x16,32x16";

#[derive(Serialize)]
struct Row {
    workgroup: [u32; 2],
    subgroup_size: Option<u32>,
    invocations: u32,
    multiple_of_subgroup: bool,
    median_ms: f64,
    min_ms: f64,
    mrays_per_s: f64,
}

#[derive(Serialize)]
struct BuildRow {
    workgroup: u32,
    stages_ms: Vec<f64>,
    total_ms: f64,
}

pub fn run(a: &SweepArgs) -> Result<()> {
    let scene = super::load_scene(Some(&a.scene))?;
    let (ctx, kernels) = super::open_gpu(&a.gpu, 256)?;
    let gs = GpuScene::upload(&ctx, &scene)?;
    let (grid, _) = kernels.build(&ctx, &gs, &BuildOptions::default())?;
    let camera = cameras::default_view(&scene);
    let [w, h] = a.size;
    let shapes: Vec<[u32; 2]> = a
        .workgroups
        .split(',')
        .map(|s| super::args::parse_pair(s.trim()))
        .collect::<Result<_>>()?;
    let info = ctx.info.clone();
    let subgroups: Vec<Option<u32>> = match &a.subgroup_sizes {
        Some(list) => list
            .split(',')
            .map(|s| {
                s.trim()
                    .parse::<u32>()
                    .map(Some)
                    .with_context(|| format!("--subgroup-sizes: '{s}' is not a number"))
            })
            .collect::<Result<_>>()?,
        None if info.subgroup_size_control && info.min_subgroup_size < info.max_subgroup_size => {
            let mut v = Vec::new();
            let mut s = info.min_subgroup_size;
            while s <= info.max_subgroup_size {
                v.push(Some(s));
                s *= 2;
            }
            v
        }
        None => vec![None],
    };
    let mut tracer = Tracer::default();
    let mut rows = Vec::new();
    let bar = indicatif::ProgressBar::new((shapes.len() * subgroups.len()) as u64);
    for sg in &subgroups {
        for &wg in &shapes {
            bar.inc(1);
            let inv = wg[0] * wg[1];
            if inv > info.max_workgroup_invocations || inv > 1024 {
                continue;
            }
            let opts = TraceOptions {
                workgroup: wg,
                mode: a.mode,
                subgroup_size: *sg,
                ..Default::default()
            };
            let times = after_warmup(a.runs, || {
                Ok(tracer
                    .trace_camera(&ctx, &gs, &grid, &camera, w, h, &opts)?
                    .gpu_ms)
            })?;
            let m = median(times.clone());
            let sgs = sg.unwrap_or(info.subgroup_size);
            rows.push(Row {
                workgroup: wg,
                subgroup_size: *sg,
                invocations: inv,
                multiple_of_subgroup: inv % sgs == 0,
                median_ms: m,
                min_ms: times.iter().copied().fold(f64::INFINITY, f64::min),
                mrays_per_s: (w * h) as f64 / (m * 1e3),
            });
        }
    }
    bar.finish_and_clear();
    if rows.is_empty() {
        bail!("no workgroup shape fits this device");
    }
    // Build stages per workgroup size (a multiple of the largest subgroup size, for the scans).
    let mut build_rows = Vec::new();
    for wg in [64u32, 128, 256, 512, 1024] {
        if wg % info.max_subgroup_size != 0 || wg > info.max_workgroup_invocations {
            continue;
        }
        let k = BuildKernels::new(&ctx, wg)?;
        let opts = BuildOptions {
            workgroup: wg,
            ..Default::default()
        };
        let builds = after_warmup(a.runs, || Ok(k.build(&ctx, &gs, &opts)?.1))?;
        let totals: Vec<f64> = builds.iter().map(|b| b.gpu_total_ms).collect();
        build_rows.push(BuildRow {
            workgroup: wg,
            stages_ms: (0..6)
                .map(|i| median(builds.iter().map(|b| b.stages_ms[i]).collect()))
                .collect(),
            total_ms: median(totals),
        });
    }
    ctx.check_validation()?;

    let mut md = format!(
        "{} ({} triangles) on {}: {}x{} primary rays ({:?} traversal), median of {} runs after a warm-up\n\n\
         | workgroup | subgroup size | invocations | multiple of subgroup | median ms | min ms | Mrays/s |\n|---|---|---|---|---|---|---|\n",
        scene.name, scene.triangle_count(), info.name, w, h, a.mode, a.runs
    );
    let mut csv = String::from("workgroup_x,workgroup_y,subgroup_size,invocations,multiple_of_subgroup,median_ms,min_ms,mrays_per_s\n");
    for r in &rows {
        let sg = r
            .subgroup_size
            .map(|s| s.to_string())
            .unwrap_or_else(|| format!("default ({})", info.subgroup_size));
        let _ = writeln!(
            md,
            "| {}x{} | {sg} | {} | {} | {:.4} | {:.4} | {:.1} |",
            r.workgroup[0],
            r.workgroup[1],
            r.invocations,
            r.multiple_of_subgroup,
            r.median_ms,
            r.min_ms,
            r.mrays_per_s
        );
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{:.6},{:.6},{:.3}",
            r.workgroup[0],
            r.workgroup[1],
            r.subgroup_size.unwrap_or(info.subgroup_size),
            r.invocations,
            r.multiple_of_subgroup,
            r.median_ms,
            r.min_ms,
            r.mrays_per_s
        );
    }
    let _ = writeln!(
        md,
        "\nBuild stages per workgroup size (GPU ms):\n\n| workgroup | {} | total |\n|---|{}---|",
        STAGE_NAMES.join(" | "),
        "---|".repeat(6)
    );
    for b in &build_rows {
        let st: Vec<String> = b.stages_ms.iter().map(|v| format!("{v:.4}")).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} |",
            b.workgroup,
            st.join(" | "),
            b.total_ms
        );
    }
    if let Some(p) = &a.csv {
        std::fs::write(p, &csv).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    if let Some(p) = &a.markdown {
        std::fs::write(p, &md).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    if let Some(p) = &a.plot {
        let mut series = Vec::new();
        for sg in &subgroups {
            let mut square: Vec<(f64, f64)> = Vec::new();
            let mut other: Vec<(f64, f64)> = Vec::new();
            for r in rows.iter().filter(|r| r.subgroup_size == *sg) {
                let pt = (r.invocations as f64, r.median_ms);
                if r.workgroup[0] == r.workgroup[1] {
                    square.push(pt)
                } else {
                    other.push(pt)
                }
            }
            other.sort_by(|a, b| a.0.total_cmp(&b.0));
            let tag = sg.map(|s| format!(", subgroup {s}")).unwrap_or_default();
            series.push(Series {
                name: format!("square workgroups{tag}"),
                points: square,
            });
            if !other.is_empty() {
                series.push(Series {
                    name: format!("1D and non-square{tag}"),
                    points: other,
                });
            }
        }
        line_plot(
            p,
            &format!(
                "{}: traversal time against threads per workgroup ({})",
                scene.name, info.name
            ),
            "invocations per workgroup",
            "traversal ms",
            &series,
            true,
            false,
        )?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({"traversal": rows, "build": build_rows})
            )?
        );
    } else {
        print!("{md}");
    }
    Ok(())
}
