//! The grid builds' stages of their own (scan and sort are the generic primitives in `prims`), one
//! file each: a `#[repr(C)]` push-constant struct matching its shader in `glsl/grid/`, its kernel,
//! the buffers it produces sized exactly, and a `record` call. The `leaf_*` stages build the second
//! level of the two-level grid.

mod bounds;
mod cell_ranges;
mod count;
mod leaf_bounds;
mod leaf_choose;
mod leaf_count;
mod leaf_pairs;
mod leaf_res;
mod write_pairs;

pub use bounds::Bounds;
pub use cell_ranges::CellRanges;
pub use count::Count;
pub use leaf_bounds::{Extents, LeafBounds};
pub use leaf_choose::{Choice, LeafChoose};
pub use leaf_count::{LeafCount, TopRefs};
pub use leaf_pairs::LeafPairs;
pub use leaf_res::LeafRes;
pub use write_pairs::{Pairs, WritePairs};
