//! The irregular grid built on the GPU: the two-level grid's nineteen stages, then thirteen of
//! its own, each its own pipeline (or scan, or sort) and named timed pass.
//!
//! Submission 1 (after the two-level build, which leaves its last stage, the top skip, to this
//! one): cells init; merge (each top cell's leaf block that fits in shared memory merged by one
//! workgroup, glsl/grid/merge_blocks.comp; then one dispatch per round over the grid for the
//! others, the rounds set by the largest leaf block, which the two-level build reads back with its
//! totals; a rebuild runs one of the two, see `MergePass`); merge owners, which also chooses the
//! cells that get a sub-grid; cell scans, four scans recorded together that number the live
//! cells, place their references, and number the sub-grids' sub-cells and references. The host
//! reads the totals. Submission 2: the top skip, then expand, which writes the leaf-cell map and
//! the compacted cells with their expanded boxes at exact size (timed whole, the top skip and,
//! where the references' count is known, refs compact run beside it); sub count and its scan,
//! after which the host reads the candidate pairs. Submission 3: sub pairs; the host reads the
//! kept pairs. Submission 4: sub compact (the kept pairs moved ahead), sub sort (of the kept
//! pairs alone), refs compact, and sub ranges, which copies the kept sub-cell references after
//! the cells' into one buffer of exactly their size; then, where asked for, copy cells (each leaf
//! cell's cell at its slot) and gather triangles. Without sub-grids, submissions 2 to 4 are one.
//!
//! A rebuild at an earlier build's sizes (`BuildKernels::rebuild_irregular`) builds the two-level
//! grid in one submission, then records every stage in one more at the earlier sizes, and reads
//! the totals at the end.

use super::rules::{self, rounds};
use super::{ExpandLayout, IrregularCell, IrregularGrid, IrregularOptions, CELL_BYTES};
use crate::grid::build::{sized_or_exact, submit_and_read, submit_and_read_words, Attempt};
use crate::grid::stages::{
    Beside, CellRanges, CellsInit, CompactRefs, CopyCells, CopyPrefix, Expand, LiveCounts, Merge,
    MergeInputs, MergePlan, MergeState, Numbering, SubCounts, SubInputs, SubPairs, Tiles,
    WritePairs, COPY_CELLS_STAGE,
};
use crate::grid::two_level::leaf::LeafBlock;
use crate::grid::two_level::{GpuTwoLevel, Level2, TwoLevelOptions, TwoLevelSizes, TOP_SKIP};
use crate::grid::{BuildKernels, BuildTimings, GpuScene, GridParams, TriLayout};
use crate::prims::sort_bits;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use glam::UVec3;

/// The irregular build's own stages in order, after the two-level build's.
pub const STAGE_NAMES: [&str; 13] = [
    "cells init",
    "merge blocks",
    "merge",
    "merge owners",
    "cell scans",
    "expand",
    "sub count",
    "sub count scan",
    "sub pairs",
    "sub compact",
    "sub sort",
    "refs compact",
    "sub ranges",
];

/// The irregular build's own pipelines.
pub struct IrregularKernels {
    init: CellsInit,
    merge: Merge,
    expand: Expand,
    compact: CompactRefs,
    copy_cells: CopyCells,
    sub_pairs: SubPairs,
}

