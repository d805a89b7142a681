//! The path tracer's own pipelines (glsl/render/*.comp), specialised on the scene's features.

use super::frame::PassPush;
use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, Recorder};
use anyhow::Result;

/// The shader features a frame needs (specialization constants 2-8 of glsl/render/path.glsl).
#[derive(Clone, Copy, Debug)]
pub struct Features {
    pub mode: u32,
    pub materials: bool,
    pub smooth: bool,
    pub emitters: bool,
    pub dielectric: bool,
    pub nee: bool,
    pub textures: bool,
}

pub struct PathKernel {
    kernel: Kernel,
}

const WORKGROUP: u32 = 64;

impl PathKernel {
    fn new(ctx: &Context, name: &'static str, spirv: &'static [u8], f: Features) -> Result<Self> {
        let desc = KernelDesc::new(name, spirv, 1, size_of::<PassPush>() as u32)
            .local(WORKGROUP, 1)
            .spec(2, f.mode)
            .spec(3, f.materials as u32)
            .spec(4, f.smooth as u32)
            .spec(5, f.emitters as u32)
            .spec(6, f.dielectric as u32)
            .spec(7, f.nee as u32)
            .spec(8, f.textures as u32);
        Ok(PathKernel {
            kernel: ctx.kernel(&desc)?,
        })
    }

    /// Records `items` invocations over the frame block, then a barrier over all memory.
    pub fn run(
        &self,
        rec: &mut Recorder,
        frame: &Buffer,
        push: &PassPush,
        items: u32,
    ) -> Result<()> {
        rec.dispatch_linear(
            &self.kernel,
            &[frame],
            bytemuck::bytes_of(push),
            items.div_ceil(WORKGROUP).max(1),
        )?;
        rec.global_barrier();
        Ok(())
    }
}

pub struct PathKernels {
    pub camera: PathKernel,
    pub shade: PathKernel,
    pub connect: PathKernel,
    pub scatter: PathKernel,
    pub accumulate: PathKernel,
}

impl PathKernels {
    pub fn new(ctx: &Context, f: Features) -> Result<Self> {
        Ok(PathKernels {
            camera: PathKernel::new(ctx, "camera", shaders::CAMERA, f)?,
            shade: PathKernel::new(ctx, "shade", shaders::SHADE, f)?,
            connect: PathKernel::new(ctx, "connect", shaders::CONNECT, f)?,
            scatter: PathKernel::new(ctx, "scatter", shaders::SCATTER, f)?,
            accumulate: PathKernel::new(ctx, "accumulate", shaders::ACCUMULATE, f)?,
        })
    }
}
