//! `gridray converge`: the library renders the reference and the sample counts and fits the slope;
//! this prints the table and plots relative MSE against GPU time.

use super::args::ConvergeArgs;
use super::output::{grid_options, json, load_scene, open_gpu};
use crate::backend::gpu_grid::GpuGridBackend;
use crate::measure::converge::{run as measure, ConvergeOptions};
use crate::measure::report::Header;
use crate::scene::{cameras, Camera};
use anyhow::Result;

pub fn run(a: &ConvergeArgs) -> Result<()> {
    let camera = a.camera.as_deref().map(Camera::parse).transpose()?;
    let scene = load_scene(a.scene.as_deref())?;
    let camera = camera.unwrap_or_else(|| cameras::default_view(&scene));
    let gpu = open_gpu(&a.gpu, a.grid.build_workgroup, false)?;
    let mut backend = GpuGridBackend::new(&gpu, &scene, &grid_options(&a.grid)?)?;
    let o = ConvergeOptions {
        path: a.path.options(a.size, 1),
        reference_spp: a.reference_spp,
        reference: a.reference.clone(),
        max_spp: a.max_spp,
    };
    let bar = indicatif::ProgressBar::new_spinner();
    let r = measure(&gpu.ctx, &mut backend, &scene, &camera, &o, |m| {
        bar.set_message(m.to_string())
    })?;
    bar.finish_and_clear();
    let device = &gpu.ctx.info.name;
    if let Some(p) = &a.plot {
        r.plot(p, device)?;
    }
    let header = || Header::new(Some(&gpu.ctx.info), vec![scene.name.clone()]);
    if !json(&a.json, header, &r)? {
        print!("{}", r.markdown(device));
    }
    Ok(())
}
