//! Irregular stage 2: the merge rounds, then the owners finished and the live cells counted
//! (glsl/grid/merge.comp).

use super::cells_init::MergeState;
use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, KernelDesc, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/merge.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    cur: [u32; 2],
    next: [u32; 2],
    refs0: [u32; 2],
    cur_refs: [u32; 2],
    next_refs: [u32; 2],
    owner: [u32; 2],
    links: [u32; 2],
    next_links: [u32; 2],
    counter: [u32; 2],
    slots: u32,
    axis: u32,
    mode: u32,
    merge_cap: u32,
    /// The owners pass: the rounds run, which bound each chain of links.
    rounds: u32,
    /// A round: its index, which stamps the cells' memos of their outcomes.
    round: u32,
}

/// Per slot after the rounds: 1 for a live cell, and its reference count.
pub struct LiveCounts {
    pub live: Buffer,
    pub counts: Buffer,
}

pub struct Merge {
    kernel: ItemKernel,
}

/// `AXIS_COPIES` in glsl/grid/merge.comp.
const AXIS_COPIES_ID: u32 = 21;

/// Whether a round runs one of three copies of its body, each with the axis a constant (1), or
/// one body reading the axis from the push constants (0). On GPUs the copies keep the boxes out of
/// local memory (the H100's rounds ran 8-16% faster); on CPU devices, where indexing costs
/// nothing, the one body is faster (lavapipe's rounds took 70% longer with the copies).
/// `GRIDRAY_MERGE_AXIS_COPIES=0|1` picks one, for tests and measurements.
fn axis_copies(ctx: &Context) -> u32 {
    super::gpu_variant(ctx, "GRIDRAY_MERGE_AXIS_COPIES")
}

impl Merge {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new("merge", shaders::MERGE, 1, size_of::<Push>() as u32)
            .local(workgroup, 1)
            .spec(AXIS_COPIES_ID, axis_copies(ctx));
        Ok(Merge {
            kernel: ItemKernel::with(ctx, desc)?,
        })
    }

    /// Records one round per `(axis, level)` of `rounds`, over the two-level grid's references
    /// `refs0`, after clearing the counters (the owners pass counts into them too). Returns which
    /// of the two cell buffers and arenas hold the result.
    pub fn record_rounds(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        state: &MergeState,
        refs0: &Buffer,
        rounds: &[(u32, u32)],
        merge_cap: u32,
    ) -> Result<usize> {
        let mut cur = 0usize;
        // Every memo stamp (the round's index plus one) fits in 8 bits.
        anyhow::ensure!(
            rounds.len() < 255,
            "{} merge rounds (at most 254)",
            rounds.len()
        );
        rec.fill(&state.counter, 0);
        rec.barrier(&[&state.counter]);
        for (round, &(axis, _)) in rounds.iter().enumerate() {
            let next = 1 - cur;
            let push = Push {
                cur: state.cells[cur].shader_address(),
                next: state.cells[next].shader_address(),
                refs0: refs0.shader_address(),
                cur_refs: state.arenas[cur].shader_address(),
                next_refs: state.arenas[next].shader_address(),
                owner: state.owner.shader_address(),
                links: state.links[cur].shader_address(),
                next_links: state.links[next].shader_address(),
                counter: state.counter.shader_address(),
                slots: state.slots,
                axis,
                mode: 0,
                merge_cap,
                rounds: 0,
                round: round as u32,
            };
            self.kernel.dispatch(rec, params, &push, state.slots)?;
            rec.barrier(&[
                &state.cells[next],
                &state.links[next],
                &state.arenas[next],
                &state.counter,
            ]);
            cur = next;
        }
        Ok(cur)
    }

    /// Writes every leaf cell's owner (the end of its chain of links over `rounds` rounds) and
    /// each slot's live flag and reference count; the counter's words 1 and 2 (cleared by
    /// `record_rounds`) receive the live cells and their references.
    pub fn record_owners(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        state: &MergeState,
        (cur, rounds): (usize, u32),
        out: &LiveCounts,
    ) -> Result<()> {
        let push = Push {
            cur: state.cells[cur].shader_address(),
            next: out.live.shader_address(),
            refs0: [0, 0],
            cur_refs: [0, 0],
            next_refs: out.counts.shader_address(),
            owner: state.owner.shader_address(),
            links: state.links[cur].shader_address(),
            next_links: [0, 0],
            counter: state.counter.shader_address(),
            slots: state.slots,
            axis: 0,
            mode: 1,
            merge_cap: 0,
            rounds,
            round: 0,
        };
        self.kernel.dispatch(rec, params, &push, state.slots)?;
        rec.barrier(&[&out.live, &out.counts, &state.owner, &state.counter]);
        Ok(())
    }
}
