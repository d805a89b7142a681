//! The frame block every path-tracer kernel reads at binding 0 (`FrameBlock` in
//! glsl/render/path.glsl): camera, environment, counts and the device addresses of every buffer.

use bytemuck::{Pod, Zeroable};

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct FrameBlock {
    pub eye: [f32; 4],
    pub corner: [f32; 4],
    pub du: [f32; 4],
    pub dv: [f32; 4],
    pub sky_zenith: [f32; 4],
    pub sky_horizon: [f32; 4],
    pub ground: [f32; 4],
    /// xyz towards the sun; w the cosine of its angular radius.
    pub sun_dir: [f32; 4],
    pub sun_rgb: [f32; 4],
    /// width, height, pixels, samples per pixel.
    pub size: [u32; 4],
    /// seed, bounces, first bounce of Russian roulette, emissive triangles.
    pub cfg: [u32; 4],
    /// total emitted power, ray offset, ambient-occlusion radius, unused.
    pub scalars: [f32; 4],
    pub verts: [u32; 2],
    pub indices: [u32; 2],
    pub normals: [u32; 2],
    pub mat_index: [u32; 2],
    pub materials: [u32; 2],
    pub lights: [u32; 2],
    pub light_cdf: [u32; 2],
    pub texcoords: [u32; 2],
    pub texels: [u32; 2],
    pub rays: [[u32; 2]; 2],
    pub paths: [[u32; 2]; 2],
    pub hits: [u32; 2],
    pub shadow_rays: [u32; 2],
    pub shadow_hits: [u32; 2],
    pub shadow_rgb: [u32; 2],
    pub sample_rgb: [u32; 2],
    pub accum: [u32; 2],
    pub scan: [u32; 2],
    pub stats: [u32; 2],
    pub work: [u32; 2],
    pub shadow_work: [u32; 2],
}

/// Push constants of every path-tracer kernel.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct PassPush {
    pub sample_index: u32,
    pub bounce: u32,
    /// The queue the paths are in.
    pub cur: u32,
    /// Paths a queue holds.
    pub capacity: u32,
    /// First pixel and pixel count of the tile (camera pass).
    pub offset: u32,
    pub count: u32,
    pub _pad: [u32; 2],
}
