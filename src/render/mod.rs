//! Rendering: a pinhole camera, shading of hits from the geometric normal, and PNG output.

mod camera;
mod shade;

pub use camera::{Basis, Camera};
pub use shade::{shade, write_png};