impl IrregularKernels {
    pub fn new(
        ctx: &Context,
        workgroup: u32,
        pairs: crate::grid::stages::PairLayout,
    ) -> Result<Self> {
        Ok(IrregularKernels {
            init: CellsInit::new(ctx, workgroup)?,
            merge: Merge::new(ctx, workgroup)?,
            expand: Expand::new(ctx, workgroup)?,
            compact: CompactRefs::new(ctx, workgroup)?,
            copy_cells: CopyCells::new(ctx, workgroup)?,
            sub_pairs: SubPairs::new(ctx, workgroup, pairs)?,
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
    /// The cells' references, then the sub-cells'.
    pub refs: Buffer,
    /// Per sub-cell: `[begin, end)` in `refs`.
    pub sub_ranges: Buffer,
    pub cell_count: u64,
    /// The cells' references (the first of `refs`).
    pub cell_ref_count: u64,
    /// All references: the cells' and the sub-cells'.
    pub ref_count: u64,
    pub sub_cell_count: u64,
    /// References of the cells with a sub-grid, and the sub-grids' candidate pairs.
    pub sub_grid_refs: u64,
    pub sub_pair_count: u64,
    /// Where the sub-grids' candidate pairs passed their budget (`rules::SUB_PAIR_FACTOR`) at
    /// the density asked for, and the grid was built at a lower one or without them: how many
    /// they were.
    pub sub_pairs_dropped: Option<u64>,
    /// The sub-grid options the grid was built with (`sub_min`, 0 for none; `sub_density`).
    pub sub_options: (u32, f32),
    /// The copies of the triangles traversal reads (see `stages::Gather`), unless it reads the
    /// scene's indices and vertices.
    pub tris: Option<crate::grid::GatheredTris>,
    /// Per leaf cell, a copy of its cell's five words, where traversal reads them there
    /// (`IrregularOptions::cell_copies`) instead of through `map` and `cells`.
    pub slot_cells: Option<Buffer>,
    /// Merge rounds run.
    pub rounds: u32,
    /// The slots the merge rounds over the grid ran, over all rounds (`rounds` times the leaf
    /// cells without work lists: glsl/grid/merge.comp; 0 where they did not run).
    pub merge_runs: u64,
    /// The top cells' blocks merged in shared memory and those left to the rounds over the grid,
    /// as the block pass found them (in this build, or in the earlier one a rebuild follows).
    pub merge_blocks: MergeBlocks,
    /// Which merge passes this build ran.
    pub merge_pass: MergePass,
    /// The two-level grid it was built from: leaf cells, references, top-level references.
    pub leaf_cells: u64,
    pub leaf_refs: u64,
    pub top_refs: u64,
    /// The two-level grid's spanning triangles (`params.spanning()` of them).
    pub spanning: Option<Buffer>,
}

impl GpuIrregular {
    pub fn memory_bytes(&self) -> u64 {
        super::memory_bytes(
            self.params.cells(),
            self.leaf_cells,
            self.cell_count,
            self.sub_cell_count,
            self.ref_count,
        ) + crate::grid::build::tris_bytes(&self.tris)
            + self.slot_cells.as_ref().map_or(0, |b| b.size)
            + self.params.spanning_bytes()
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
        let sub_words: Vec<u32> = ctx.read_pod(&self.sub_ranges)?;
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
            sub_ranges: sub_words
                .chunks_exact(2)
                .take(self.sub_cell_count as usize)
                .map(|w| [w[0], w[1]])
                .collect(),
            leaf_cells: self.leaf_cells,
            leaf_refs: self.leaf_refs,
            cell_frames: self.level2.cell_frames(&self.params),
            spanning: crate::grid::build::read_spanning(
                ctx,
                &self.spanning,
                self.params.spanning(),
            )?,
        })
    }
}

/// How a build's merge ran its blocks (glsl/grid/merge_blocks.comp): the shared words each block
/// could take (0: none merged there), the blocks merged in shared memory, and those of more than
/// one leaf cell left to the rounds over the grid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MergeBlocks {
    pub budget: u32,
    pub merged: u32,
    pub left: u32,
}

/// Which merge passes a build ran: the blocks in shared memory, the rounds over the grid (a
/// first build runs both; a rebuild one of them, as the first build's `MergeBlocks` say).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MergePass {
    pub blocks: bool,
    pub grid: bool,
}

/// The buffer sizes of an irregular grid: its two-level grid's, then its cells, their references,
/// and its sub-grids' sub-cells, references, candidate pairs and kept pairs. A rebuild given them
/// takes two submissions: the two-level grid in one, then every irregular stage in one (the merge
/// rounds follow the two-level grid's largest leaf block, read after it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IrregularSizes {
    pub two: TwoLevelSizes,
    pub cells: u32,
    pub refs: u32,
    pub sub_cells: u32,
    pub sub_refs: u32,
    pub sub_pairs: u32,
    pub sub_kept: u32,
    /// The earlier build lowered its sub-grid density or left sub-grids out (the candidate pairs
    /// of the density asked for, past the budget), and the options it ended with.
    pub sub_pairs_dropped: Option<u64>,
    pub sub_options: (u32, f32),
    /// The slots its merge rounds ran (`GpuIrregular::merge_runs`).
    pub merge_runs: u64,
    /// Its blocks' merge: where it left no block to the rounds over the grid, a rebuild at the
    /// same budget runs none of those rounds (and builds again at exact sizes if it finds one).
    pub merge_blocks: MergeBlocks,
}

