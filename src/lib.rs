//! gridray: a Vulkan compute ray tracer over a uniform grid built in parallel on the GPU.
//!
//! - [`vk`]: the Vulkan layer (all `unsafe` lives there)
//! - [`scene`]: OBJ loading and the built-in scene
//! - [`grid`]: the six-stage GPU grid build and its CPU reference
//! - [`traverse`]: the 3D-DDA traversal kernel, its CPU mirror and a float64 reference
//! - [`peers`]: Embree and the driver's ray-tracing pipeline on the same rays
//! - [`render`]: camera, shading, PNG
//! - [`cli`]: the command-line front end

pub mod cli;
pub mod grid;
pub mod peers;
pub mod render;
pub mod scene;
pub mod traverse;
pub mod vk;

/// SPIR-V of every shader in `glsl/`, compiled by build.rs.
pub mod shaders {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}
