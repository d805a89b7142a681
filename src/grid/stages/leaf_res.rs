//! Two-level stage 1: each top cell's leaf resolution and leaf-cell count (glsl/grid/leaf_res.comp).

use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/leaf_res.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    top_ranges: [u32; 2],
    leaf_res: [u32; 2],
    counts: [u32; 2],
    cells: u32,
    _pad: u32,
}

pub struct LeafRes {
    kernel: Kernel,
    workgroup: u32,
}

impl LeafRes {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new("leaf_res", shaders::LEAF_RES, 1, size_of::<Push>() as u32)
            .local(workgroup, 1);
        Ok(LeafRes {
            kernel: ctx.kernel(&desc)?,
            workgroup,
        })
    }

    /// From the top level's cell ranges, writes `leaf_res` (packed, per top cell) and `counts`
    /// (leaf cells per top cell) and adds their total to the parameter block.
    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        top_ranges: &Buffer,
        cells: u32,
        leaf_res: &Buffer,
        counts: &Buffer,
    ) -> Result<()> {
        let push = Push {
            top_ranges: top_ranges.shader_address(),
            leaf_res: leaf_res.shader_address(),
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
        rec.barrier(&[params, leaf_res, counts]);
        Ok(())
    }
}
