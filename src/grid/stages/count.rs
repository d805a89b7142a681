//! Stage 2: the number of cells each triangle overlaps, and their exact 64-bit total in the
//! parameter block.

use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/count.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    triangles: u32,
}

pub struct Count {
    kernel: Kernel,
    workgroup: u32,
}

impl Count {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new("count", shaders::COUNT, 4, size_of::<Push>() as u32)
            .local(workgroup, 1);
        Ok(Count {
            kernel: ctx.kernel(&desc)?,
            workgroup,
        })
    }

    /// The per-triangle count buffer the stage writes (scanned in place into offsets afterwards).
    pub fn output(ctx: &Context, scene: &GpuScene) -> Result<Buffer> {
        ctx.buffer(
            "per-triangle counts",
            scene.triangles as u64 * 4,
            MemoryKind::Device,
        )
    }

    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        counts: &Buffer,
    ) -> Result<()> {
        let push = Push {
            triangles: scene.triangles,
        };
        rec.dispatch_linear(
            &self.kernel,
            &[&scene.verts, &scene.indices, params, counts],
            bytemuck::bytes_of(&push),
            scene.triangles.div_ceil(self.workgroup),
        )?;
        rec.barrier(&[params, counts]);
        Ok(())
    }
}
