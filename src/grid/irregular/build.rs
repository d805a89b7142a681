//! The irregular grid built on the GPU: the two-level grid's seventeen stages, then seven of its
//! own, each its own pipeline and named timed pass.
//!
//! Submission 1 (after the two-level build): cells init; merge (one dispatch per round, the
//! rounds set by the largest leaf block, which the two-level build reads back with its totals);
//! merge owners; the scans that number the live cells and place their references. The host reads
//! the live cell and reference totals. Submission 2: expand, which writes the leaf-cell map and the
//! compacted cells with their expanded boxes at exact size, and refs compact.
//!
//! A rebuild at an earlier build's sizes (`BuildKernels::rebuild_irregular`) builds the two-level
//! grid in one submission, then records all seven stages in one more at the earlier cell and
//! reference counts, and reads the totals at the end.

use super::rules::rounds;
use super::{IrregularCell, IrregularGrid, IrregularOptions, CELL_BYTES};
use crate::grid::build::{sized_or_exact, submit_and_read, Attempt};
use crate::grid::stages::{
    CellsInit, CompactRefs, Expand, LiveCounts, Merge, MergeState, Numbering,
};
use crate::grid::two_level::leaf::LeafBlock;
use crate::grid::two_level::{GpuTwoLevel, Level2, TwoLevelOptions, TwoLevelSizes};
use crate::grid::{BuildKernels, BuildTimings, GpuScene, GridParams};
use crate::vk::{Buffer, Context, MemoryKind};
use anyhow::Result;
use glam::UVec3;

/// The irregular build's own stages in order, after the two-level build's.
pub const STAGE_NAMES: [&str; 7] = [
    "cells init",
    "merge",
    "merge owners",
    "cell number scan",
    "cell refs scan",
    "expand",
    "refs compact",
];

/// The irregular build's own pipelines.
pub struct IrregularKernels {
    init: CellsInit,
    merge: Merge,
    expand: Expand,
    compact: CompactRefs,
}

impl IrregularKernels {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(IrregularKernels {
            init: CellsInit::new(ctx, workgroup)?,
            merge: Merge::new(ctx, workgroup)?,
            expand: Expand::new(ctx, workgroup)?,
            compact: CompactRefs::new(ctx, workgroup)?,
        })
    }
}

/// The structure the irregular traversal kernel reads.
pub struct GpuIrregular {
    pub params: GridParams,
    /// The two-level grid's `Level2`, with `leaf_cells` pointing at the map and `cells` at the
    /// cells.
    pub level2: Level2,
    pub params_buf: Buffer,
    pub blocks: Buffer,
    pub leaf_begin: Buffer,
    /// Per leaf cell: its cell's id.
    pub map: Buffer,
    /// Per cell: `[begin, end)` in `refs` and the expanded box (5 words).
    pub cells: Buffer,
    pub refs: Buffer,
    pub cell_count: u64,
    pub ref_count: u64,
    /// The references' triangles in reference order (see `stages::Gather`), unless left out.
    pub tris: Option<Buffer>,
    /// Merge rounds run.
    pub rounds: u32,
    /// The two-level grid it was built from: leaf cells, references, top-level references.
    pub leaf_cells: u64,
    pub leaf_refs: u64,
    pub top_refs: u64,
}

impl GpuIrregular {
    pub fn memory_bytes(&self) -> u64 {
        super::memory_bytes(
            self.params.cells(),
            self.leaf_cells,
            self.cell_count,
            self.ref_count,
        ) + crate::grid::build::tris_bytes(&self.tris)
    }

    /// Copies the structure back (for tests and for finishing cut rays on the CPU mirror).
    pub fn download(&self, ctx: &Context) -> Result<IrregularGrid> {
        let tops = self.params.cells() as usize;
        let words: Vec<u32> = ctx.read_pod(&self.blocks)?;
        let mut leaf_begin: Vec<u32> = ctx.read_pod(&self.leaf_begin)?;
        leaf_begin.truncate(tops);
        let mut map: Vec<u32> = ctx.read_pod(&self.map)?;
        map.truncate(self.leaf_cells as usize);
        let cell_words: Vec<u32> = ctx.read_pod(&self.cells)?;
        let mut refs: Vec<u32> = ctx.read_pod(&self.refs)?;
        refs.truncate(self.ref_count as usize);
        Ok(IrregularGrid {
            params: self.params,
            blocks: words
                .chunks_exact(8)
                .take(tops)
                .map(LeafBlock::from_words)
                .collect(),
            leaf_begin,
            map,
            cells: cell_words
                .chunks_exact(5)
                .take(self.cell_count as usize)
                .map(|w| IrregularCell {
                    begin: w[0],
                    end: w[1],
                    ebox: [w[2], w[3], w[4]],
                })
                .collect(),
            refs,
            leaf_cells: self.leaf_cells,
            leaf_refs: self.leaf_refs,
            cell_frames: self.level2.cell_frames(&self.params),
        })
    }
}

