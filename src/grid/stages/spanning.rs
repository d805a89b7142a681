//! The spanning pass between the count stage and the scan (glsl/grid/spanning.comp): the
//! spanning triangles the count stage listed leave their cells, or all stay where more spanned
//! than the list holds.

use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/spanning.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    counts: [u32; 2],
    spanning: [u32; 2],
}

pub struct Spanning {
    kernel: ItemKernel,
}

impl Spanning {
    pub fn new(ctx: &Context) -> Result<Self> {
        Ok(Spanning {
            kernel: ItemKernel::new::<Push>(ctx, "spanning", shaders::SPANNING, 1)?,
        })
    }

    /// The list the count stage appends to: `capacity` triangle ids.
    pub fn output(ctx: &Context, capacity: u32) -> Result<Buffer> {
        ctx.buffer(
            "spanning triangles",
            capacity as u64 * 4,
            MemoryKind::Device,
        )
    }

    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        counts: &Buffer,
        list: &Buffer,
    ) -> Result<()> {
        let push = Push {
            counts: counts.shader_address(),
            spanning: list.shader_address(),
        };
        self.kernel.dispatch(rec, params, &push, 1)?;
        rec.barrier(&[params, counts, list]);
        Ok(())
    }
}
