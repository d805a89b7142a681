//! One interface over every tracer gridray runs: something that builds over a scene and answers
//! closest-hit and any-hit queries on batches of rays, reporting its build time (with the clock it
//! was measured on), its memory, its device and the largest batch it takes. Backends are created
//! by name with [`create`]; one that this build or device cannot run is an
//! [`Error::Unavailable`] naming the reason and what would fix it, the same everywhere.
//!
//! - [`gpu_grid`]: gridray's GPU grid build and 3D-DDA kernel
//! - [`cpu_grid`]: the CPU mirror of both, over all cores
//! - [`embree`]: Intel Embree 3 on the CPU (cargo feature `embree`)
//! - [`khr_rt`]: the driver's Vulkan ray-tracing pipeline and acceleration structures

pub mod cpu_grid;
pub mod embree;
pub mod gpu_grid;
pub mod khr_rt;

use crate::error::Error;
use crate::grid::{BuildKernels, GridParams, DEFAULT_MAX_CELLS};
use crate::ray::{Hit, Ray};
use crate::scene::Scene;
use crate::traverse::{Intersector, TraceMode, TraceOptions};
use crate::vk::{Context, ContextOptions, HostStats, PassTime};
use anyhow::Result;
use serde::Serialize;

/// A backend by the name the command line uses (`--backend`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum BackendKind {
    /// The Vulkan grid build and traversal kernel.
    Gpu,
    /// The CPU mirror of both, over all cores.
    Cpu,
    /// Intel Embree 3 on all cores (cargo feature `embree`).
    Embree,
    /// The driver's Vulkan ray-tracing pipeline and acceleration structures.
    KhrRt,
}

impl BackendKind {
    /// Whether the backend runs on the Vulkan device.
    pub fn needs_gpu(self) -> bool {
        matches!(self, BackendKind::Gpu | BackendKind::KhrRt)
    }
}

/// Which of gridray's acceleration structures its own backends build (`--structure`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Structure {
    /// One uniform grid (the paper's structure).
    Uniform,
    /// A coarse uniform grid with a uniform leaf grid per cell, sized by the cell's triangles (the
    /// default but for `render`, which takes the irregular grid: on the H100 it traces every ray
    /// set of every bench scene faster than the uniform grid, see docs/structures.md).
    #[default]
    TwoLevel,
    /// The two-level grid's leaf cells merged where the cost model says so, and expanded over
    /// neighbours that hold no other triangles.
    Irregular,
}

impl Structure {
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Structure::Uniform => "uniform",
            Structure::TwoLevel => "two-level",
            Structure::Irregular => "irregular",
        }
    }

    /// Whether it is built over a top level and a leaf level (two-level and irregular).
    pub fn has_leaves(self) -> bool {
        !matches!(self, Structure::Uniform)
    }

    /// The density of its (top-level) uniform grid in `opts`.
    pub fn grid_density(self, opts: &BackendOptions) -> f32 {
        if self.has_leaves() {
            opts.top_density
        } else {
            opts.density
        }
    }
}

/// What times were measured with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clock {
    /// GPU timestamps around the work on the device.
    GpuTimestamps,
    /// Host wall time.
    HostWall,
}

impl std::fmt::Display for Clock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Clock::GpuTimestamps => "GPU timestamps",
            Clock::HostWall => "host wall",
        })
    }
}

/// Options every backend reads what applies to it from.
#[derive(Clone, Debug)]
pub struct BackendOptions {
    /// gridray's test; for Embree, `Watertight` selects its robust mode, `Mt` its default flags.
    pub intersector: Intersector,
    /// Which structure gridray's backends build.
    pub structure: Structure,
    /// Grid density (gridray's uniform grid).
    pub density: f32,
    /// Top-level density of the two-level grid.
    pub top_density: f32,
    /// Leaf density of the two-level grid (and of the irregular grid's start).
    pub leaf_density: f32,
    /// The most spanning triangles the two-level and irregular grids keep out of their cells
    /// (`TwoLevelOptions::spanning`).
    pub spanning: u32,
    /// Merge and expansion of the irregular grid.
    pub irregular: crate::grid::irregular::IrregularOptions,
    /// Where the GPU grid's traversal reads the triangles.
    pub triangles: crate::grid::TriLayout,
    /// Grid cell cap (gridray's backends; the device's binding limit lowers it further).
    pub max_cells: u32,
    /// How the GPU grid's builds are timed.
    pub build_timing: crate::grid::BuildTiming,
    /// Traversal launch of the GPU grid (its intersector and any-hit fields are overridden).
    pub trace: TraceOptions,
    /// The CPU mirror builds over these parameters instead of its own, so that it walks exactly
    /// the cells the GPU grid does.
    pub grid_params: Option<GridParams>,
}

