//! Command-line front end: `render`, `build`, `trace`, `accuracy`, `bench`, `sweep`, `scaling`, `devices`.

mod accuracy;
mod accuracy_cmd;
mod args;
mod bench;
mod clock;
mod devices;
mod peers;
mod plot;
mod render;
mod report;
mod scaling;
mod sweep;
mod trace;

pub use accuracy::{generate_rays, sample_accuracy, spread_sample, Accuracy, Reference};
pub use args::{BenchArgs, Cli, Command, GpuArgs};
pub use bench::run as run_bench;
pub use trace::Backend;

use clap::Parser;

/// Runs the command line; returns the process exit code.
pub fn main() -> i32 {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => render::run(a, false),
        Command::Build(a) => render::run(a, true),
        Command::Devices(a) => devices::run(a),
        Command::Trace(a) => trace::run(a),
        Command::Accuracy(a) => accuracy_cmd::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Scaling(a) => scaling::run(a),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("gridray: error: {e:#}");
            1
        }
    }
}

/// Loads a scene with a spinner on the terminal (large OBJ files take a while to parse).
pub(crate) fn load_scene(spec: Option<&str>) -> anyhow::Result<crate::scene::Scene> {
    let spinner = indicatif::ProgressBar::new_spinner();
    spinner.set_message(format!(
        "loading {}",
        spec.unwrap_or(crate::scene::BUILTIN_NAME)
    ));
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let scene = crate::scene::load(spec);
    spinner.finish_and_clear();
    scene
}

/// The Vulkan device a command asked for, with the grid build pipelines at `workgroup` invocations.
pub(crate) fn open_gpu(
    gpu: &args::GpuArgs,
    workgroup: u32,
) -> anyhow::Result<(crate::vk::Context, crate::grid::BuildKernels)> {
    open_gpu_with(gpu, workgroup, false)
}

/// As [`open_gpu`], with the driver's ray tracing enabled where the device has it (for `khr-rt`).
pub(crate) fn open_gpu_with(
    gpu: &args::GpuArgs,
    workgroup: u32,
    ray_tracing: bool,
) -> anyhow::Result<(crate::vk::Context, crate::grid::BuildKernels)> {
    let ctx = crate::vk::Context::new(&crate::vk::ContextOptions {
        validate: gpu.validate,
        device: gpu.device.clone(),
        ray_tracing,
    })?;
    let kernels = crate::grid::BuildKernels::new(&ctx, workgroup)?;
    Ok((ctx, kernels))
}
