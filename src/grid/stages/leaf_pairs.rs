//! Two-level stage 4: the (leaf cell, triangle) pairs (glsl/grid/leaf_pairs.comp), each subgroup
//! a fixed run of pair slots (glsl/grid/pairs_spread.glsl), into `Pairs` sized exactly to the leaf
//! reference total.

use super::leaf_count::TopRefs;
use super::ItemKernel;
use super::{PairLayout, Pairs, Tiles};
use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, KernelDesc, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/leaf_pairs.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    verts: [u32; 2],
    indices: [u32; 2],
    top_keys: [u32; 2],
    top_vals: [u32; 2],
    blocks: [u32; 2],
    offsets: [u32; 2],
    keys: [u32; 2],
    vals: [u32; 2],
    tiles: [u32; 2],
    top_refs: u32,
    refs: u32,
}

pub struct LeafPairs {
    kernel: ItemKernel,
    layout: PairLayout,
}

impl LeafPairs {
    pub fn new(ctx: &Context, workgroup: u32, layout: PairLayout) -> Result<Self> {
        let desc = KernelDesc::new(
            "leaf_pairs",
            shaders::LEAF_PAIRS,
            1,
            size_of::<Push>() as u32,
        )
        .local(workgroup, 1);
        Ok(LeafPairs {
            kernel: ItemKernel::with(ctx, layout.desc(desc))?,
            layout,
        })
    }

    /// `offsets`: the scanned leaf counts per top-level reference; the parameter block must hold
    /// the first leaf cell of every top cell's address. `tiles`, where the pairs are compacted,
    /// are zeroed first (`CompactPairs::clear_early` fills them ahead).
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        top: &TopRefs,
        blocks: &Buffer,
        offsets: &Buffer,
        pairs: &Pairs,
        tiles: Option<&Tiles>,
    ) -> Result<()> {
        let push = Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            top_keys: top.keys.shader_address(),
            top_vals: top.vals.shader_address(),
            blocks: blocks.shader_address(),
            offsets: offsets.shader_address(),
            keys: pairs.keys.shader_address(),
            vals: pairs.vals.shader_address(),
            tiles: tiles.map_or([0; 2], |t| t.counts.shader_address()),
            top_refs: top.count,
            refs: pairs.count,
        };
        if let Some(t) = tiles {
            rec.fill_ready(&t.counts, 0);
        }
        // One invocation at least: a rebuild's invocations also mark the slots past its pairs.
        let invocations = self.layout.invocations(pairs.count, top.count).max(1);
        self.kernel.dispatch(rec, params, &push, invocations)?;
        let mut written = vec![&pairs.keys, &pairs.vals];
        written.extend(tiles.map(|t| &t.counts));
        rec.barrier(&written);
        Ok(())
    }
}
