//! Irregular stage 4: the live cells' references at their exact size (glsl/grid/compact_refs.comp).

use super::cells_init::MergeState;
use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/compact_refs.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    cur: [u32; 2],
    refs0: [u32; 2],
    arena0: [u32; 2],
    arena1: [u32; 2],
    begins: [u32; 2],
    out_refs: [u32; 2],
    counter: [u32; 2],
    slots: u32,
    total: u32,
    arena_word: u32,
    pad: u32,
}

pub struct CompactRefs {
    kernel: ItemKernel,
}

impl CompactRefs {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(CompactRefs {
            kernel: ItemKernel::new::<Push>(ctx, "compact_refs", shaders::COMPACT_REFS, workgroup)?,
        })
    }

    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        state: &MergeState,
        refs0: &Buffer,
        begins: &Buffer,
        out: &Buffer,
        total: u32,
    ) -> Result<()> {
        let push = Push {
            cur: state.cells[0].shader_address(),
            refs0: refs0.shader_address(),
            arena0: state.arenas[0].shader_address(),
            arena1: state.arenas[1].shader_address(),
            begins: begins.shader_address(),
            out_refs: out.shader_address(),
            counter: state.counter.shader_address(),
            slots: state.slots,
            total,
            arena_word: state.final_arena_word(),
            pad: 0,
        };
        self.kernel.dispatch(rec, params, &push, total)?;
        rec.barrier(&[out]);
        Ok(())
    }
}
