//! Irregular stages for the sub-grids (glsl/grid/sub_pairs.comp): "sub count", the candidate
//! sub-cells of every sub-grid reference, and "sub pairs", the (sub-cell, triangle) pairs with the
//! ones the triangle-box test drops marked and the kept ones counted per tile, for the
//! compaction (`CompactPairs`) and the sort.

use super::cells_init::MergeState;
use super::merge::SubCounts;
use super::{ItemKernel, PairLayout, Pairs, Tiles};
use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, KernelDesc, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/sub_pairs.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    verts: [u32; 2],
    indices: [u32; 2],
    cur: [u32; 2],
    refs0: [u32; 2],
    arena0: [u32; 2],
    arena1: [u32; 2],
    counter: [u32; 2],
    sub_refs: [u32; 2],
    sub_bases: [u32; 2],
    counts: [u32; 2],
    keys: [u32; 2],
    vals: [u32; 2],
    totals: [u32; 2],
    tiles: [u32; 2],
    slots: u32,
    items: u32,
    refs_cap: u32,
    arena_word: u32,
}

/// What the two stages share: the merge state, the two-level references, the scanned per-slot
/// sub-grid counts, the per-reference candidate counts followed by each reference's cell slot
/// (`SubPairs::counts`), and the totals (candidates, kept).
pub struct SubInputs<'a> {
    pub state: &'a MergeState,
    pub refs0: &'a Buffer,
    pub subs: &'a SubCounts,
    pub counts: &'a Buffer,
    pub totals: &'a Buffer,
}

pub struct SubPairs {
    count: ItemKernel,
    pairs: ItemKernel,
    layout: PairLayout,
}

impl SubPairs {
    pub fn new(ctx: &Context, workgroup: u32, layout: PairLayout) -> Result<Self> {
        let desc = |pairs| {
            let desc =
                KernelDesc::new("sub_pairs", shaders::SUB_PAIRS, 1, size_of::<Push>() as u32)
                    .local(workgroup, 1)
                    .spec(7, pairs);
            layout.desc(desc)
        };
        Ok(SubPairs {
            count: ItemKernel::with(ctx, desc(0))?,
            pairs: ItemKernel::with(ctx, desc(1))?,
            layout,
        })
    }

    /// The per-reference buffer of `refs` sub-grid references: their candidate counts (scanned in
    /// place), then their cells' slots.
    pub fn counts(ctx: &Context, refs: u32) -> Result<Buffer> {
        ctx.buffer("sub-grid candidates", refs as u64 * 8, MemoryKind::Device)
    }

    /// The totals buffer: candidates and kept pairs (cleared by `record_count`).
    pub fn totals(ctx: &Context) -> Result<Buffer> {
        ctx.buffer("sub-grid totals", 16, MemoryKind::Device)
    }

    fn push(
        scene: &GpuScene,
        inp: &SubInputs,
        pairs: Option<&Pairs>,
        tiles: Option<&Tiles>,
        items: u32,
    ) -> Push {
        let st = inp.state;
        Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            cur: st.cells[0].shader_address(),
            refs0: inp.refs0.shader_address(),
            arena0: st.arenas[0].shader_address(),
            arena1: st.arenas[1].shader_address(),
            counter: st.counter.shader_address(),
            sub_refs: inp.subs.refs.shader_address(),
            sub_bases: inp.subs.cells.shader_address(),
            counts: inp.counts.shader_address(),
            keys: pairs.map_or([0; 2], |p| p.keys.shader_address()),
            vals: pairs.map_or([0; 2], |p| p.vals.shader_address()),
            totals: inp.totals.shader_address(),
            tiles: tiles.map_or([0; 2], |t| t.counts.shader_address()),
            slots: st.slots,
            items,
            refs_cap: (inp.counts.size / 8).min(u32::MAX as u64) as u32,
            arena_word: st.final_arena_word(),
        }
    }

    /// "sub count": the candidates of `refs` sub-grid references (a rebuild's: an earlier
    /// build's count) into `inp.counts`, and their total.
    pub fn record_count(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        inp: &SubInputs,
        refs: u32,
    ) -> Result<()> {
        rec.fill_ready(inp.totals, 0);
        let push = Self::push(scene, inp, None, None, refs);
        self.count.dispatch(rec, params, &push, refs)?;
        rec.barrier(&[inp.counts, inp.totals]);
        Ok(())
    }

    /// "sub pairs": the pairs from the scanned `inp.counts` into `pairs`, their kept ones
    /// counted into `tiles` where they are compacted (zeroed first; `CompactPairs::clear_early`
    /// fills them ahead).
    pub fn record_pairs(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        inp: &SubInputs,
        pairs: &Pairs,
        tiles: Option<&Tiles>,
    ) -> Result<()> {
        if let Some(t) = tiles {
            rec.fill_ready(&t.counts, 0);
        }
        let push = Self::push(scene, inp, Some(pairs), tiles, pairs.count);
        // One invocation at least: they also mark the unused pair slots of a rebuild.
        let invocations = self.layout.invocations(pairs.count, push.refs_cap).max(1);
        self.pairs.dispatch(rec, params, &push, invocations)?;
        let mut written = vec![&pairs.keys, &pairs.vals, inp.totals];
        written.extend(tiles.map(|t| &t.counts));
        rec.barrier(&written);
        Ok(())
    }
}
