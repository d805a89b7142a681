//! The grid build's stages of its own (scan and sort are the generic primitives in `prims`), one
//! file each: a `#[repr(C)]` push-constant struct matching its shader in `glsl/grid/`, its kernel,
//! the buffers it produces sized exactly, and a `record` call.

mod bounds;
mod cell_ranges;
mod count;
mod write_pairs;

pub use bounds::Bounds;
pub use cell_ranges::CellRanges;
pub use count::Count;
pub use write_pairs::{Pairs, WritePairs};
