//! `gridray scaling`: build stages and traversal against triangle count for procedural families.

use super::args::ScalingArgs;
use super::plot::{line_plot, Series};
use super::report::{after_warmup, median};
use crate::grid::{BuildOptions, GpuScene, STAGE_NAMES};
use crate::scene::cameras;
use crate::scene::procedural::{generate, Family};
use crate::traverse::{TraceOptions, Tracer};
use anyhow::{Context as _, Result};
use std::fmt::Write as _;

fn parse_count(s: &str) -> Result<usize> {
    let s = s.trim().to_lowercase();
    let (num, mult) = match s.chars().last() {
        Some('k') => (&s[..s.len() - 1], 1_000.0),
        Some('m') => (&s[..s.len() - 1], 1_000_000.0),
        _ => (&s[..], 1.0),
    };
    let v: f64 = num
        .parse()
        .with_context(|| format!("--sizes: '{s}' is not a count like 1000, 10k or 2.5M"))?;
    Ok((v * mult) as usize)
}

pub fn run(a: &ScalingArgs) -> Result<()> {
    let sizes: Vec<usize> = a.sizes.split(',').map(parse_count).collect::<Result<_>>()?;
    let (ctx, kernels) = super::open_gpu(&a.gpu, 256)?;
    let mut tracer = Tracer::default();
    // Generating a large scene leaves the GPU idle long enough for its clocks to drop.
    let mut clock = super::clock::ClockSettler::new(&ctx)?;
    let opts = TraceOptions {
        workgroup: [16, 16],
        mode: crate::traverse::TraceMode::Plain,
        ..Default::default()
    };
    let [w, h] = a.size;
    let mut md = format!(
        "Scaling on {}: build stages (GPU ms) and {w}x{h} primary rays (from outside; the stadium from inside, at its sphere), median of {} runs after a warm-up\n\n\
         | family | triangles | grid | references | memory MiB | {} | build ms | traversal ms | Mrays/s |\n|---|---|---|---|---|{}---|---|---|\n",
        ctx.info.name, a.runs, STAGE_NAMES.join(" | "), "---|".repeat(6)
    );
    let mut build_series = Vec::new();
    let mut trace_series = Vec::new();
    for &family in &a.families {
        let (mut bpts, mut tpts) = (Vec::new(), Vec::new());
        for &n in &sizes {
            let scene = generate(family, n);
            let tris = scene.triangle_count();
            let gs = match GpuScene::upload(&ctx, &scene) {
                Ok(g) => g,
                Err(e) => {
                    let _ = writeln!(md, "| {family:?} | {tris} | refused: {e:#} |");
                    continue;
                }
            };
            let mut builds = Vec::new();
            let mut grid = None;
            let mut refused = None;
            clock.settle(&ctx)?;
            for _ in 0..=a.runs {
                match kernels.build(&ctx, &gs, &BuildOptions::default()) {
                    Ok((g, t)) => {
                        builds.push(t);
                        grid = Some(g);
                    }
                    Err(e) => {
                        refused = Some(e);
                        break;
                    }
                }
            }
            let (Some(grid), None) = (grid, refused.as_ref()) else {
                let _ = writeln!(
                    md,
                    "| {family:?} | {tris} | refused: {:#} |",
                    refused.unwrap()
                );
                continue;
            };
            builds.remove(0);
            let cam = cameras::default_view(&scene);
            clock.settle(&ctx)?;
            let t = median(after_warmup(a.runs, || {
                Ok(tracer
                    .trace_camera(&ctx, &gs, &grid, &cam, w, h, &opts)?
                    .gpu_ms)
            })?);
            let b = median(builds.iter().map(|b| b.gpu_total_ms).collect());
            let stages: Vec<String> = (0..6)
                .map(|i| {
                    format!(
                        "{:.4}",
                        median(builds.iter().map(|b| b.stages_ms[i]).collect())
                    )
                })
                .collect();
            let p = &grid.params;
            let _ = writeln!(
                md,
                "| {family:?} | {tris} | {}x{}x{} | {} | {:.1} | {} | {b:.4} | {t:.4} | {:.1} |",
                p.res[0],
                p.res[1],
                p.res[2],
                p.total_refs(),
                grid.memory_bytes() as f64 / 1048576.0,
                stages.join(" | "),
                (w * h) as f64 / (t * 1e3)
            );
            bpts.push((tris as f64, b));
            tpts.push((tris as f64, t));
        }
        build_series.push(Series {
            name: format!("{family:?} build"),
            points: bpts,
        });
        trace_series.push(Series {
            name: format!("{family:?} traversal"),
            points: tpts,
        });
    }
    ctx.check_validation()?;
    if let Some(p) = &a.markdown {
        std::fs::write(p, &md).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    if let Some(p) = &a.plot {
        build_series.extend(trace_series);
        line_plot(
            p,
            &format!("GPU time against triangles ({})", ctx.info.name),
            "triangles",
            "GPU ms",
            &build_series,
            true,
            true,
        )?;
    }
    print!("{md}");
    Ok(())
}

pub fn default_families() -> Vec<Family> {
    vec![
        Family::Sphere,
        Family::Terrain,
        Family::Soup,
        Family::Stadium,
    ]
}
