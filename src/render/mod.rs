//! Rendering: one frame built, its primary rays traced and judged, and the image path traced on
//! the GPU (`path`), with its report; images written whole or not at all.

mod frame;
pub mod image_out;
pub mod path;
mod summary;

pub use frame::{build_only, check, render, FrameOptions, FrameReport, TraceReport};
pub use image_out::{write_image, write_png};
