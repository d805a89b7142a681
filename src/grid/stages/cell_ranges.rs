//! Stage 6: each cell's [start, end) run in the sorted pairs; cells without references stay empty.

use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, MemoryKind, Recorder};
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
    kernel: Kernel,
    workgroup: u32,
}

impl CellRanges {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new(
            "cell_ranges",
            shaders::CELL_RANGES,
            1,
            size_of::<Push>() as u32,
        )
        .local(workgroup, 1);
        Ok(CellRanges {
            kernel: ctx.kernel(&desc)?,
            workgroup,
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
        rec.dispatch_linear(
            &self.kernel,
            &[cells],
            bytemuck::bytes_of(&Push {
                keys: sorted_keys.shader_address(),
                refs,
                cells: count,
            }),
            refs.div_ceil(self.workgroup),
        )?;
        rec.barrier(&[cells]);
        Ok(())
    }
}
