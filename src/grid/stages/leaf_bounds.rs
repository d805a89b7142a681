//! Two-level stage 1: each top cell's content extent in cell units (glsl/grid/leaf_bounds.comp).

use super::leaf_count::TopRefs;
use super::ItemKernel;
use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/leaf_bounds.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    verts: [u32; 2],
    indices: [u32; 2],
    top_keys: [u32; 2],
    top_vals: [u32; 2],
    lo: [u32; 2],
    hi: [u32; 2],
    refs: u32,
    _pad: u32,
}

/// The extents: per top cell three ordered-uint minima and three maxima.
pub struct Extents {
    pub lo: Buffer,
    pub hi: Buffer,
}

pub struct LeafBounds {
    kernel: ItemKernel,
}

impl LeafBounds {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(LeafBounds {
            kernel: ItemKernel::new::<Push>(ctx, "leaf_bounds", shaders::LEAF_BOUNDS, workgroup)?,
        })
    }

    pub fn output(ctx: &Context, cells: u32) -> Result<Extents> {
        let bytes = cells as u64 * 12;
        Ok(Extents {
            lo: ctx.buffer("content minima", bytes, MemoryKind::Device)?,
            hi: ctx.buffer("content maxima", bytes, MemoryKind::Device)?,
        })
    }

    /// Clears `out` (unless `clear_early` did) and folds every top-level reference's padded box into its cell's extent.
    /// Fills the extents ahead of `record`, with no barrier of their own (`Recorder::fill_early`).
    pub fn clear_early(rec: &mut Recorder, out: &Extents) {
        rec.fill_early(&out.lo, u32::MAX);
        rec.fill_early(&out.hi, 0);
    }

    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        top: &TopRefs,
        out: &Extents,
    ) -> Result<()> {
        rec.fill_ready(&out.lo, u32::MAX);
        rec.fill_ready(&out.hi, 0);
        let push = Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            top_keys: top.keys.shader_address(),
            top_vals: top.vals.shader_address(),
            lo: out.lo.shader_address(),
            hi: out.hi.shader_address(),
            refs: top.count,
            _pad: 0,
        };
        self.kernel.dispatch(rec, params, &push, top.count)?;
        rec.barrier(&[&out.lo, &out.hi]);
        Ok(())
    }
}