/// The buffer sizes of an irregular grid: its two-level grid's, then its cells and references. A
/// rebuild given them takes two submissions: the two-level grid in one, then every irregular stage
/// in one (the merge rounds follow the two-level grid's largest leaf block, read after it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IrregularSizes {
    pub two: TwoLevelSizes,
    pub cells: u32,
    pub refs: u32,
}

impl GpuIrregular {
    /// This grid's exact sizes, for a rebuild of the same scene.
    pub fn sizes(&self) -> IrregularSizes {
        IrregularSizes {
            two: TwoLevelSizes::of(&self.params, &self.level2),
            cells: self.cell_count.min(u32::MAX as u64) as u32,
            refs: self.ref_count.min(u32::MAX as u64) as u32,
        }
    }
}

impl BuildKernels {
    /// Builds the irregular grid at exact sizes: the two-level grid's four submissions, then two.
    pub fn build_irregular(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &TwoLevelOptions,
        irr: &IrregularOptions,
    ) -> Result<(GpuIrregular, BuildTimings)> {
        self.build_irregular_sized(ctx, scene, opts, irr, None)
    }

    /// Builds again at the sizes of an earlier build of the same scene and options
    /// (`GpuIrregular::sizes`): two submissions; where this build needs more, it is built again
    /// at its exact sizes (the timings then include both).
    pub fn rebuild_irregular(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &TwoLevelOptions,
        irr: &IrregularOptions,
        sizes: IrregularSizes,
    ) -> Result<(GpuIrregular, BuildTimings)> {
        self.build_irregular_sized(ctx, scene, opts, irr, Some(sizes))
    }

    fn build_irregular_sized(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &TwoLevelOptions,
        irr: &IrregularOptions,
        sizes: Option<IrregularSizes>,
    ) -> Result<(GpuIrregular, BuildTimings)> {
        let sizes = sizes.filter(|s| s.cells > 0 && s.refs > 0);
        sized_or_exact(ctx, sizes, |s| self.try_irregular(ctx, scene, opts, irr, s))
    }

