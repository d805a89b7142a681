//! `gridray render` and `gridray build`.

use super::accuracy::{sample_accuracy, Accuracy};
use super::args::RenderArgs;
use super::report::{median, Report};
use crate::grid::{BuildOptions, GpuScene};
use crate::render::{shade, write_png, Camera};
use crate::traverse::{TraceOptions, Tracer};
use anyhow::{bail, Result};
use std::time::Instant;

pub fn run(a: &RenderArgs, build_only: bool) -> Result<()> {
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let camera = a.camera.as_deref().map(Camera::parse).transpose()?;
    let load_start = Instant::now();
    let scene = super::load_scene(a.scene.as_deref())?;
    let load_ms = load_start.elapsed().as_secs_f64() * 1e3;
    let (ctx, kernels) = super::open_gpu(&a.gpu, a.build_workgroup)?;
    let gpu_scene = GpuScene::upload(&ctx, &scene)?;
    let opts = BuildOptions {
        density: a.density,
        max_cells: a.max_cells,
        workgroup: a.build_workgroup,
    };

    let repeats = if a.runs > 1 { a.runs + 1 } else { 1 };
    let mut builds = Vec::new();
    let mut grid = None;
    for _ in 0..repeats {
        let (g, t) = kernels.build(&ctx, &gpu_scene, &opts)?;
        builds.push(t);
        grid = Some(g);
    }
    if a.runs > 1 {
        builds.remove(0);
    }
    let grid = grid.expect("at least one build");
    let mut report = Report::new(&ctx, &scene, &grid, &builds, load_ms, a);
    let mut image = None;
    if build_only {
        let cpu_view = grid.download(&ctx)?;
        report.stats = Some(cpu_view.stats(scene.triangle_count()));
    } else {
        let camera = camera.unwrap_or_else(|| crate::scene::cameras::default_view(&scene));
        camera.check()?;
        let [w, h] = a.size;
        let topts = TraceOptions {
            workgroup: a.workgroup,
            mode: a.mode,
            persistent_groups: a.persistent_groups,
            subgroup_size: a.subgroup_size,
            intersector: a.intersect,
            any_hit: false,
        };
        let mut tracer = Tracer::default();
        let mut times = Vec::new();
        let mut hits = Vec::new();
        for _ in 0..repeats {
            let r = tracer.trace_camera(&ctx, &gpu_scene, &grid, &camera, w, h, &topts)?;
            times.push((r.gpu_ms, r.host_ms));
            hits = r.hits;
        }
        if a.runs > 1 {
            times.remove(0);
        }
        let basis = camera.basis(w, h);
        let img = shade(&scene, &hits, &basis, w, h);
        let accuracy = if a.check_rays > 0 {
            let rays = crate::traverse::raygen::camera_rays(&camera, w, h);
            sample_accuracy(&scene, &rays, &hits, a.check_rays as usize)
        } else {
            Accuracy::default()
        };
        let gpu_ms = median(times.iter().map(|t| t.0).collect());
        let host_ms = median(times.iter().map(|t| t.1).collect());
        report.set_trace(
            w,
            h,
            gpu_ms,
            host_ms,
            hits.iter().filter(|h| h.is_hit()).count(),
            accuracy,
        );
        image = Some(img);
    }
    // Nothing is written when the validation layer complained.
    ctx.check_validation()?;
    if let Some(img) = &image {
        write_png(img, &a.output)?;
        report.output = Some(a.output.display().to_string());
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        report.print();
    }
    Ok(())
}
