//! Grid construction (the two-level grid, whose top level is a uniform grid, is in `two_level/`;
//! the irregular grid built from it in `irregular/`).
//! Uniform grid construction: the six GPU stages of the paper (`build.rs` reads as the six stage
//! calls; the stages of its own are in `stages/`, the scan and radix sort are `prims`) and a plain
//! CPU build that is their reference.

mod build;
mod cpu;
pub mod irregular;
mod params;
pub mod stages;
pub mod two_level;

/// The generic primitives the build uses, re-exported where the build's users look for them.
pub use crate::prims::{sort_bits, Scanner, SortMethod, Sorter};
pub use build::{
    BesideStages, BuildKernels, BuildOptions, BuildTiming, BuildTimings, GpuGrid, GpuScene,
    UniformSizes, STAGE_NAMES,
};
pub use cpu::{build_cpu, build_cpu_with, degenerate, params_for_scene, Grid, GridStats};
pub use params::{initial_params, params_for_bounds, resolution, GridParams};
pub use stages::{GatheredTris, TriLayout, COPY_CELLS_STAGE, GATHERED_BYTES, GATHER_STAGE};

/// Default cap on the total cell count (before the device's binding limit is applied).
pub const DEFAULT_MAX_CELLS: u32 = 1 << 26;
