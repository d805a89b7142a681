//! Two-level stage 4: each top cell keeps its fine leaf block or takes the coarse one, and its
//! leaf-cell count (glsl/grid/leaf_choose.comp).

use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/leaf_choose.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    top_ranges: [u32; 2],
    candidates: [u32; 2],
    blocks: [u32; 2],
    alt: [u32; 2],
    counts: [u32; 2],
    cells: u32,
    _pad: u32,
}

/// What the choice reads besides the parameters.
pub struct Choice<'a> {
    pub top_ranges: &'a Buffer,
    pub candidates: &'a Buffer,
    pub alt: &'a Buffer,
}

pub struct LeafChoose {
    kernel: Kernel,
    workgroup: u32,
}

impl LeafChoose {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new(
            "leaf_choose",
            shaders::LEAF_CHOOSE,
            1,
            size_of::<Push>() as u32,
        )
        .local(workgroup, 1);
        Ok(LeafChoose {
            kernel: ctx.kernel(&desc)?,
            workgroup,
        })
    }

    /// Settles `blocks` and writes each top cell's leaf-cell count into `counts`, with the total.
    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        c: &Choice,
        cells: u32,
        blocks: &Buffer,
        counts: &Buffer,
    ) -> Result<()> {
        let push = Push {
            top_ranges: c.top_ranges.shader_address(),
            candidates: c.candidates.shader_address(),
            blocks: blocks.shader_address(),
            alt: c.alt.shader_address(),
            counts: counts.shader_address(),
            cells,
            _pad: 0,
        };
        rec.dispatch_linear(
            &self.kernel,
            &[params],
            bytemuck::bytes_of(&push),
            cells.div_ceil(self.workgroup),
        )?;
        rec.barrier(&[params, blocks, counts]);
        Ok(())
    }
}
