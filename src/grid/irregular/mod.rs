//! The irregular grid (after Pérard-Gayot, Kalojanov and Slusallek 2017), built from the two-level
//! grid: every leaf cell starts as a cell; merge rounds join neighbouring cells of the same cross-
//! section where the expected traversal cost drops (the cost model is in `rules`); every cell's
//! box is then expanded over neighbouring leaf cells that hold none of its missing triangles, so a
//! ray leaving a cell skips the empty space beyond it in one step; and the live cells are compacted
//! for traversal. Traversal walks the top level as the two-level grid does and, inside a top cell,
//! goes from cell to cell by looking up the leaf cell past the current cell's exit.

mod build;
mod cpu;
pub mod rules;

pub use build::{
    GpuIrregular, IrregularKernels, IrregularSizes, MergeBlocks, MergePass, STAGE_NAMES,
};
pub use cpu::{build_irregular_cpu, max_dims};

use crate::grid::two_level::leaf::LeafBlock;
use crate::grid::GridParams;

/// How the expansion pass runs (glsl/grid/expand.comp).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExpandLayout {
    /// One invocation per leaf cell writes its map entry, and the live cells' expand.
    Slots,
    /// A pass per leaf cell writes the map and lists the live cells, then one invocation per
    /// live cell expands it.
    Cells,
    /// The same list, then a subgroup per live cell, its lanes taking a layer's leaf cells side by
    /// side.
    Groups,
}

impl ExpandLayout {
    /// The layout of a build over `slots` leaf cells that makes `cells` cells, on a CPU device
    /// or not: on GPUs by live cell from `rules::EXPAND_BY_CELL_FROM` leaf cells, else by
    /// subgroup below `rules::EXPAND_BY_GROUP_BELOW` cells, else by leaf cell; on CPU devices by
    /// live cell.
    pub fn for_build(cpu_device: bool, slots: u32, cells: u32) -> Self {
        if cpu_device || slots >= rules::EXPAND_BY_CELL_FROM {
            ExpandLayout::Cells
        } else if cells < rules::EXPAND_BY_GROUP_BELOW {
            ExpandLayout::Groups
        } else {
            ExpandLayout::Slots
        }
    }

    /// `GRIDRAY_EXPAND`'s layout (for measurements), None where it is unset or unknown.
    pub fn from_env() -> Option<Self> {
        match std::env::var("GRIDRAY_EXPAND").as_deref() {
            Ok("slots") => Some(ExpandLayout::Slots),
            Ok("cells") => Some(ExpandLayout::Cells),
            Ok("groups") => Some(ExpandLayout::Groups),
            _ => None,
        }
    }
}

/// What the irregular build may do beyond the two-level grid it starts from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IrregularOptions {
    pub merge: bool,
    pub expand: bool,
    /// Two cells merge only if their lists hold at most this many references together.
    pub merge_cap: u32,
    /// Work one cell's expansion may spend (leaf cells looked at plus list entries compared).
    pub expand_work: u32,
    /// References the merge's first arena holds beyond the two-level grid's (None, or more than
    /// that: as many again). Rounds append merged lists while the arena has room for a round's worth, and
    /// compact otherwise; this changes the build's memory and speed, never its result (tests
    /// use small values to run the compacting rounds).
    pub arena_slack: Option<u64>,
    /// Cells of one leaf cell with at least this many references get a sub-grid (0: none; see
    /// `rules::SUB_MIN`).
    pub sub_min: u32,
    /// Sub-cells per reference of a cell with a sub-grid (`rules::SUB_DENSITY`).
    pub sub_density: f32,
    /// Traversal reads each leaf cell's cell from a copy per leaf cell (20 bytes each, beside the
    /// map's 4) instead of through the map and the cells: one round of loads per step instead of
    /// two (`stages::CopyCells`).
    pub cell_copies: bool,
    /// The merge rounds after the first level run over work lists where the two-level grid has at
    /// least this many leaf cells (0: always, `u32::MAX`: never; None: the device's default,
    /// `rules::MERGE_LISTS_FROM` on GPUs and always on CPU devices). This changes the build's
    /// speed, never its result (tests use both ends).
    pub merge_lists_from: Option<u32>,
    /// Shared words a top cell's block may take to be merged in shared memory, a workgroup per
    /// block (glsl/grid/merge_blocks.comp); blocks that do not fit, and every block at 0, go to
    /// the rounds over the grid. None: as many as the kernel has (`stages::Merge::block_budget`).
    /// This changes the build's speed, never its result (tests use 0, small budgets and the
    /// default).
    pub merge_block_words: Option<u32>,
    /// How the expansion lays out its invocations (None: by the leaf cells, as
    /// `ExpandLayout::for_build` says; `GRIDRAY_EXPAND=slots|cells|groups` sets it). This changes
    /// the build's speed, never its result (tests use every layout).
    pub expand_layout: Option<ExpandLayout>,
}

impl Default for IrregularOptions {
    fn default() -> Self {
        IrregularOptions {
            merge: true,
            expand: true,
            merge_cap: rules::MERGE_LIST_CAP,
            expand_work: rules::EXPAND_WORK,
            arena_slack: None,
            sub_min: rules::SUB_MIN,
            sub_density: rules::SUB_DENSITY,
            cell_copies: false,
            merge_lists_from: None,
            merge_block_words: None,
            expand_layout: None,
        }
    }
}

