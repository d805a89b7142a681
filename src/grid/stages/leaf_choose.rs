//! Two-level stage 4: each top cell takes the finest step of its ladder within the candidate limit
//! or the coarse block, and its leaf-cell count (glsl/grid/leaf_choose.comp).

use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, Recorder};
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
    lo: [u32; 2],
    hi: [u32; 2],
    cells: u32,
    _pad: u32,
}

/// What the choice reads besides the parameters.
pub struct Choice<'a> {
    pub top_ranges: &'a Buffer,
    pub candidates: &'a Buffer,
    pub alt: &'a Buffer,
    pub extents: &'a super::Extents,
}

pub struct LeafChoose {
    kernel: ItemKernel,
}

impl LeafChoose {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(LeafChoose {
            kernel: ItemKernel::new::<Push>(ctx, "leaf_choose", shaders::LEAF_CHOOSE, workgroup)?,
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
            lo: c.extents.lo.shader_address(),
            hi: c.extents.hi.shader_address(),
            cells,
            _pad: 0,
        };
        self.kernel.dispatch(rec, params, &push, cells)?;
        rec.barrier(&[params, blocks, counts]);
        Ok(())
    }
}
