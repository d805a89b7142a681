//! Irregular stage 1: every leaf cell becomes a cell of its own (glsl/grid/cells_init.comp).

use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Bytes of one cell while the irregular grid is built (`MCell` in glsl/grid/irregular.glsl).
pub const MERGE_CELL_BYTES: u64 = 32;
/// The merge counters' word of round 0's arena fill (`4 + round` in glsl/grid/merge.comp).
const ROUND_COUNTERS: u64 = 4;

/// After the rounds' words: the blocks merged in shared memory and those left to the rounds over
/// the grid (glsl/grid/merge_blocks.comp).
const BLOCK_COUNTERS: u64 = 2;

/// Matches `Push` in glsl/grid/cells_init.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    cells: [u32; 2],
    links: [u32; 2],
    slots: u32,
    tops: u32,
}

/// What the merge rounds work on (glsl/grid/merge.comp): two cell buffers (one cell per leaf cell,
/// at the slot of its first leaf cell; a live slot's link says which buffer holds its cell), each
/// slot's link in the previous and the current round (itself while its cell lives, else its
/// absorber; a live one also says along which axes its cell is stuck), two arenas for merged
/// cells' triangles, each leaf cell's owner, and the counters: words 1 and 2 the live cells and
/// their references, then one arena fill per round (so that the counters are cleared once per
/// build, not before every round), then two state words per round (the arena current after it,
/// and the fill it continues from), then per round its work list's dispatch (x, y, z) and length,
/// then per round the slots it ran, then the two block counts (`blocks_word`).
/// With work lists, `lists` holds two of them, a slot each at most: each round after the first
/// level runs over the slots the round before listed (those that can still change, or changed).
pub struct MergeState {
    pub cells: [Buffer; 2],
    pub links: [Buffer; 2],
    pub arenas: [Buffer; 2],
    pub owner: Buffer,
    pub counter: Buffer,
    pub lists: Option<Buffer>,
    pub slots: u32,
    pub rounds: u32,
}

impl MergeState {
    /// Buffers for `slots` leaf cells holding `refs` references, merged in `rounds` rounds. No
    /// round's unions hold more than `refs` entries (a union is never longer than its two lists,
    /// and a cell merges once per round), so a round appends while the current arena has `refs`
    /// words left, and compacts into the other one otherwise. Arena 1 holds `refs`, arena 0
    /// `refs + slack` (None: `refs` again), so most builds only append.
    pub fn new(
        ctx: &Context,
        slots: u32,
        refs: u64,
        rounds: usize,
        slack: Option<u64>,
        lists: bool,
    ) -> Result<Self> {
        let cells = slots as u64 * MERGE_CELL_BYTES;
        // Every arena position is a u32 (the cells' `begin`), in arenas of up to twice `refs`.
        anyhow::ensure!(
            refs < 1 << 31,
            "irregular grid: {refs} leaf references, but its merge takes at most 2^31 - 1 \
             (lower --leaf-density or --top-density)"
        );
        let first = refs + slack.unwrap_or(refs).min(refs);
        Ok(MergeState {
            cells: [
                ctx.buffer("merge cells", cells, MemoryKind::Device)?,
                ctx.buffer("merge cells", cells, MemoryKind::Device)?,
            ],
            links: [
                ctx.buffer("merge links", slots as u64 * 4, MemoryKind::Device)?,
                ctx.buffer("merge links", slots as u64 * 4, MemoryKind::Device)?,
            ],
            arenas: [
                ctx.buffer("merged references", first * 4, MemoryKind::Device)?,
                ctx.buffer("merged references", refs * 4, MemoryKind::Device)?,
            ],
            owner: ctx.buffer("leaf cell owners", slots as u64 * 4, MemoryKind::Device)?,
            counter: ctx.buffer(
                "merge counters",
                4 * (ROUND_COUNTERS + 8 * rounds as u64 + BLOCK_COUNTERS),
                MemoryKind::Device,
            )?,
            lists: match lists {
                true => Some(ctx.buffer(
                    "merge work lists",
                    2 * slots as u64 * 4,
                    MemoryKind::Device,
                )?),
                false => None,
            },
            slots,
            rounds: rounds as u32,
        })
    }

    /// Words in each arena.
    pub fn arena_words(&self) -> [u32; 2] {
        self.arenas.each_ref().map(|a| (a.size / 4) as u32)
    }

    /// The counters' word naming the arena current after the last round (0 where no round runs).
    pub fn final_arena_word(&self) -> u32 {
        match self.rounds {
            0 => 0,
            r => (ROUND_COUNTERS + r as u64 + 2 * (r as u64 - 1)) as u32,
        }
    }

    /// The byte of the counters where round `round`'s work-list dispatch (x, y, z) starts.
    pub fn dispatch_offset(&self, round: usize) -> u64 {
        4 * (ROUND_COUNTERS + 3 * self.rounds as u64 + 4 * round as u64)
    }

    /// The byte of the counters where the rounds' counts of slots run start (one word each).
    pub fn runs_offset(&self) -> u64 {
        4 * (ROUND_COUNTERS + 7 * self.rounds as u64)
    }

    /// The counters' word of the blocks merged in shared memory; the next one holds the blocks
    /// left to the rounds over the grid (glsl/grid/merge_blocks.comp). It follows the runs'
    /// words, so that one read takes both.
    pub fn blocks_word(&self) -> u32 {
        (ROUND_COUNTERS + 8 * self.rounds as u64) as u32
    }

    pub fn bytes(&self) -> u64 {
        self.cells
            .iter()
            .chain(&self.arenas)
            .chain(&self.links)
            .chain(&self.lists)
            .map(|b| b.size)
            .sum::<u64>()
            + self.owner.size
            + self.counter.size
    }
}

pub struct CellsInit {
    kernel: ItemKernel,
}

impl CellsInit {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(CellsInit {
            kernel: ItemKernel::new::<Push>(ctx, "cells_init", shaders::CELLS_INIT, workgroup)?,
        })
    }

    /// Fills `state.cells[0]` and `state.links[0]` from the two-level grid behind `params`.
    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        state: &MergeState,
        tops: u32,
    ) -> Result<()> {
        let push = Push {
            cells: state.cells[0].shader_address(),
            links: state.links[0].shader_address(),
            slots: state.slots,
            tops,
        };
        self.kernel.dispatch(rec, params, &push, state.slots)?;
        rec.barrier(&[&state.cells[0], &state.links[0]]);
        Ok(())
    }
}
