//! Stage 6: each cell's [start, end) run in the sorted pairs; cells without references stay empty.

use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/cell_ranges.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    keys: [u32; 2],
    refs: u32,
    /// Cells: keys at or past this are dropped pairs.
    cells: u32,
}

pub struct CellRanges {
    kernel: ItemKernel,
}

impl CellRanges {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(CellRanges {
            kernel: ItemKernel::new::<Push>(ctx, "cell_ranges", shaders::CELL_RANGES, workgroup)?,
        })
    }

    /// The cell buffer: one `uvec2` range per cell.
    pub fn output(ctx: &Context, cells: u64) -> Result<Buffer> {
        ctx.buffer("cell ranges", cells * 8, MemoryKind::Device)
    }

    /// Clears `cells` (`count` ranges) and writes the runs of the `refs` sorted keys; keys of
    /// `count` or more (dropped pairs) are skipped.
    pub fn record(
        &self,
        rec: &mut Recorder,
        sorted_keys: &Buffer,
        refs: u32,
        cells: &Buffer,
        count: u32,
    ) -> Result<()> {
        rec.fill(cells, 0);
        rec.barrier(&[cells]);
        let push = Push {
            keys: sorted_keys.shader_address(),
            refs,
            cells: count,
        };
        self.kernel.dispatch(rec, cells, &push, refs)?;
        rec.barrier(&[cells]);
        Ok(())
    }
}
