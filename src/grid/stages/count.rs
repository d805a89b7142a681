//! Stage 2: the number of cells each triangle overlaps, and their exact 64-bit total in the
//! parameter block; where the build keeps spanning triangles, their list.

use super::ItemKernel;
use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/count.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    verts: [u32; 2],
    indices: [u32; 2],
    counts: [u32; 2],
    spanning: [u32; 2],
    triangles: u32,
    _pad: u32,
}

pub struct Count {
    kernel: ItemKernel,
}

impl Count {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(Count {
            kernel: ItemKernel::new::<Push>(ctx, "count", shaders::COUNT, workgroup)?,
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
        spanning: Option<&Buffer>,
    ) -> Result<()> {
        let push = Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            counts: counts.shader_address(),
            spanning: spanning.map_or([0; 2], Buffer::shader_address),
            triangles: scene.triangles,
            _pad: 0,
        };
        self.kernel.dispatch(rec, params, &push, scene.triangles)?;
        match spanning {
            Some(list) => rec.barrier(&[params, counts, list]),
            None => rec.barrier(&[params, counts]),
        }
        Ok(())
    }
}
