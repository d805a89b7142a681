//! `gridray converge`: the library renders the reference and the sample counts and fits the slope;
//! this prints the table and plots relative MSE against GPU time.

use super::args::ConvergeArgs;
use super::output::{json, load_scene, open_gpu};
use crate::backend::gpu_grid::GpuGridBackend;
use crate::measure::converge::{run as measure, ConvergeOptions};
use crate::measure::plot::{line_plot, Series};
use crate::measure::report::Header;
use crate::render::path::PathOptions;
use crate::scene::{cameras, Camera};
use anyhow::Result;

pub fn run(a: &ConvergeArgs) -> Result<()> {
    let camera = a.camera.as_deref().map(Camera::parse).transpose()?;
    let scene = load_scene(a.scene.as_deref())?;
    let camera = camera.unwrap_or_else(|| cameras::default_view(&scene));
    let gpu = open_gpu(&a.gpu, a.grid.build_workgroup, false)?;
    let mut opts = crate::backend::BackendOptions {
        density: a.grid.density,
        max_cells: a.grid.max_cells,
        ..Default::default()
    };
    a.grid.structure.single()?;
    a.grid.structure.apply(&mut opts);
    let mut backend = GpuGridBackend::new(&gpu, &scene, &opts)?;
    let o = ConvergeOptions {
        path: PathOptions {
            width: a.size[0],
            height: a.size[1],
            bounces: a.bounces,
            seed: a.seed,
            mode: a.shade,
            ..Default::default()
        },
        reference_spp: a.reference_spp,
        reference: a.reference.clone(),
        max_spp: a.max_spp,
    };
    let bar = indicatif::ProgressBar::new_spinner();
    let r = measure(&gpu.ctx, &mut backend, &scene, &camera, &o, |m| {
        bar.set_message(m.to_string())
    })?;
    bar.finish_and_clear();
    if let Some(p) = &a.plot {
        let series = [Series {
            name: "relative MSE".into(),
            points: r.points.iter().map(|p| (p.gpu_ms, p.rel_mse)).collect(),
        }];
        let title = format!(
            "{}: relative MSE against GPU time, slope {:.2} ({})",
            r.scene, r.slope_time, gpu.ctx.info.name
        );
        line_plot(p, &title, "GPU ms", "relative MSE", &series, true, true)?;
    }
    let header = || Header::new(Some(&gpu.ctx.info), vec![scene.name.clone()]);
    if !json(&a.json, header, &r)? {
        println!(
            "{} at {}x{} against a reference of {} on {}",
            r.scene, r.width, r.height, r.reference, gpu.ctx.info.name
        );
        println!("| spp | GPU ms | relative MSE |\n|---|---|---|");
        for p in &r.points {
            println!("| {} | {:.3} | {:.3e} |", p.spp, p.gpu_ms, p.rel_mse);
        }
        println!("slope of log relMSE: {:.3} against log GPU time, {:.3} against log samples (expected -1)", r.slope_time, r.slope_spp);
    }
    Ok(())
}