impl GpuIrregular {
    /// This grid's exact sizes, for a rebuild of the same scene.
    pub fn sizes(&self) -> IrregularSizes {
        let c = |n: u64| n.min(u32::MAX as u64) as u32;
        IrregularSizes {
            two: TwoLevelSizes::of(&self.params, &self.level2),
            cells: c(self.cell_count),
            refs: c(self.cell_ref_count),
            sub_cells: c(self.sub_cell_count),
            sub_refs: c(self.sub_grid_refs),
            sub_pairs: c(self.sub_pair_count),
            sub_kept: c(self.ref_count - self.cell_ref_count),
            sub_pairs_dropped: self.sub_pairs_dropped,
            sub_options: self.sub_options,
            merge_runs: self.merge_runs,
            merge_blocks: self.merge_blocks,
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
        // A build whose sub-grids would pass their pair budget is built again at a lower
        // density, or without them (`rules::lower_sub_density`); a rebuild of such a grid starts
        // from the options it ended with.
        let mut irr = *irr;
        let mut dropped = sizes.and_then(|s| s.sub_pairs_dropped);
        if let Some(s) = sizes.filter(|s| s.sub_pairs_dropped.is_some()) {
            (irr.sub_min, irr.sub_density) = s.sub_options;
        }
        let mut lowering = 0;
        let (mut grid, timings) = sized_or_exact(ctx, sizes, |s| loop {
            let r = self.try_irregular(ctx, scene, opts, &irr, s);
            let too_large = r.as_ref().err().and_then(|e| e.downcast_ref());
            match too_large {
                Some(&SubGridsTooLarge(pairs)) if irr.sub_min > 0 => {
                    // The pairs of the density asked for.
                    dropped.get_or_insert(pairs);
                    lowering += 1;
                    rules::lower_sub_density(&mut irr, lowering);
                }
                _ => return r,
            }
        })?;
        grid.sub_pairs_dropped = dropped;
        grid.sub_options = (irr.sub_min, irr.sub_density);
        Ok((grid, timings))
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
        let (two, two_timings) = self.build_two_level_with(
            ctx,
            scene,
            opts,
            TriLayout::Indexed,
            false,
            sizes.map(|s| s.two),
        )?;
        let GpuTwoLevel {
            params,
            mut level2,
            params_buf,
            blocks,
            leaf_begin,
            leaves,
            refs: refs0,
            top_refs,
            spanning,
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
        // A sub-grid's sub-cells number at most its density times its references (and these, one
        // leaf cell's, are among the two-level grid's): the counters hold their total.
        anyhow::ensure!(
            irr.sub_min == 0
                || (irr.sub_density as f64) * (level2.leaf_refs() as f64) < 2f64.powi(31),
            "irregular grid: sub-grids of density {} over {} leaf references could number 2^31 \
             sub-cells or more (lower --sub-density)",
            irr.sub_density,
            level2.leaf_refs()
        );
        let k = &self.irregular;
        // Room for the top skip and the two optional stages: the cells' copy per leaf cell and the
        // triangles'.
        let mut passes = opts.top.timing.timer(ctx, STAGE_NAMES.len() as u32 + 3)?;
        let live = LiveCounts {
            live: ctx.buffer("live cells", slots as u64 * 4, MemoryKind::Device)?,
            counts: ctx.buffer("live cell references", slots as u64 * 4, MemoryKind::Device)?,
        };
        let subs = SubCounts::new(ctx, slots)?;
        let sub_totals = SubPairs::totals(ctx)?;
        let id_scan = self.scanner.scratch(ctx, slots)?;
        let begin_scan = self.scanner.scratch(ctx, slots)?;
        let sub_cell_scan = self.scanner.scratch(ctx, slots)?;
        let sub_ref_scan = self.scanner.scratch(ctx, slots)?;
        let budget = k.merge.block_budget(ctx, irr.merge_block_words);
        // What an earlier build of the same scene found at this budget: where it left no block
        // to the rounds over the grid, this one runs none of them; where it left some, the rounds
        // run over every block anyway, and this one leaves the block pass out (on the larger
        // scenes its blocks cost more than the rounds save, docs/results.md §41), unless
        // `GRIDRAY_MERGE_BOTH=1` keeps it (then the rounds run over work lists, which after the
        // block pass hold only the blocks left), for measurements.
        let found = sizes
            .map(|s| s.merge_blocks)
            .filter(|b| budget > 0 && b.budget == budget);
        let both = crate::grid::stages::env_switch("GRIDRAY_MERGE_BOTH") == Some(true)
            && found.is_some_and(|b| b.left > 0);
        let state = MergeState::new(
            ctx,
            slots,
            level2.leaf_refs(),
            plan.len(),
            irr.arena_slack,
            both || Merge::work_lists(ctx, &plan, slots, irr.merge_lists_from),
        )?;
        let merge_plan = MergePlan {
            budget: match found {
                Some(b) if b.left > 0 && !both => 0,
                _ => budget,
            },
            tops,
            grid_rounds: found.is_none_or(|b| b.left != 0),
            merge_cap: irr.merge_cap,
        };
        let merge_pass = MergePass {
            blocks: merge_plan.budget > 0 && !plan.is_empty(),
            grid: merge_plan.grid_rounds && !plan.is_empty(),
        };
        // The merge counters whole (one copy: totals, rounds' runs, block counts), then the
        // sub-grid totals.
        let readback = ctx.buffer(
            "irregular totals readback",
            state.counter.size + 16,
            MemoryKind::Readback,
        )?;
        let merge_counts = |words: &[u32]| {
            let runs = state.runs_offset() as usize / 4;
            let runs: u64 = words[runs..runs + state.rounds as usize]
                .iter()
                .map(|&w| w as u64)
                .sum();
            let b = state.blocks_word() as usize;
            (runs, words[b], words[b + 1])
        };

        // Submission 1: cells, merge rounds, owners, sub-grids, numbering.
        let mut rec = ctx.recorder()?;
        rec.pass(&mut passes, STAGE_NAMES[0], |r| {
            // The counters the merge clears first and the sub-grid totals, filled beside cells
            // init (which uses neither) rather than each with a barrier of its own.
            r.fill_early(&state.counter, 0);
            r.fill_early(&sub_totals, 0);
            // The block pass starts every cell it does not merge itself (glsl/grid/merge_blocks.comp).
            match merge_pass.blocks {
                true => Ok(()),
                false => k.init.record(r, &params_buf, &state, tops),
            }
        })?;
        let merge_inputs = MergeInputs {
            params: &params_buf,
            state: &state,
            refs0: &refs0,
            rounds: &plan,
            plan: merge_plan,
        };
        rec.pass(&mut passes, STAGE_NAMES[1], |r| {
            k.merge.record_blocks(r, &merge_inputs)
        })?;
        let links = rec.pass(&mut passes, STAGE_NAMES[2], |r| {
            k.merge.record_rounds(r, &merge_inputs)
        })?;
        rec.pass(&mut passes, STAGE_NAMES[3], |r| {
            k.merge
                .record_owners(r, &params_buf, &state, links, irr, &live, &subs)
        })?;
        // Four scans over the leaf cells at once: live flags into cell ids, reference counts into
        // first references, sub-cell counts into each sub-grid's first sub-cell, and the
        // sub-grids' reference counts (which number the next passes' work).
        rec.pass(&mut passes, STAGE_NAMES[4], |r| {
            self.scanner.record_many(
                r,
                &[
                    (&live.live, &id_scan),
                    (&live.counts, &begin_scan),
                    (&subs.cells, &sub_cell_scan),
                    (&subs.refs, &sub_ref_scan),
                ],
                slots,
            )
        })?;
        // A first build reads the totals (submission 1 ends) and sizes the output exactly; a
        // rebuild goes on in the same submission at the earlier sizes. Counter words: 0, the
        // sub-grids' references; 1, the live cells; 2, their references; 3, the sub-cells. With
        // them, the slots each merge round ran (the same in a rebuild, as the rounds are).
        // With the runs, the two block counts (a rebuild reads them all at its end).
        let (cell_count, cell_refs, sub_cells, sub_refs, mut merge_runs, mut merge_blocks) =
            match sizes {
                None => {
                    let all = (&state.counter, 0, state.counter.size);
                    let words = submit_and_read_words(rec, &[all], &readback)?;
                    rec = ctx.recorder()?;
                    let (runs, merged, left) = merge_counts(&words);
                    let blocks = MergeBlocks {
                        budget,
                        merged,
                        left,
                    };
                    (words[1], words[2], words[3], words[0], runs, blocks)
                }
                Some(s) => {
                    let blocks = MergeBlocks {
                        budget,
                        ..s.merge_blocks
                    };
                    (s.cells, s.refs, s.sub_cells, s.sub_refs, 0, blocks)
                }
            };
        // The sub-cell total itself is the key of dropped pairs.
        anyhow::ensure!(
            sub_cells < u32::MAX,
            "irregular grid: {sub_cells} sub-cells, but their key takes fewer than 2^32 - 1"
        );

        // The map, the expanded cells, and the sub-grids' candidates.
        let map = ctx.buffer("irregular leaf map", slots as u64 * 4, MemoryKind::Device)?;
        let cells = ctx.buffer(
            "irregular cells",
            cell_count as u64 * CELL_BYTES,
            MemoryKind::Device,
        )?;
        let sub_ranges = CellRanges::output(ctx, sub_cells as u64)?;
        level2.leaf_cells = map.shader_address();
        level2.cells = cells.shader_address();
        level2.subs = sub_ranges.shader_address();
        let numbering = Numbering {
            ids: &live.live,
            begins: &live.counts,
            sub_bases: &subs.cells,
        };
        // Sized exactly, as the cells are.
        let layout = Expand::layout(ctx, slots, cell_count, irr);
        let live_slots = match layout {
            ExpandLayout::Slots => None,
            _ => Some(ctx.buffer(
                "irregular live slots",
                cell_count.max(1) as u64 * 4,
                MemoryKind::Device,
            )?),
        };
        // The references' count where it is known before the expansion: a rebuild's, or where
        // no sub-grid adds references.
        let known_refs = match sizes {
            Some(s) => Some(cell_refs as u64 + s.sub_kept as u64),
            None if sub_refs == 0 => Some(cell_refs as u64),
            None => None,
        };
        // Timed by stage, every stage runs alone so that its figure is its own. Else two stages
        // run beside the expansion's dispatch, whose barrier they join (`Recorder::beside`): the
        // two-level grid's top skip (its last stage there), and the references' compaction where
        // their count is known; `BuildOptions::beside` can leave either alone. The expansion
        // reads neither's output (only blocks with content, whose words the top skip leaves
        // alone) and writes nothing they read.
        let beside_stages = opts.top.beside_stages();
        let skip_beside = beside_stages.top_skip;
        let early_refs = match known_refs.filter(|_| beside_stages.refs_compact) {
            Some(n) => Some(references(ctx, n)?),
            None => None,
        };
        let top_skip =
            |r: &mut Recorder| self.record_top_skip(r, ctx, opts, &params_buf, &blocks, tops);
        let compact = |r: &mut Recorder, refs: &Buffer| {
            k.compact.record(
                r,
                &params_buf,
                &state,
                &refs0,
                &live.counts,
                refs,
                cell_refs,
            )
        };
        let any_beside = skip_beside || early_refs.is_some();
        let mut beside = |r: &mut Recorder| {
            if skip_beside {
                top_skip(r)?;
            }
            match &early_refs {
                Some(refs) => compact(r, refs),
                None => Ok(()),
            }
        };
        if !skip_beside {
            rec.pass(&mut passes, TOP_SKIP, top_skip)?;
        }
        rec.pass(&mut passes, STAGE_NAMES[5], |r| {
            k.expand.record(
                r,
                &params_buf,
                &state,
                &refs0,
                &numbering,
                irr,
                &map,
                &cells,
                layout,
                live_slots.as_ref(),
                any_beside.then_some(&mut beside as &mut Beside),
            )
        })?;
        let counts = SubPairs::counts(ctx, sub_refs)?;
        let count_scan = self.scanner.scratch(ctx, sub_refs.max(1))?;
        let inputs = SubInputs {
            state: &state,
            refs0: &refs0,
            subs: &subs,
            counts: &counts,
            totals: &sub_totals,
        };
        rec.pass(&mut passes, STAGE_NAMES[6], |r| {
            if sub_refs == 0 {
                return Ok(());
            }
            k.sub_pairs
                .record_count(r, scene, &params_buf, &inputs, sub_refs)
        })?;
        rec.pass(&mut passes, STAGE_NAMES[7], |r| {
            if sub_refs == 0 {
                return Ok(());
            }
            self.scanner.record(r, &counts, sub_refs, &count_scan)
        })?;
        let sub_pairs = match sizes {
            Some(s) => s.sub_pairs,
            None if sub_refs == 0 => 0,
            None => {
                let t: [u32; 4] = submit_and_read(rec, &sub_totals, 0, &readback)?;
                rec = ctx.recorder()?;
                let total = t[0] as u64 | (t[2] as u64) << 32;
                if rules::sub_pairs_too_many(total, level2.leaf_refs()) {
                    return Err(SubGridsTooLarge(total).into());
                }
                t[0]
            }
        };
        let pairs = WritePairs::output(ctx, sub_pairs)?;
        let tiles = self.compact_pairs.tiles(ctx, &self.scanner, sub_pairs)?;
        rec.pass(&mut passes, STAGE_NAMES[8], |r| {
            if sub_pairs == 0 {
                return Ok(());
            }
            k.sub_pairs
                .record_pairs(r, scene, &params_buf, &inputs, &pairs, tiles.as_ref())
        })?;
        let sub_kept = match sizes {
            Some(s) => s.sub_kept,
            None if sub_pairs == 0 => 0,
            None => {
                let t: [u32; 2] = submit_and_read(rec, &sub_totals, 0, &readback)?;
                rec = ctx.recorder()?;
                t[1]
            }
        };
        // The kept pairs moved ahead and sorted alone (or, below the compaction's threshold, every
        // slot sorted); a rebuild's slots past this build's kept pairs get the key ~0, which
        // sorts after every sub-cell, as the dropped pairs do.
        let compacted = tiles.is_some();
        let sorted_slots = self.compact_pairs.sorted_slots(sub_pairs, sub_kept);
        rec.pass(&mut passes, STAGE_NAMES[9], |r| match &tiles {
            Some(t) if sub_pairs > 0 => {
                let kept_word = sub_totals.shader_address_at(4);
                self.compact_pairs
                    .record(r, &self.scanner, t, &pairs, kept_word, sub_kept)
            }
            _ => Ok(()),
        })?;
        let sort_scratch = self
            .sorter
            .scratch(ctx, &self.scanner, sorted_slots.max(1))?;
        let mut sorted = (&pairs.keys, &pairs.vals);
        rec.pass(&mut passes, STAGE_NAMES[10], |r| {
            if sub_pairs > 0 {
                sorted = pairs.record_sort_n(
                    r,
                    self,
                    &sort_scratch,
                    compacted,
                    sorted_slots,
                    sort_bits(sub_cells as u64 + 1),
                )?;
            }
            Ok(())
        })?;
        let (sorted_keys, sorted_vals) = sorted;
        let ref_count = cell_refs as u64 + sub_kept as u64;
        // The references: the cells' (compacted beside the expansion where it has them), then
        // the sub-cells'.
        let compacted_refs = early_refs.is_some();
        let refs = match early_refs {
            Some(refs) => refs,
            None => references(ctx, ref_count)?,
        };
        rec.pass(&mut passes, STAGE_NAMES[11], |r| {
            if compacted_refs {
                return Ok(());
            }
            compact(r, &refs)
        })?;
        rec.pass(&mut passes, STAGE_NAMES[12], |r| {
            if sub_pairs == 0 {
                return Ok(());
            }
            // After the cells' references, as many as the device counted (counter word 2).
            let copy = CopyPrefix {
                vals: sorted_vals,
                dst: &refs,
                count: sub_kept,
                after: Some(state.counter.shader_address_at(8)),
            };
            self.ranges.record(
                r,
                sorted_keys,
                sorted_slots,
                &sub_ranges,
                sub_cells,
                Some(copy),
            )
        })?;
        let slot_cells = if irr.cells_per_leaf() {
            let buf = CopyCells::output(ctx, slots as u64)?;
            rec.pass(&mut passes, COPY_CELLS_STAGE, |r| {
                k.copy_cells
                    .record(r, &map, &cells, cell_count, slots, &buf)
            })?;
            level2.slot_cells = buf.shader_address();
            Some(buf)
        } else {
            None
        };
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
            opts.top.triangles,
        )?;
        let (cell_count, cell_refs, sub_cells, sub_refs, sub_pairs, sub_kept) = match sizes {
            None => {
                rec.submit_and_wait()?;
                (
                    cell_count, cell_refs, sub_cells, sub_refs, sub_pairs, sub_kept,
                )
            }
            Some(s) => {
                // A rebuild reads the totals at the end: where any outgrew the earlier build's,
                // the caller builds again at exact sizes.
                // The merge counters, then the sub-grid totals'.
                let words = submit_and_read_words(
                    rec,
                    &[
                        (&state.counter, 0, state.counter.size),
                        (&sub_totals, 0, 16),
                    ],
                    &readback,
                )?;
                let (runs, merged, left) = merge_counts(&words);
                merge_runs = runs;
                if merge_pass.blocks {
                    (merge_blocks.merged, merge_blocks.left) = (merged, left);
                }
                let sub = &words[words.len() - 4..];
                let (sr, c, r, sc) = (words[0], words[1], words[2], words[3]);
                let (sp, sk) = if sr == 0 { (0, 0) } else { (sub[0], sub[1]) };
                let grew = c > s.cells
                    || r > s.refs
                    || sc > s.sub_cells
                    || sr > s.sub_refs
                    || sp > s.sub_pairs
                    || sk > s.sub_kept
                    || (sr > 0 && sub[2] != 0)
                    // Blocks left to rounds over the grid that this build did not run.
                    || (!merge_plan.grid_rounds && left > 0);
                if grew {
                    return Ok(None);
                }
                (c, r, sc, sr, sp, sk)
            }
        };
        let ref_count = cell_refs as u64 + sub_kept as u64;
        let mut stages = two_timings.stages;
        stages.extend(passes.times()?);
        let scratch = two_timings.scratch_bytes
            + state.bytes()
            + live.live.size
            + live.counts.size
            + subs.cells.size
            + subs.refs.size
            + counts.size
            + pairs.bytes()
            + tiles.as_ref().map_or(0, Tiles::bytes)
            + sort_scratch.bytes()
            + live_slots.as_ref().map_or(0, |b| b.size)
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
            sub_ranges,
            cell_count: cell_count as u64,
            cell_ref_count: cell_refs as u64,
            ref_count,
            sub_cell_count: sub_cells as u64,
            sub_grid_refs: sub_refs as u64,
            sub_pair_count: sub_pairs as u64,
            sub_pairs_dropped: None,
            sub_options: (irr.sub_min, irr.sub_density),
            slot_cells,
            rounds: plan.len() as u32,
            merge_runs,
            merge_blocks,
            merge_pass,
            leaf_cells: slots as u64,
            leaf_refs: level2.leaf_refs(),
            top_refs,
            spanning,
            tris,
        };
        Ok(Some((grid, stages, scratch)))
    }
}

/// A build's sub-grids would pass their pair budget: their candidate pairs.
#[derive(Debug)]
struct SubGridsTooLarge(u64);

impl std::fmt::Display for SubGridsTooLarge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sub-grids of {} candidate pairs, past their budget",
            self.0
        )
    }
}

impl std::error::Error for SubGridsTooLarge {}

/// The irregular grid's references buffer for `count` references (the cells', then the
/// sub-cells').
fn references(ctx: &Context, count: u64) -> Result<Buffer> {
    anyhow::ensure!(
        count < 1 << 31,
        "irregular grid: {count} references, but a cell's first takes fewer than 2^31 \
         (lower --leaf-density or --sub-density)"
    );
    ctx.buffer("irregular references", count * 4, MemoryKind::Device)
}
