//! Peers: the ray tracers a user would otherwise reach for, run on the same triangles and rays as
//! gridray so that every ratio is measured rather than quoted.
//!
//! - [`embree`]: Intel Embree 3 on the CPU (cargo feature `embree`, library `libembree-dev`)
//! - [`khr_rt`]: the driver's Vulkan ray-tracing pipeline, whose acceleration structures the
//!   driver builds (`VK_KHR_ray_tracing_pipeline` + `VK_KHR_acceleration_structure`)
//!
//! Each peer reports itself unavailable, with the reason and what would fix it, rather than failing
//! anything else.

pub mod embree;
pub mod khr_rt;

use crate::traverse::Hit;

/// The hits of one traced batch and the time the peer took for it.
pub struct PeerTrace {
    pub hits: Vec<Hit>,
    /// Wall time on the host for Embree; GPU time between timestamps for the driver pipeline.
    pub ms: f64,
}