impl IrregularOptions {
    /// Parses `merge+expand`, `merge`, `expand` or `none`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (merge, expand) = match s {
            "merge+expand" => (true, true),
            "merge" => (true, false),
            "expand" => (false, true),
            "none" => (false, false),
            _ => {
                return Err(format!(
                    "'{s}': expected merge+expand, merge, expand or none"
                ))
            }
        };
        Ok(IrregularOptions {
            merge,
            expand,
            ..Default::default()
        })
    }

    /// Whether the build makes the copy per leaf cell: `cell_copies`, unless
    /// `GRIDRAY_CELL_COPIES` is `0` or `1` (for tests and measurements).
    pub fn cells_per_leaf(&self) -> bool {
        crate::grid::stages::env_switch("GRIDRAY_CELL_COPIES").unwrap_or(self.cell_copies)
    }

    pub fn name(&self) -> &'static str {
        match (self.merge, self.expand) {
            (true, true) => "merge+expand",
            (true, false) => "merge",
            (false, true) => "expand",
            (false, false) => "none",
        }
    }
}

/// A compacted cell (mirror of the five words per cell in glsl/grid/irregular.glsl): its
/// `[begin, end)` in `refs` and its expanded box in its top cell's leaf space, packed per axis
/// as `lo | hi << 16`. A cell with a sub-grid has `rules::SUB_FLAG | first sub-cell` in `begin`
/// and log2 of its resolution in `end`; its box is one leaf cell, unexpanded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IrregularCell {
    pub begin: u32,
    pub end: u32,
    pub ebox: [u32; 3],
}

impl IrregularCell {
    /// The sub-grid's first sub-cell and log2 resolution, if the cell has one.
    pub fn sub(&self) -> Option<(u32, u32)> {
        (self.begin & rules::SUB_FLAG != 0).then_some((self.begin & !rules::SUB_FLAG, self.end))
    }
}

/// Bytes per compacted cell.
pub const CELL_BYTES: u64 = 20;

/// An irregular grid: the two-level grid's top level and leaf blocks, per leaf cell the cell that
/// holds it (`map`), the cells, and their references.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IrregularGrid {
    pub params: GridParams,
    pub blocks: Vec<LeafBlock>,
    pub leaf_begin: Vec<u32>,
    pub map: Vec<u32>,
    pub cells: Vec<IrregularCell>,
    /// The references: the cells' lists, then the sub-cells'.
    pub refs: Vec<u32>,
    /// `[begin, end)` in `refs` of every sub-cell of the cells' sub-grids (x fastest, each grid
    /// from its cell's first sub-cell); `[0, 0)` where empty.
    pub sub_ranges: Vec<[u32; 2]>,
    /// The two-level grid's leaf cells and references it was built from (for statistics).
    pub leaf_cells: u64,
    pub leaf_refs: u64,
    /// The two-level grid's `cell_frames`: whether leaf levels may walk in their cell's frame.
    pub cell_frames: bool,
    /// The two-level grid's spanning triangles: tested by every ray before its walk.
    pub spanning: Vec<u32>,
}

impl IrregularGrid {
    /// The list of a cell without a sub-grid.
    pub fn cell_refs(&self, id: usize) -> &[u32] {
        let c = self.cells[id];
        debug_assert!(c.sub().is_none());
        &self.refs[c.begin as usize..c.end as usize]
    }

    pub fn range_refs(&self, r: [u32; 2]) -> &[u32] {
        &self.refs[r[0] as usize..r[1] as usize]
    }

    /// Occupancy of the lists a walk tests: the cells without a sub-grid and the sub-cells.
    pub fn stats(&self, triangles: usize) -> crate::grid::GridStats {
        let ranges: Vec<[u32; 2]> = self
            .cells
            .iter()
            .filter(|c| c.sub().is_none())
            .map(|c| [c.begin, c.end])
            .chain(self.sub_ranges.iter().copied())
            .collect();
        crate::grid::GridStats::of(&ranges, self.refs.len(), triangles)
    }

    /// Bytes traversal reads: top cells, the leaf-cell map, the cells, the references, the
    /// parameter block and the spanning list at its capacity.
    pub fn memory_bytes(&self) -> u64 {
        memory_bytes(
            self.blocks.len() as u64,
            self.map.len() as u64,
            self.cells.len() as u64,
            self.sub_ranges.len() as u64,
            self.refs.len() as u64,
        ) + self.params.spanning_bytes()
    }
}

/// Bytes traversal reads: top cells, the leaf-cell map, the cells, the sub-cells' ranges, the
/// references and the parameter block.
pub fn memory_bytes(top_cells: u64, leaf_cells: u64, cells: u64, sub_cells: u64, refs: u64) -> u64 {
    crate::grid::two_level::PARAMS_BYTES
        + top_cells * crate::grid::two_level::TOP_CELL_BYTES
        + leaf_cells * 4
        + cells * CELL_BYTES
        + sub_cells * 8
        + refs * 4
}
