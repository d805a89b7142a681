//! Stage 4: the (cell id, triangle id) pairs, one invocation per pair, into buffers sized exactly
//! to the reference total, or in a rebuild to an earlier build's (with the sort's ping-pong
//! partners).

use super::ItemKernel;
use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/write_pairs.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    verts: [u32; 2],
    indices: [u32; 2],
    offsets: [u32; 2],
    keys: [u32; 2],
    vals: [u32; 2],
    triangles: u32,
    refs: u32,
    cells: u32,
    _pad: u32,
}

/// The pair buffers: keys (cell ids) and values (triangle ids), and the sort's second pair.
pub struct Pairs {
    pub keys: Buffer,
    pub vals: Buffer,
    pub alt_keys: Buffer,
    pub alt_vals: Buffer,
    pub count: u32,
}

impl Pairs {
    /// The sorted keys and values: the first pair if the sort ended there (`primary`), else the
    /// second.
    pub fn sorted(&self, primary: bool) -> (&Buffer, &Buffer) {
        if primary {
            (&self.keys, &self.vals)
        } else {
            (&self.alt_keys, &self.alt_vals)
        }
    }

    /// Records the radix sort of the first `n` pairs by their low `bits` key bits: of the second
    /// buffers where `compacted` (where `CompactPairs` puts the kept pairs), else of the first.
    /// Returns the buffers holding the result.
    pub fn record_sort_n(
        &self,
        rec: &mut Recorder,
        kernels: &crate::grid::BuildKernels,
        scratch: &crate::prims::SortScratch,
        compacted: bool,
        n: u32,
        bits: u32,
    ) -> Result<(&Buffer, &Buffer)> {
        let (first, second) = (self.sorted(true), self.sorted(false));
        let (from, to) = if compacted {
            (second, first)
        } else {
            (first, second)
        };
        let ended_in_from = kernels.sorter.record(
            rec,
            &kernels.scanner,
            scratch,
            from.0,
            from.1,
            to.0,
            to.1,
            n,
            bits,
        )?;
        Ok(if ended_in_from { from } else { to })
    }

    /// Records the radix sort of the pairs by their low `bits` key bits; returns whether the
    /// result is in the first pair of buffers (see `sorted`).
    pub fn record_sort(
        &self,
        rec: &mut Recorder,
        kernels: &crate::grid::BuildKernels,
        scratch: &crate::prims::SortScratch,
        bits: u32,
    ) -> Result<bool> {
        let (keys, _) = self.record_sort_n(rec, kernels, scratch, false, self.count, bits)?;
        Ok(std::ptr::eq(keys, &self.keys))
    }

    pub fn bytes(&self) -> u64 {
        self.keys.size + self.vals.size + self.alt_keys.size + self.alt_vals.size
    }
}

pub struct WritePairs {
    kernel: ItemKernel,
}

impl WritePairs {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(WritePairs {
            kernel: ItemKernel::new::<Push>(ctx, "write_pairs", shaders::WRITE_PAIRS, workgroup)?,
        })
    }

    /// Buffers for `count` pairs.
    pub fn output(ctx: &Context, count: u32) -> Result<Pairs> {
        let bytes = count as u64 * 4;
        Ok(Pairs {
            keys: ctx.buffer("pair cell ids", bytes, MemoryKind::Device)?,
            vals: ctx.buffer("pair triangle ids", bytes, MemoryKind::Device)?,
            alt_keys: ctx.buffer("pair cell ids (sort)", bytes, MemoryKind::Device)?,
            alt_vals: ctx.buffer("pair triangle ids (sort)", bytes, MemoryKind::Device)?,
            count,
        })
    }

    /// Records the stage from the scanned per-triangle `offsets` into `pairs.keys` / `pairs.vals`,
    /// for a cell buffer of `cells` cells.
    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        offsets: &Buffer,
        pairs: &Pairs,
        cells: u32,
    ) -> Result<()> {
        let push = Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            offsets: offsets.shader_address(),
            keys: pairs.keys.shader_address(),
            vals: pairs.vals.shader_address(),
            triangles: scene.triangles,
            refs: pairs.count,
            cells,
            _pad: 0,
        };
        self.kernel.dispatch(rec, params, &push, pairs.count)?;
        rec.barrier(&[&pairs.keys, &pairs.vals]);
        Ok(())
    }
}
