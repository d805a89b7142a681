//! Two-level stage "top skip": each empty top cell's box of empty top cells, for the walk to
//! leave empty regions in one step (glsl/grid/top_skip.glsl; host mirror `grid::two_level::skip`).

use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, KernelDesc, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/top_skip.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    blocks: [u32; 2],
    src: [u32; 2],
    dst: [u32; 2],
    axis: u32,
    cells: u32,
}

pub struct TopSkip {
    kernel: ItemKernel,
    /// Every pass in one dispatch, for grids of at most `fused_cells` top cells.
    fused: ItemKernel,
    /// The most top cells the fused pass takes: its table, a word per top cell, is in shared
    /// memory, as many words as the device's holds (`FUSED_CELLS` in glsl/grid/top_skip.glsl;
    /// 12,288 on the H100, 4,096 at Vulkan's least), and on CPU devices at most 4,096.
    pub fused_cells: u32,
}

/// `FUSED_CELLS` in glsl/grid/top_skip.glsl.
const FUSED_CELLS_ID: u32 = 2;
/// The most top cells the fused pass takes on CPU devices.
const CPU_FUSED_CELLS: u32 = 4096;

impl TopSkip {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        // CPU devices take up to 4,096: each workgroup builds the whole table, and lavapipe's
        // fused pass over the bunny's 7,854 top cells took 10.6 ms against 9.9 in four.
        let words = (ctx.info.max_shared_memory / 4).max(1);
        let fused_cells = match ctx.info.kind {
            crate::vk::DeviceKind::Cpu => words.min(CPU_FUSED_CELLS),
            _ => words,
        };
        let desc = KernelDesc::new(
            "top_skip fused",
            shaders::TOP_SKIP_FUSED,
            1,
            size_of::<Push>() as u32,
        )
        .local(workgroup, 1)
        .spec(FUSED_CELLS_ID, fused_cells);
        Ok(TopSkip {
            kernel: ItemKernel::new::<Push>(ctx, "top_skip", shaders::TOP_SKIP, workgroup)?,
            fused: ItemKernel::with(ctx, desc)?,
            fused_cells,
        })
    }

    /// Whether a top grid whose buffers hold `cells` top cells takes the fused pass: up to
    /// `fused_up_to` of them (None: up to `fused_cells`, unless `GRIDRAY_TOP_SKIP_FUSED=0` says
    /// none, for measurements), never beyond `fused_cells`. lavapipe's fused pass is faster too
    /// (the builtin room's 0.52 -> 0.28 ms, the teapot's 1.0 -> 0.6).
    fn fused(&self, cells: u32, fused_up_to: Option<u32>) -> bool {
        let up_to =
            fused_up_to.unwrap_or_else(|| match super::env_switch("GRIDRAY_TOP_SKIP_FUSED") {
                Some(false) => 0,
                _ => self.fused_cells,
            });
        cells <= up_to.min(self.fused_cells)
    }

    /// Writes words 1 to 3 of each empty one of the `cells` top cells' `blocks` (their
    /// resolutions written before): three prefix passes, one per axis, through two scratch
    /// buffers kept by the recorder, then the boxes; or one dispatch where the grid takes the
    /// fused pass (`fused`, with `fused_up_to`).
    pub fn record(
        &self,
        rec: &mut Recorder,
        ctx: &Context,
        params: &Buffer,
        blocks: &Buffer,
        cells: u32,
        fused_up_to: Option<u32>,
    ) -> Result<()> {
        if self.fused(cells, fused_up_to) {
            let push = Push {
                blocks: blocks.shader_address(),
                cells,
                ..Zeroable::zeroed()
            };
            self.fused.dispatch(rec, params, &push, cells)?;
            rec.barrier(&[blocks]);
            return Ok(());
        }
        let scratch = |name| ctx.buffer(name, cells.max(1) as u64 * 4, MemoryKind::Device);
        let (a, b) = (scratch("top skip (table)")?, scratch("top skip (xy)")?);
        let none = [0u32; 2];
        for (axis, src, dst) in [
            (0, none, a.shader_address()),
            (1, a.shader_address(), b.shader_address()),
            (2, b.shader_address(), a.shader_address()),
            (3, a.shader_address(), none),
        ] {
            let push = Push {
                blocks: blocks.shader_address(),
                src,
                dst,
                axis,
                cells,
            };
            self.kernel.dispatch(rec, params, &push, cells)?;
            rec.barrier(&[&a, &b, blocks]);
        }
        rec.keep(a);
        rec.keep(b);
        Ok(())
    }
}
