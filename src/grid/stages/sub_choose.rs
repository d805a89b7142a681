//! Irregular stage: which live cells get a sub-grid, their sub-cells and references per slot
//! (glsl/grid/sub_choose.comp).

use super::cells_init::MergeState;
use super::merge::LiveCounts;
use super::ItemKernel;
use crate::grid::irregular::IrregularOptions;
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/sub_choose.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    cells: [u32; 2],
    live: [u32; 2],
    counts: [u32; 2],
    sub_cells: [u32; 2],
    sub_refs: [u32; 2],
    counter: [u32; 2],
    slots: u32,
    sub_min: u32,
    sub_density: f32,
    pad: u32,
}

/// Per slot: the sub-cells of its cell's sub-grid and that cell's references (0 without one);
/// scanned in place, each sub-grid's first sub-cell and first reference among all sub-grids'.
pub struct SubCounts {
    pub cells: Buffer,
    pub refs: Buffer,
}

impl SubCounts {
    pub fn new(ctx: &Context, slots: u32) -> Result<Self> {
        Ok(SubCounts {
            cells: ctx.buffer("sub-grid cells", slots as u64 * 4, MemoryKind::Device)?,
            refs: ctx.buffer("sub-grid references", slots as u64 * 4, MemoryKind::Device)?,
        })
    }
}

pub struct SubChoose {
    kernel: ItemKernel,
}

impl SubChoose {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(SubChoose {
            kernel: ItemKernel::new::<Push>(ctx, "sub_choose", shaders::SUB_CHOOSE, workgroup)?,
        })
    }

    /// After the owners pass: fills `out`, clears the counts of the cells that get a sub-grid in
    /// `live`, and adds the merge counters' sub-grid totals (words 0 and 3; word 2 loses the
    /// references those cells no longer list).
    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        state: &MergeState,
        live: &LiveCounts,
        irr: &IrregularOptions,
        out: &SubCounts,
    ) -> Result<()> {
        let push = Push {
            cells: state.cells[0].shader_address(),
            live: live.live.shader_address(),
            counts: live.counts.shader_address(),
            sub_cells: out.cells.shader_address(),
            sub_refs: out.refs.shader_address(),
            counter: state.counter.shader_address(),
            slots: state.slots,
            sub_min: irr.sub_min,
            sub_density: irr.sub_density,
            pad: 0,
        };
        self.kernel.dispatch(rec, params, &push, state.slots)?;
        rec.barrier(&[&live.counts, &out.cells, &out.refs, &state.counter]);
        Ok(())
    }
}
