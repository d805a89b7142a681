//! `gridray render` and `gridray build`: the library builds (and traces and shades) the frame;
//! this prints its report, writes the image, and fails on a failed accuracy check.

use super::args::{positive_runs, BuildArgs, RenderArgs, TraversalArgs};
use super::output::{backend_options, grid_options, json, load_scene, open_gpu};
use crate::backend::Structure;
use crate::grid::two_level::Prefer;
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
        backend: backend_options(
            &a.grid,
            &a.traversal,
            Structure::Irregular,
            Prefer::FastTrace,
        )?,
        check_rays: a.check_rays,
        path: a.path.options(a.size, a.spp),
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
        backend: grid_options(&a.grid)?,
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
    print!("{}", r.text(dev, t.map(|t| t.intersect)));
}
