//! The two-level grid (Kalojanov, Billeter and Slusallek 2011): a coarse uniform top level built
//! by the paper's six stages, then per top cell a uniform leaf grid whose resolution follows the
//! cell's own triangle count, built by the same count / scan / write pairs / sort / ranges pipeline
//! over the top level's references. Dense regions get fine cells and empty space stays coarse,
//! which is what the uniform grid cannot do on uneven scenes.

mod build;
mod cpu;
pub mod leaf;
pub mod skip;

pub(crate) use build::TOP_SKIP;
pub use build::{GpuTwoLevel, LeafKernels, TwoLevelOptions, TwoLevelSizes, STAGE_NAMES};
pub use cpu::{build_two_level_cpu, TwoLevelGrid};
pub use leaf::LADDER;

use crate::grid::GridParams;
use bytemuck::{Pod, Zeroable};

/// What the two-level grid keeps after the top level's `GridParams` in its parameter buffer
/// (mirror of `struct Level2` in glsl/common.glsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct Level2 {
    pub leaf_begin: [u32; 2],
    pub leaf_cells: [u32; 2],
    /// Leaf cells (low, high word), leaf references (low, high word).
    pub totals: [u32; 4],
    /// x: leaf density.
    pub density: [f32; 4],
    /// x: leaf references kept by the triangle-box test; y: top-level references of the cells
    /// whose fine leaf block would walk in its cell's frame.
    pub kept: [u32; 4],
    /// Device address of the leaf blocks (8 words per top cell).
    pub blocks: [u32; 2],
    /// Device address of the irregular grid's cells (`leaf_cells` is then each leaf cell's cell
    /// id); zero in the two-level grid.
    pub cells: [u32; 2],
    /// xyz: the largest leaf block extent per axis.
    pub max_dims: [u32; 4],
    /// Device address of the irregular grid's sub-cell ranges; zero in the two-level grid.
    pub subs: [u32; 2],
    /// Device address of the irregular grid's copy of each leaf cell's cell (five words per leaf
    /// cell); zero where traversal reads the cells through `leaf_cells`.
    pub slot_cells: [u32; 2],
    /// Device address of the spanning triangles (`GridParams::spanning` of them).
    pub spanning: [u32; 2],
    pub pad: [u32; 2],
}

impl Level2 {
    pub fn leaf_cells(&self) -> u64 {
        self.totals[0] as u64 | ((self.totals[1] as u64) << 32)
    }
    /// Leaf references before the triangle-box test (every leaf cell a triangle's box touches).
    pub fn leaf_box_refs(&self) -> u64 {
        self.totals[2] as u64 | ((self.totals[3] as u64) << 32)
    }
    /// Leaf references the structure keeps.
    pub fn leaf_refs(&self) -> u64 {
        self.kept[0] as u64
    }
    /// Whether the structure over top level `top` uses cell frames (`leaf::cell_frames_on` over
    /// the references the leaf-resolution stage summed into `kept[1]`).
    pub fn cell_frames(&self, top: &crate::grid::GridParams) -> bool {
        leaf::cell_frames_on(top, self.kept[1])
    }
}

/// Bytes per top cell traversal reads: its leaf block (two uvec4) and its first leaf cell.
pub const TOP_CELL_BYTES: u64 = 36;

/// Bytes of the two-level parameter block.
pub const PARAMS_BYTES: u64 = (size_of::<GridParams>() + size_of::<Level2>()) as u64;

