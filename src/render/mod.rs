//! Rendering: one frame built, traced and shaded from the geometric normal, with its report, and
//! images written whole or not at all.

mod frame;
mod shade;
mod summary;

pub use frame::{build_only, check, render, FrameOptions, FrameReport, TraceReport};
pub use shade::{shade, write_png};
