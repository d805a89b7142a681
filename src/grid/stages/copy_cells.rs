//! Last irregular stage where traversal reads a copy of each leaf cell's cell (`--cell-copies`,
//! the fast-trace preset's; glsl/grid/copy_cells.comp): per leaf cell the five words of the cell
//! that holds it, so that a walk's step reads them in one round of loads instead of two (the cell
//! id, then the cell). With the next reference loaded during each test, on the H200 it traced
//! every bench set 1.2-7.5% faster at the fast-trace preset, for 1.95-2.32x the structure's memory
//! (docs/results.md §31).

use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// The pass's name in every build report.
pub const COPY_CELLS_STAGE: &str = "copy cells";

/// Matches `Push` in glsl/grid/copy_cells.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    map: [u32; 2],
    cells: [u32; 2],
    out_cells: [u32; 2],
    slots: u32,
    cell_count: u32,
}

pub struct CopyCells {
    kernel: ItemKernel,
}

impl CopyCells {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(CopyCells {
            kernel: ItemKernel::unbound::<Push>(ctx, "copy_cells", shaders::COPY_CELLS, workgroup)?,
        })
    }

    /// The copy of `slots` leaf cells' cells, at exact size.
    pub fn output(ctx: &Context, slots: u64) -> Result<Buffer> {
        ctx.buffer(
            "irregular cells per leaf cell",
            slots * crate::grid::irregular::CELL_BYTES,
            MemoryKind::Device,
        )
    }

    /// Records the copy of cell `map[i]` of the `cell_count` in `cells` to slot `i` of `out`.
    pub fn record(
        &self,
        rec: &mut Recorder,
        map: &Buffer,
        cells: &Buffer,
        cell_count: u32,
        slots: u32,
        out: &Buffer,
    ) -> Result<()> {
        if slots == 0 {
            return Ok(());
        }
        let push = Push {
            map: map.shader_address(),
            cells: cells.shader_address(),
            out_cells: out.shader_address(),
            slots,
            cell_count,
        };
        self.kernel.dispatch_unbound(rec, &push, slots)?;
        rec.barrier(&[out]);
        Ok(())
    }
}
