//! What the command files share: loading a scene with a spinner, opening the device, the backend
//! options from the arguments, the clock-settling plan and the JSON report.

use super::args::{GpuArgs, GridArgs, JsonArg, StructureArgs, TraversalArgs};
use crate::backend::{BackendOptions, Gpu, Structure};
use crate::grid::two_level::Prefer;
use crate::measure::clock::ClockSettler;
use crate::measure::report::{write_json, Header};
use crate::scene::Scene;
use crate::traverse::TraceOptions;
use crate::vk::ContextOptions;
use anyhow::Result;
use serde::Serialize;

/// Loads a scene with a spinner on the terminal (large OBJ files take a while to parse).
pub fn load_scene(spec: Option<&str>) -> Result<Scene> {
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

/// The device a command asked for, with the build kernels at `build_workgroup` invocations and,
/// with `ray_tracing`, the driver's pipeline enabled where the device has it.
pub fn open_gpu(gpu: &GpuArgs, build_workgroup: u32, ray_tracing: bool) -> Result<Gpu> {
    Gpu::open(
        &ContextOptions {
            validate: gpu.validate,
            device: gpu.device.clone(),
            ray_tracing,
            kernel_stats: gpu.kernel_stats,
        },
        build_workgroup,
    )
}

/// Backend options of the grid and traversal arguments; `default` is the command's structure
/// where `--structure` is not given, `prefer` its leaf-density preset where neither
/// `--leaf-density` nor `--prefer` is.
pub fn backend_options(
    g: &GridArgs,
    t: &TraversalArgs,
    default: Structure,
    prefer: Prefer,
) -> Result<BackendOptions> {
    g.structure.single(default)?;
    let mut o = BackendOptions {
        intersector: t.intersect,
        density: g.density,
        max_cells: g.max_cells,
        build_timing: g.build_timing,
        trace: TraceOptions {
            workgroup: t.workgroup,
            mode: t.mode,
            persistent_groups: t.persistent_groups,
            subgroup_size: t.subgroup_size,
            intersector: t.intersect,
            any_hit: false,
        },
        grid_params: None,
        ..Default::default()
    };
    g.structure.apply(&mut o, default, prefer);
    Ok(o)
}

/// Backend options of the grid arguments (density, cell cap, one structure), the launch default.
pub fn grid_options(g: &GridArgs) -> Result<BackendOptions> {
    let mut o = structure_options(&g.structure)?;
    (o.density, o.max_cells) = (g.density, g.max_cells);
    o.build_timing = g.build_timing;
    Ok(o)
}

/// Backend options with the one structure (and its parameters) `s` names, everything else default
/// (the two-level grid where none is given, built for a fast build unless `--prefer` says
/// otherwise).
pub fn structure_options(s: &StructureArgs) -> Result<BackendOptions> {
    s.single(Structure::TwoLevel)?;
    let mut o = BackendOptions::default();
    s.apply(&mut o, Structure::TwoLevel, Prefer::FastBuild);
    Ok(o)
}

/// Writes the report where `--json` asked, if it did; returns whether it went to stdout (so the
/// text report should not).
pub fn json<T: Serialize>(
    arg: &JsonArg,
    header: impl FnOnce() -> Header,
    result: &T,
) -> Result<bool> {
    match &arg.json {
        None => Ok(false),
        Some(dest) => {
            write_json(dest, &header(), result)?;
            Ok(dest.as_os_str() == "-")
        }
    }
}

/// A settle closure for measurement plans: brings the GPU's clocks up before timed GPU blocks.
pub fn settler(gpu: &Gpu) -> Result<impl FnMut() -> Result<()> + '_> {
    let mut clock = ClockSettler::new(&gpu.ctx)?;
    Ok(move || clock.settle(&gpu.ctx).map(|_| ()))
}
