//! Reusable GPU primitives over u32 buffers, each like a build stage (kernels created once,
//! scratch sized per call, a `record` into a recorder): the exclusive prefix sum and the key-value
//! LSD radix sort built on it. Shaders in `glsl/prims/`.

mod scan;
mod sort;

pub use scan::{ScanScratch, Scanner};
pub use sort::{sort_bits, SortMethod, SortScratch, Sorter};
