//! Uniform grid construction: the six GPU stages of the paper (gpu.rs, with the scan and the radix
//! sort in their own files) and a plain CPU build that is their reference.

mod cpu;
mod gpu;
mod params;
mod scan;
mod sort;

pub use cpu::{build_cpu, build_cpu_with, degenerate, Grid, GridStats};
pub use gpu::{BuildKernels, BuildOptions, BuildTimings, GpuGrid, GpuScene, STAGE_NAMES};
pub use params::{initial_params, params_for_bounds, resolution, GridParams};
pub use scan::Scanner;
pub use sort::{sort_bits, Sorter};

/// Default cap on the total cell count (before the device's binding limit is applied).
pub const DEFAULT_MAX_CELLS: u32 = 1 << 26;
