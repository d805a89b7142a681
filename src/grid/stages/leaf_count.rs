//! Two-level stage 3: leaf cells per top-level reference (glsl/grid/leaf_count.comp).

use super::{Extents, ItemKernel};
use crate::grid::two_level::LADDER;
use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, KernelDesc, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/leaf_count.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    verts: [u32; 2],
    indices: [u32; 2],
    top_keys: [u32; 2],
    top_vals: [u32; 2],
    blocks: [u32; 2],
    counts: [u32; 2],
    candidates: [u32; 2],
    lo: [u32; 2],
    hi: [u32; 2],
    alt: [u32; 2],
    top_ranges: [u32; 2],
    refs: u32,
    _pad: u32,
}

/// What the probe reads to walk the ladder: the content extents, the coarse blocks and the top
/// cells' reference ranges.
pub type Ladder<'a> = (&'a Extents, &'a Buffer, &'a Buffer);

/// The top level's sorted references: cell ids and triangle ids, `count` of each.
pub struct TopRefs<'a> {
    pub keys: &'a Buffer,
    pub vals: &'a Buffer,
    pub count: u32,
}

pub struct LeafCount {
    kernel: ItemKernel,
    probe: ItemKernel,
}

impl LeafCount {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = |probe| {
            KernelDesc::new(
                "leaf_count",
                shaders::LEAF_COUNT,
                1,
                size_of::<Push>() as u32,
            )
            .local(workgroup, 1)
            .spec(7, probe)
        };
        Ok(LeafCount {
            kernel: ItemKernel::with(ctx, desc(0))?,
            probe: ItemKernel::with(ctx, desc(1))?,
        })
    }

    /// Per reference, its leaf cells in the chosen blocks, into `counts`, with their total.
    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        top: &TopRefs,
        blocks: &Buffer,
        counts: &Buffer,
    ) -> Result<()> {
        self.dispatch(
            rec,
            &self.kernel,
            scene,
            params,
            top,
            (blocks, None),
            counts,
            counts,
        )
    }

    /// The probe: every reference's leaf cells in each step of its top cell's ladder (the fine
    /// blocks and coarser ones over the content extents, where the coarse blocks and the cells'
    /// reference ranges say the choice may climb it) added to the cell's 64-bit totals in
    /// `candidates` (cleared here unless the build filled it early; 2 words per top cell and step,
    /// `candidate_bytes`).
    #[allow(clippy::too_many_arguments)]
    pub fn record_probe(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        top: &TopRefs,
        blocks: &Buffer,
        ladder: Ladder,
        candidates: &Buffer,
    ) -> Result<()> {
        rec.fill_ready(candidates, 0);
        self.dispatch(
            rec,
            &self.probe,
            scene,
            params,
            top,
            (blocks, Some(ladder)),
            candidates,
            candidates,
        )
    }

    /// Bytes of the probe's candidate totals for `cells` top cells.
    pub fn candidate_bytes(cells: u32) -> u64 {
        cells as u64 * LADDER as u64 * 8
    }

    #[allow(clippy::too_many_arguments)]
    fn dispatch(
        &self,
        rec: &mut Recorder,
        kernel: &ItemKernel,
        scene: &GpuScene,
        params: &Buffer,
        top: &TopRefs,
        (blocks, extents): (&Buffer, Option<Ladder>),
        counts: &Buffer,
        candidates: &Buffer,
    ) -> Result<()> {
        let address = |b: Option<&Buffer>| b.map_or([0, 0], |b| b.shader_address());
        let push = Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            top_keys: top.keys.shader_address(),
            top_vals: top.vals.shader_address(),
            blocks: blocks.shader_address(),
            counts: counts.shader_address(),
            candidates: candidates.shader_address(),
            lo: address(extents.map(|e| &e.0.lo)),
            hi: address(extents.map(|e| &e.0.hi)),
            alt: address(extents.map(|e| e.1)),
            top_ranges: address(extents.map(|e| e.2)),
            refs: top.count,
            _pad: 0,
        };
        kernel.dispatch(rec, params, &push, top.count)?;
        rec.barrier(&[params, counts, candidates]);
        Ok(())
    }
}