impl Default for BackendOptions {
    fn default() -> Self {
        BackendOptions {
            intersector: Intersector::Watertight,
            structure: Structure::default(),
            density: 5.0,
            top_density: crate::grid::two_level::DEFAULT_TOP_DENSITY,
            leaf_density: crate::grid::two_level::DEFAULT_LEAF_DENSITY,
            spanning: crate::grid::two_level::Prefer::FastBuild.spanning(),
            irregular: Default::default(),
            triangles: crate::grid::TriLayout::or_env(crate::grid::TriLayout::Indexed),
            max_cells: DEFAULT_MAX_CELLS,
            build_timing: Default::default(),
            trace: TraceOptions::default(),
            grid_params: None,
        }
    }
}

impl BackendOptions {
    /// The GPU grid's traversal in `mode` with `workgroup`, everything else default.
    pub fn launch(mode: TraceMode, workgroup: [u32; 2]) -> Self {
        BackendOptions {
            trace: TraceOptions {
                mode,
                workgroup,
                ..Default::default()
            },
            ..Default::default()
        }
    }
}

/// One build: its total, the clock it was measured with, and its stages where it has any.
#[derive(Clone, Debug, Serialize)]
pub struct BuildReport {
    pub ms: f64,
    pub clock: Clock,
    pub stages: Vec<PassTime>,
    /// Host wall time of the whole build (allocation and readbacks included).
    pub host_ms: f64,
    /// Peak temporary bytes during the build, where known.
    pub scratch_bytes: u64,
    /// Where `host_ms` went, for gridray's GPU builds (buffers, submissions, timestamps: `HostStats`).
    pub host: HostStats,
}

impl BuildReport {
    /// A build timed on the host as a whole.
    pub fn host(ms: f64) -> Self {
        BuildReport {
            ms,
            clock: Clock::HostWall,
            stages: Vec::new(),
            host_ms: ms,
            scratch_bytes: 0,
            host: HostStats::default(),
        }
    }
}

/// The hits of one traced batch, in ray order, and the time it took.
pub struct Traced {
    pub hits: Vec<Hit>,
    /// On the backend's clock: GPU time of the launches, or host wall time.
    pub ms: f64,
    /// Host wall time including transfers.
    pub host_ms: f64,
    /// Rays the device stopped at its loop budget (llvmpipe), answered by the CPU mirror instead.
    pub finished_on_cpu: usize,
}

/// How much repetition a measurement of the backend is worth: the CPU mirror is slow enough that
/// a few builds and one trace say what there is to say.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Repeats {
    /// A warm-up, then the runs asked for.
    Full,
    /// At most three builds and one trace, without a warm-up.
    Few,
}

/// A tracer built over one scene.
pub trait Backend {
    /// The name reports use: `gridray`, `gridray-cpu` (uniform grid), `gridray-two-level`,
    /// `gridray-cpu-two-level`, `gridray-irregular`, `gridray-cpu-irregular`, `embree`,
    /// `embree-robust`, `khr-rt`.
    fn label(&self) -> &'static str;
    /// The device it runs on, in words.
    fn device(&self) -> String;
    /// The clock its build and trace times are measured with.
    fn clock(&self) -> Clock;
    /// The build made when it was created (or by the last `rebuild`).
    fn build_report(&self) -> &BuildReport;
    /// Builds again over the same scene (into the same memory where it can), for build timings.
    fn rebuild(&mut self) -> Result<BuildReport>;
    /// Bytes of the structure traversal reads, where known.
    fn memory_bytes(&self) -> Option<u64>;
    /// Most rays one `trace` call takes.
    fn max_batch(&self) -> usize;
    /// Closest hits of `rays` in order, or with `any_hit` whether anything lies in [tmin, tmax].
    /// At most `max_batch()` rays.
    fn trace(&mut self, rays: &[Ray], any_hit: bool) -> Result<Traced>;
    /// A second build variant, timed but not traced (the driver's `PREFER_FAST_BUILD`).
    fn alternative_build(&mut self) -> Result<Option<f64>> {
        Ok(None)
    }
    /// The grid's parameters, for gridray's grids.
    fn grid_params(&self) -> Option<GridParams> {
        None
    }
    /// The work each ray's walk does (cells visited, triangle tests), for backends that can count
    /// it (gridray's CPU mirror, which walks as the kernel does).
    fn work(&self, _rays: &[Ray]) -> Option<Vec<crate::traverse::Work>> {
        None
    }
    fn repeats(&self) -> Repeats {
        Repeats::Full
    }
    /// Fails if the device's validation layer reported anything so far.
    fn finish(&self) -> Result<()> {
        Ok(())
    }

