//! Two-level stage 2: each top cell's fine and coarse leaf blocks (glsl/grid/leaf_res.comp).

use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/leaf_res.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    top_ranges: [u32; 2],
    lo: [u32; 2],
    hi: [u32; 2],
    blocks: [u32; 2],
    alt: [u32; 2],
    cells: u32,
    _pad: u32,
}

pub struct LeafRes {
    kernel: ItemKernel,
}

impl LeafRes {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(LeafRes {
            kernel: ItemKernel::new::<Push>(ctx, "leaf_res", shaders::LEAF_RES, workgroup)?,
        })
    }

    /// From the top level's cell ranges and the content extents, writes the fine `blocks` and the
    /// coarse `alt` blocks (8 words per top cell each).
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        top_ranges: &Buffer,
        extents: &super::leaf_bounds::Extents,
        cells: u32,
        blocks: &Buffer,
        alt: &Buffer,
    ) -> Result<()> {
        let push = Push {
            top_ranges: top_ranges.shader_address(),
            lo: extents.lo.shader_address(),
            hi: extents.hi.shader_address(),
            blocks: blocks.shader_address(),
            alt: alt.shader_address(),
            cells,
            _pad: 0,
        };
        self.kernel.dispatch(rec, params, &push, cells)?;
        rec.barrier(&[params, blocks, alt]);
        Ok(())
    }
}