    /// One attempt of the build; None where `sizes` were given and this build needs more.
    fn try_irregular(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &TwoLevelOptions,
        irr: &IrregularOptions,
        sizes: Option<IrregularSizes>,
    ) -> Result<Attempt<GpuIrregular>> {
        let (two, two_timings) =
            self.build_two_level_with(ctx, scene, opts, false, sizes.map(|s| s.two))?;
        let GpuTwoLevel {
            params,
            mut level2,
            params_buf,
            blocks,
            leaf_begin,
            leaves,
            refs: refs0,
            top_refs,
            tris: _,
        } = two;
        // A leaf cell's owner keeps an empty flag in its top bit (OWNER_EMPTY in
        // glsl/grid/irregular.glsl), and a merge link four flags in its top bits
        // (glsl/grid/merge.comp), so slots number fewer than 2^28.
        anyhow::ensure!(
            level2.leaf_cells() < 1 << 28,
            "irregular grid: {} leaf cells, but its build numbers at most 2^28 - 1 \
             (lower --leaf-density or --top-density)",
            level2.leaf_cells()
        );
        let slots = level2.leaf_cells() as u32;
        let tops = params.cells() as u32;
        let max = UVec3::new(level2.max_dims[0], level2.max_dims[1], level2.max_dims[2]);
        let plan = if irr.merge { rounds(max) } else { Vec::new() };
        let k = &self.irregular;
        let mut passes = ctx.pass_timer(STAGE_NAMES.len() as u32 + 1)?;
        let state = MergeState::new(ctx, slots, level2.leaf_refs(), plan.len(), irr.arena_slack)?;
        let live = LiveCounts {
            live: ctx.buffer("live cells", slots as u64 * 4, MemoryKind::Device)?,
            counts: ctx.buffer("live cell references", slots as u64 * 4, MemoryKind::Device)?,
        };
        let id_scan = self.scanner.scratch(ctx, slots)?;
        let begin_scan = self.scanner.scratch(ctx, slots)?;
        let readback = ctx.buffer("irregular totals readback", 16, MemoryKind::Readback)?;

        // Submission 1: cells, merge rounds, owners, numbering.
        let mut rec = ctx.recorder()?;
        rec.pass(&mut passes, STAGE_NAMES[0], |r| {
            k.init.record(r, &params_buf, &state, tops)
        })?;
        let links = rec.pass(&mut passes, STAGE_NAMES[1], |r| {
            k.merge
                .record_rounds(r, &params_buf, &state, &refs0, &plan, irr.merge_cap)
        })?;
        rec.pass(&mut passes, STAGE_NAMES[2], |r| {
            k.merge.record_owners(r, &params_buf, &state, links, &live)
        })?;
        rec.pass(&mut passes, STAGE_NAMES[3], |r| {
            self.scanner.record(r, &live.live, slots, &id_scan)
        })?;
        rec.pass(&mut passes, STAGE_NAMES[4], |r| {
            self.scanner.record(r, &live.counts, slots, &begin_scan)
        })?;
        // A first build reads the live cell and reference totals (submission 1 ends) and sizes
        // the output exactly; a rebuild goes on in the same submission at the earlier sizes.
        let (cell_count, ref_count) = match sizes {
            None => {
                let totals: [u32; 4] = submit_and_read(rec, &state.counter, 0, &readback)?;
                rec = ctx.recorder()?;
                (totals[1] as u64, totals[2] as u64)
            }
            Some(s) => (s.cells as u64, s.refs as u64),
        };

        // The map, the expanded cells and the references.
        let map = ctx.buffer("irregular leaf map", slots as u64 * 4, MemoryKind::Device)?;
        let cells = ctx.buffer(
            "irregular cells",
            cell_count * CELL_BYTES,
            MemoryKind::Device,
        )?;
        let refs = ctx.buffer("irregular references", ref_count * 4, MemoryKind::Device)?;
        level2.leaf_cells = map.shader_address();
        level2.cells = cells.shader_address();
        let numbering = Numbering {
            ids: &live.live,
            begins: &live.counts,
        };
        rec.pass(&mut passes, STAGE_NAMES[5], |r| {
            k.expand.record(
                r,
                &params_buf,
                &state,
                &refs0,
                &numbering,
                irr.expand.then_some(irr.expand_work),
                &map,
                &cells,
            )
        })?;
        rec.pass(&mut passes, STAGE_NAMES[6], |r| {
            k.compact.record(
                r,
                &params_buf,
                &state,
                &refs0,
                &live.counts,
                &refs,
                ref_count as u32,
            )
        })?;
        rec.update(
            &params_buf,
            size_of::<GridParams>() as u64,
            bytemuck::bytes_of(&level2),
        );
        rec.barrier(&[&params_buf]);
        let tris = self.record_gather(
            ctx,
            &mut rec,
            &mut passes,
            scene,
            &refs,
            ref_count as u32,
            opts.top.gather,
        )?;
        let (cell_count, ref_count) = match sizes {
            None => {
                rec.submit_and_wait()?;
                (cell_count, ref_count)
            }
            Some(_) => {
                // A rebuild reads the totals at the end: where they outgrew the earlier build's,
                // the caller builds again at exact sizes.
                let totals: [u32; 4] = submit_and_read(rec, &state.counter, 0, &readback)?;
                let (c, r) = (totals[1] as u64, totals[2] as u64);
                if c > cell_count || r > ref_count {
                    return Ok(None);
                }
                (c, r)
            }
        };
        let mut stages = two_timings.stages;
        stages.extend(passes.times()?);
        let scratch = two_timings.scratch_bytes
            + state.bytes()
            + live.live.size
            + live.counts.size
            + leaves.size
            + refs0.size;
        let grid = GpuIrregular {
            params,
            level2,
            params_buf,
            blocks,
            leaf_begin,
            map,
            cells,
            refs,
            cell_count,
            ref_count,
            rounds: plan.len() as u32,
            leaf_cells: slots as u64,
            leaf_refs: level2.leaf_refs(),
            top_refs,
            tris,
        };
        Ok(Some((grid, stages, scratch)))
    }
}