    /// Any number of rays, in batches of at most `max_batch()`; times add up.
    fn trace_all(&mut self, rays: &[Ray], any_hit: bool) -> Result<Traced> {
        if rays.len() <= self.max_batch() {
            return self.trace(rays, any_hit);
        }
        let mut out = Traced {
            hits: Vec::with_capacity(rays.len()),
            ms: 0.0,
            host_ms: 0.0,
            finished_on_cpu: 0,
        };
        for chunk in rays.chunks(self.max_batch().max(1)) {
            let t = self.trace(chunk, any_hit)?;
            out.hits.extend(t.hits);
            out.ms += t.ms;
            out.host_ms += t.host_ms;
            out.finished_on_cpu += t.finished_on_cpu;
        }
        Ok(out)
    }
}

/// The Vulkan device the GPU backends share, with the grid build kernels.
pub struct Gpu {
    pub ctx: Context,
    pub kernels: BuildKernels,
}

impl Gpu {
    /// Opens the device; `ContextOptions::ray_tracing` enables the driver's pipeline for `khr-rt`.
    pub fn open(opts: &ContextOptions, build_workgroup: u32) -> Result<Gpu> {
        let ctx = Context::new(opts)?;
        let kernels = BuildKernels::new(&ctx, build_workgroup)?;
        Ok(Gpu { ctx, kernels })
    }
}

/// Why `kind` cannot run here (with `gpu` the device it would use), if it cannot.
pub fn unavailable(kind: BackendKind, gpu: Option<&Gpu>) -> Option<Error> {
    let missing_gpu = || Error::Unavailable {
        backend: name(kind),
        reason: "it needs a Vulkan device and none was opened".into(),
        hint: "open one (every GPU command does)".into(),
    };
    match kind {
        BackendKind::Cpu => None,
        BackendKind::Embree => embree::unavailable(),
        BackendKind::Gpu => gpu.is_none().then(missing_gpu),
        BackendKind::KhrRt => match gpu {
            None => Some(missing_gpu()),
            Some(g) => g
                .ctx
                .ray_tracing_unavailable()
                .map(|reason| Error::Unavailable {
                    backend: "khr-rt",
                    reason,
                    hint: khr_rt::HINT.into(),
                }),
        },
    }
}

/// The command-line name of `kind`.
pub fn name(kind: BackendKind) -> &'static str {
    match kind {
        BackendKind::Gpu => "gpu",
        BackendKind::Cpu => "cpu",
        BackendKind::Embree => "embree",
        BackendKind::KhrRt => "khr-rt",
    }
}

/// Builds backend `kind` over `scene`; the GPU backends run on `gpu`.
pub fn create<'a>(
    kind: BackendKind,
    scene: &'a Scene,
    gpu: Option<&'a Gpu>,
    opts: &BackendOptions,
) -> Result<Box<dyn Backend + 'a>> {
    if let Some(e) = unavailable(kind, gpu) {
        return Err(e.into());
    }
    Ok(match (kind, gpu) {
        (BackendKind::Gpu, Some(g)) => Box::new(gpu_grid::GpuGridBackend::new(g, scene, opts)?),
        (BackendKind::KhrRt, Some(g)) => Box::new(khr_rt::KhrRt::new(&g.ctx, scene)?),
        (BackendKind::Cpu, _) => Box::new(cpu_grid::CpuGridBackend::new(scene, opts, gpu)),
        (BackendKind::Embree, _) => Box::new(embree::EmbreeScene::build(
            scene,
            opts.intersector == Intersector::Watertight,
        )?),
        _ => unreachable!("unavailable() covers GPU backends without a device"),
    })
}
