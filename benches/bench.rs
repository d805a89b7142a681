//! `cargo bench`: builds the grid and traces one 1024x1024 primary-ray frame for the built-in scene
//! and every shared scene found next to the checkout, printing GPU medians of 5 runs after a warm-up.
//! Scenes that are absent are skipped with a note.

use gridray::grid::{BuildKernels, BuildOptions, GpuScene, STAGE_NAMES};
use gridray::render::Camera;
use gridray::traverse::{TraceOptions, Tracer};
use gridray::vk::{Context, ContextOptions};
use std::path::Path;

const RUNS: usize = 5;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let ctx = Context::new(&ContextOptions::from_env())?;
    let kernels = BuildKernels::new(&ctx, 256)?;
    let mut tracer = Tracer::default();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes");
    let mut specs = vec!["builtin".to_string()];
    for s in [
        "bunny/bunny.obj",
        "sponza/sponza.obj.gz",
        "sibenik/sibenik.obj.gz",
        "conference/conference.obj.gz",
        "dragon/dragon.obj.gz",
        "teapot/teapot.obj",
    ] {
        let p = root.join(s);
        if p.exists() {
            specs.push(p.display().to_string());
        } else {
            println!("skipping {s}: not found under {}", root.display());
        }
    }
    println!("device: {}", ctx.info.name);
    println!(
        "{:<12} {:>9} {}  {:>9} {:>10} {:>9}",
        "scene",
        "tris",
        STAGE_NAMES.map(|s| format!("{s:>11}")).join(""),
        "build ms",
        "trace ms",
        "Mrays/s"
    );
    for spec in specs {
        let scene = gridray::scene::load(Some(&spec))?;
        let gs = GpuScene::upload(&ctx, &scene)?;
        let mut stages = vec![Vec::new(); 6];
        let mut totals = Vec::new();
        let mut grid = None;
        for i in 0..=RUNS {
            let (g, t) = kernels.build(&ctx, &gs, &BuildOptions::default())?;
            if i > 0 {
                for (s, v) in stages.iter_mut().zip(t.stages_ms) {
                    s.push(v);
                }
                totals.push(t.gpu_total_ms);
            }
            grid = Some(g);
        }
        let grid = grid.unwrap();
        let cam = scene.camera.unwrap_or_else(|| {
            let (lo, hi) = scene.bounds();
            Camera::framing(lo, hi)
        });
        let mut trace = Vec::new();
        for i in 0..=RUNS {
            let r = tracer.trace_camera(
                &ctx,
                &gs,
                &grid,
                &cam,
                1024,
                1024,
                &TraceOptions::default(),
            )?;
            if i > 0 {
                trace.push(r.gpu_ms);
            }
        }
        let t = median(trace);
        let cols: String = stages
            .into_iter()
            .map(|s| format!("{:>11.4}", median(s)))
            .collect();
        println!(
            "{:<12} {:>9} {cols}  {:>9.4} {:>10.4} {:>9.1}",
            scene.name,
            scene.triangle_count(),
            median(totals),
            t,
            1048.576 / t
        );
    }
    Ok(())
}
