//! `gridray render` and `gridray build`: the library builds (and traces and shades) the frame;
//! this prints its report, writes the image, and fails on a failed accuracy check.

use super::args::{positive_runs, BuildArgs, RenderArgs, TraversalArgs};
use super::output::{backend_options, json, load_scene, open_gpu};
use crate::backend::Structure;
use crate::measure::report::Header;
use crate::render::{self, write_image, FrameOptions, FrameReport};
use crate::scene::Camera;
use anyhow::Result;
use std::path::Path;
use std::time::Instant;

pub fn render(a: &RenderArgs) -> Result<()> {
    positive_runs(a.runs)?;
    crate::render::image_out::kind_of(&a.output)?;
    if let Some(scene) = &a.scene {
        crate::output::refuse_inputs(&a.output, &[Path::new(scene)])?;
    }
    let camera = a.camera.as_deref().map(Camera::parse).transpose()?;
    let t0 = Instant::now();
    let scene = load_scene(a.scene.as_deref())?;
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    let gpu = open_gpu(&a.gpu, a.grid.build_workgroup, false)?;
    let opts = FrameOptions {
        size: a.size,
        runs: a.runs,
        camera,
        backend: backend_options(&a.grid, &a.traversal)?,
        check_rays: a.check_rays,
        path: a.path_options(),
    };
    let bar = indicatif::ProgressBar::new(a.spp as u64).with_message("samples");
    let (mut report, image) = render::render(&gpu, &scene, &opts, |s| bar.set_position(s as u64))?;
    bar.finish_and_clear();
    report.load_ms = load_ms;
    // Nothing is written when the validation layer complained (render() checked).
    write_image(&a.output, image.width, image.height, &image.rgb)?;
    report.output = Some(a.output.display().to_string());
    let header = || Header::new(Some(&gpu.ctx.info), vec![scene.name.clone()]);
    if !json(&a.json, header, &report)? {
        print(&report, &gpu.ctx.info, Some(&a.traversal));
    }
    render::check(&report)
        .map_err(|e| e.context(format!("the image was written to {}", a.output.display())))
}

pub fn build(a: &BuildArgs) -> Result<()> {
    positive_runs(a.runs)?;
    let t0 = Instant::now();
    let scene = load_scene(a.scene.as_deref())?;
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    let gpu = open_gpu(&a.gpu, a.grid.build_workgroup, false)?;
    let opts = FrameOptions {
        size: [1, 1],
        runs: a.runs,
        camera: None,
        backend: {
            let mut o = crate::backend::BackendOptions {
                density: a.grid.density,
                max_cells: a.grid.max_cells,
                ..Default::default()
            };
            a.grid.structure.single()?;
            a.grid.structure.apply(&mut o);
            o
        },
        check_rays: 0,
        path: Default::default(),
    };
    let mut report = render::build_only(&gpu, &scene, &opts)?;
    report.load_ms = load_ms;
    let header = || Header::new(Some(&gpu.ctx.info), vec![scene.name.clone()]);
    if !json(&a.json, header, &report)? {
        print(&report, &gpu.ctx.info, None);
    }
    Ok(())
}

fn print(r: &FrameReport, dev: &crate::vk::DeviceInfo, t: Option<&TraversalArgs>) {
    println!(
        "device      {} ({} {})",
        dev.name,
        dev.driver_name,
        dev.driver_info.trim()
    );
    println!(
        "scene       {}: {} triangles, {} vertices (loaded in {:.1} ms)",
        r.scene, r.triangles, r.vertices, r.load_ms
    );
    for line in r.structure_lines() {
        println!("{line}");
    }
    println!(
        "memory      {:.3} MiB structure ({} bytes, {:.1} per triangle), {:.3} MiB peak build scratch",
        r.structure_bytes as f64 / 1048576.0,
        r.structure_bytes,
        r.structure_bytes_per_triangle,
        r.build_scratch_bytes as f64 / 1048576.0
    );
    if let Some(s) = &r.stats {
        println!(
            "{:<11} {} empty ({:.1}%), max {} and mean {:.2} triangles per non-empty cell",
            if r.structure == Structure::TwoLevel {
                "leaf cells"
            } else {
                "cells"
            },
            s.empty_cells,
            100.0 * s.empty_fraction,
            s.max_per_cell,
            s.mean_per_nonempty_cell
        );
    }
    print_stages(r);
    if let (Some(tr), Some(t)) = (&r.trace, t) {
        println!(
            "traversal   {:.4} ms GPU for {}x{} rays ({:?}, workgroup {}x{}, {:?} test): {:.2} Mrays/s, {} hits (host wall {:.2} ms)",
            tr.gpu_ms, tr.width, tr.height, tr.mode, tr.workgroup[0], tr.workgroup[1], t.intersect, tr.mrays_per_s, tr.hits, tr.host_ms
        );
        if tr.finished_on_cpu > 0 {
            println!(
                "            {} rays needed more loop iterations than this device runs in one shader invocation; the CPU mirror of the kernel answered them",
                tr.finished_on_cpu
            );
        }
        let acc = &tr.accuracy;
        if acc.rays > 0 {
            println!(
                "accuracy    {} rays vs float64 brute force: {} false misses, {} false hits, {} wrong ids; t rel. error median {:.2e}, p99 {:.2e}, max {:.2e}",
                acc.rays, acc.false_misses, acc.false_hits, acc.wrong_ids, acc.t_rel_err_median, acc.t_rel_err_p99, acc.t_rel_err_max
            );
        }
    }
    if let Some(o) = &r.output {
        println!("image       {o}");
    }
}

fn print_stages(r: &FrameReport) {
    let many = r.runs > 1;
    let runs = if many {
        format!(", median of {} runs", r.runs)
    } else {
        String::new()
    };
    println!("build stage         GPU ms{runs}");
    for s in &r.build_stages {
        if many {
            println!(
                "  {:<16} {:>10.4}   (min {:.4}, max {:.4})",
                s.name, s.ms.median_ms, s.ms.min_ms, s.ms.max_ms
            );
        } else {
            println!("  {:<16} {:>10.4}", s.name, s.ms.median_ms);
        }
    }
    println!(
        "  {:<16} {:>10.4}   (host wall {:.3} ms)",
        "build total", r.build.median_ms, r.build_host_ms
    );
}