/// Default top-level density (cells per triangle): coarse, so that each top cell holds enough
/// triangles for its own leaf resolution to matter.
pub const DEFAULT_TOP_DENSITY: f32 = 0.12;
/// The most spanning triangles (`grid::params::spanning_cut`) the two-level and irregular grids
/// take out of their cells at `Prefer::FastTrace`: every ray tests them once before its walk, so
/// the list stays short; where more span, the structure keeps none. On the H200 (docs/results.md
/// §33) the teapot in a stadium (its 12 walls) traced random rays 3.3x as fast and Conference (4)
/// 11%, for inside and outside rays 14% and 19% slower on the stadium, 7% faster and 4% slower on
/// Conference; the builtin room (29 spanning) and Sponza (24) kept none at 16, and at 32 with
/// theirs traced five of their six bench sets 10-37% slower.
pub const DEFAULT_SPANNING: u32 = 16;
/// The longest list `--spanning` allows (the spanning pass sorts it in one invocation).
pub const MAX_SPANNING: u32 = 256;
/// Default leaf density (leaf cells per reference of a top cell): `Prefer::FastBuild`'s.
pub const DEFAULT_LEAF_DENSITY: f32 = 2.4;
/// `Prefer::FastTrace`'s leaf density. On the H100 (docs/results.md §28) the irregular grid at 6
/// against 2.4 rendered the path tracer's 16-sample frames 1.00-1.21x as fast on all eight scenes
/// (Conference 218.1 -> 193.2 ms, Sponza 226.2 -> 186.9, the Dragon 102.2 -> 91.8) and traced
/// every scene's random rays 1-25% faster, for builds 1.1-2.2x as long (the Dragon 3.0 -> 6.5
/// ms) and 1.6-1.8x the memory. At 8 Conference and Sponza gained 4-5% more and the Dragon
/// nothing, for another 30% of build.
pub const TRACE_LEAF_DENSITY: f32 = 6.0;

/// What the two-level and irregular grids' leaf density is chosen for where none is given, as
/// the driver's acceleration structures are built for fast tracing or for a fast build.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Prefer {
    /// Denser leaves, 6 cells per reference (TRACE_LEAF_DENSITY), a copy of each triangle
    /// (by-triangle) and, in the irregular grid, of each leaf cell's cell: for a structure traced
    /// many times per build, as a path tracer's frame is.
    FastTrace,
    /// 2.4 leaf cells per reference (DEFAULT_LEAF_DENSITY), the scene's indices (indexed): for a
    /// build traced once or a few times.
    FastBuild,
}

impl Prefer {
    pub fn leaf_density(self) -> f32 {
        match self {
            Prefer::FastTrace => TRACE_LEAF_DENSITY,
            Prefer::FastBuild => DEFAULT_LEAF_DENSITY,
        }
    }

    /// Where traversal reads the triangles: a copy per triangle for fast tracing (on the H100 it
    /// traced 23 of 24 bench sets 0.2-8.6% faster at this preset, Sponza's outside rays 3.8%
    /// slower, and rendered 1-2% faster, for 48 bytes per triangle and a pass that made the build
    /// 0.3-2% longer: docs/results.md §30), the scene's indices for a fast build.
    pub fn triangles(self) -> crate::grid::TriLayout {
        match self {
            Prefer::FastTrace => crate::grid::TriLayout::ByTriangle,
            Prefer::FastBuild => crate::grid::TriLayout::Indexed,
        }
    }

    /// Whether the irregular grid keeps a copy of each leaf cell's cell: for fast tracing (on the
    /// H200, with the next reference loaded during each test, every bench set 1.2-7.5% faster at
    /// this preset and render 3-5%, for 1.95-2.32x the structure's memory and a build 0.8-1.3%
    /// longer: docs/results.md §31), not for a fast build.
    pub fn cell_copies(self) -> bool {
        self == Prefer::FastTrace
    }

    /// The most spanning triangles kept out of the cells (`TwoLevelOptions::spanning`):
    /// DEFAULT_SPANNING for fast tracing; none for a fast build, whose leaf levels, no longer
    /// stretched over a floor, took Conference's build 25% longer on the H200 (docs/results.md
    /// §33).
    pub fn spanning(self) -> u32 {
        match self {
            Prefer::FastTrace => DEFAULT_SPANNING,
            Prefer::FastBuild => 0,
        }
    }
}
