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
    vals: [u32; 2],
    dst: [u32; 2],
    refs: u32,
    /// Cells: keys at or past this are dropped pairs.
    cells: u32,
    /// Sorted values copied into `dst` (0: none).
    copy: u32,
    pad: u32,
    /// Zero, or the address of the word added to every range and copy position.
    base: [u32; 2],
}

/// The sorted prefix of values that `CellRanges::record` copies as it goes: the first `count`
/// of `vals` into `dst`, from the word whose index the device holds at address `after` where
/// given (a level whose references follow others' in one buffer, as many as the device counted);
/// the ranges then count from there too.
pub struct CopyPrefix<'a> {
    pub vals: &'a Buffer,
    pub dst: &'a Buffer,
    pub count: u32,
    pub after: Option<[u32; 2]>,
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

    /// Clears `cells` (`count` ranges; the build may have filled it early, `Recorder::fill_early`)
    /// and writes the runs of the `refs` sorted keys; keys of
    /// `count` or more (dropped pairs) are skipped. Copies `copy`'s prefix on the way, where given.
    pub fn record(
        &self,
        rec: &mut Recorder,
        sorted_keys: &Buffer,
        refs: u32,
        cells: &Buffer,
        count: u32,
        copy: Option<CopyPrefix>,
    ) -> Result<()> {
        rec.fill_ready(cells, 0);
        let push = Push {
            keys: sorted_keys.shader_address(),
            vals: copy.as_ref().map_or([0; 2], |c| c.vals.shader_address()),
            dst: copy.as_ref().map_or([0; 2], |c| c.dst.shader_address()),
            refs,
            cells: count,
            copy: copy.as_ref().map_or(0, |c| c.count.min(refs)),
            pad: 0,
            base: copy.as_ref().and_then(|c| c.after).unwrap_or([0; 2]),
        };
        self.kernel.dispatch(rec, cells, &push, refs)?;
        match &copy {
            Some(c) => rec.barrier(&[cells, c.dst]),
            None => rec.barrier(&[cells]),
        }
        Ok(())
    }
}
