//! gridray: a Vulkan compute ray tracer over a uniform grid built in parallel on the GPU.
//!
//! Layers, each using only those above it in this list:
//! - [`error`]: the errors the library names
//! - [`ray`]: rays and hits, as the GPU and the RAYS/HITS files store them
//! - [`output`]: output files written whole or not at all, never over an input
//! - [`vk`]: the Vulkan layer (all `unsafe` lives there)
//! - [`scene`]: triangles from OBJ files, procedural families, the built-in room, cameras
//! - [`prims`]: GPU prefix sum and radix sort
//! - [`grid`]: the six-stage GPU grid build and its CPU reference
//! - [`traverse`]: the 3D-DDA traversal kernel, its CPU mirror and a float64 reference
//! - [`backend`]: one interface over every tracer (gridray's GPU grid and CPU mirror, Embree,
//!   the driver's ray-tracing pipeline), created by name
//! - [`measure`]: the float64 judge, ray sets, clock settling, statistics, reports
//! - [`render`]: shading and images
//! - [`cli`]: the command-line front end

pub mod backend;
pub mod cli;
pub mod error;
pub mod grid;
pub mod measure;
pub mod output;
pub mod prims;
pub mod ray;
pub mod render;
pub mod scene;
pub mod traverse;
pub mod vk;

pub use error::Error;

/// SPIR-V of every shader in `glsl/`, compiled by build.rs.
pub mod shaders {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}
