//! The two-level grid built on the GPU: the top level's six stages and its spanning pass, then the
//! leaf level's twelve, each its own pipeline and named timed pass.
//!
//! Submission 1 (in the top level's build): bounds, count, spanning, scan; the host reads the top
//! level's reference total. Submission 2: the top level's write pairs, sort and cell ranges, then leaf
//! bounds, leaf resolution, leaf probe, leaf choice, leaf cell scan, leaf count and leaf scan; the
//! host reads the exact leaf cell and candidate pair totals. Submission 3: leaf write pairs (which
//! drops, by a conservative triangle-box test, the pairs whose triangle misses its leaf cell); the
//! host reads how many pairs were kept. Submission 4: leaf compact (the kept pairs moved ahead),
//! leaf sort (of the kept pairs alone), leaf cell ranges, which also copy the kept references into
//! a buffer of exactly their size, and the top skip.

use super::{Level2, PARAMS_BYTES};
use crate::error::Error;
use crate::grid::build::{read_spanning, sized_or_exact, submit_and_read, Attempt, UniformSizes};
use crate::grid::stages::{
    CellRanges, Choice, CompactPairs, CopyPrefix, LeafBounds, LeafChoose, LeafCount, LeafPairs,
    LeafRes, Tiles, TopRefs, TopSkip, WritePairs,
};
use crate::grid::{BuildKernels, BuildOptions, BuildTimings, GpuScene, GridParams, TriLayout};
use crate::prims::sort_bits;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::{bail, Result};

/// The two-level build's stages in order, defined once.
pub const STAGE_NAMES: [&str; 19] = [
    "top bounds",
    "top count",
    "top spanning",
    "top scan",
    "top write pairs",
    "top sort",
    "top cell ranges",
    "leaf bounds",
    "leaf resolution",
    "leaf probe",
    "leaf choice",
    "leaf cell scan",
    "leaf count",
    "leaf scan",
    "leaf write pairs",
    "leaf compact",
    "leaf sort",
    "leaf cell ranges",
    "top skip",
];
const TOP: [&str; 6] = [
    STAGE_NAMES[0],
    STAGE_NAMES[1],
    STAGE_NAMES[3],
    STAGE_NAMES[4],
    STAGE_NAMES[5],
    STAGE_NAMES[6],
];
const TOP_SPANNING: &str = STAGE_NAMES[2];
const LEAF_BOUNDS: &str = STAGE_NAMES[7];
const LEAF_RES: &str = STAGE_NAMES[8];
const LEAF_PROBE: &str = STAGE_NAMES[9];
const LEAF_CHOICE: &str = STAGE_NAMES[10];
const LEAF_CELL_SCAN: &str = STAGE_NAMES[11];
const LEAF_COUNT: &str = STAGE_NAMES[12];
const LEAF_SCAN: &str = STAGE_NAMES[13];
const LEAF_PAIRS: &str = STAGE_NAMES[14];
const LEAF_COMPACT: &str = STAGE_NAMES[15];
const LEAF_SORT: &str = STAGE_NAMES[16];
const LEAF_RANGES: &str = STAGE_NAMES[17];
pub(crate) const TOP_SKIP: &str = STAGE_NAMES[18];

#[derive(Clone, Debug)]
pub struct TwoLevelOptions {
    /// The top level's build (its density is the top density).
    pub top: BuildOptions,
    /// Leaf cells per reference of a top cell.
    pub leaf_density: f32,
    /// The most spanning triangles (walls and floors of the scene's size, `spanning_cut`) the
    /// structure takes out of its cells into a list every ray tests before its walk; where more
    /// span, it keeps none. 0: none.
    pub spanning: u32,
}

/// The leaf level's own pipelines.
pub struct LeafKernels {
    bounds: LeafBounds,
    res: LeafRes,
    choose: LeafChoose,
    count: LeafCount,
    pairs: LeafPairs,
    skip: TopSkip,
}

impl LeafKernels {
    pub fn new(
        ctx: &Context,
        workgroup: u32,
        pairs: crate::grid::stages::PairLayout,
    ) -> Result<Self> {
        Ok(LeafKernels {
            bounds: LeafBounds::new(ctx, workgroup)?,
            res: LeafRes::new(ctx, workgroup)?,
            choose: LeafChoose::new(ctx, workgroup)?,
            count: LeafCount::new(ctx, workgroup)?,
            pairs: LeafPairs::new(ctx, workgroup, pairs)?,
            skip: TopSkip::new(ctx, workgroup)?,
        })
    }
}

/// The structure the two-level traversal kernel reads.
pub struct GpuTwoLevel {
    pub params: GridParams,
    pub level2: Level2,
    /// `GridParams` then `Level2`.
    pub params_buf: Buffer,
    /// Per top cell: its leaf block (8 words) and its first leaf cell.
    pub blocks: Buffer,
    pub leaf_begin: Buffer,
    /// Per leaf cell: `[start, end)` in `refs`.
    pub leaves: Buffer,
    pub refs: Buffer,
    pub top_refs: u64,
    /// The spanning triangles (`params.spanning()` of them), in index order.
    pub spanning: Option<Buffer>,
    /// The copies of the triangles traversal reads (see `stages::Gather`), unless it reads the
    /// scene's indices and vertices.
    pub tris: Option<crate::grid::GatheredTris>,
}

impl GpuTwoLevel {
    pub fn memory_bytes(&self) -> u64 {
        PARAMS_BYTES
            + self.params.cells() * super::TOP_CELL_BYTES
            + self.level2.leaf_cells() * 8
            + self.level2.leaf_refs() * 4
            + self.params.spanning_bytes()
            + crate::grid::build::tris_bytes(&self.tris)
    }

    /// Copies the structure back (for tests and for finishing cut rays on the CPU mirror).
    pub fn download(&self, ctx: &Context) -> Result<super::TwoLevelGrid> {
        let leaves: Vec<u32> = ctx.read_pod(&self.leaves)?;
        let cells = self.params.cells() as usize;
        let leaf_cells = self.level2.leaf_cells() as usize;
        let leaf_refs = self.level2.leaf_refs() as usize;
        let words: Vec<u32> = ctx.read_pod(&self.blocks)?;
        // Buffers of zero elements are allocated at a minimum size: take the real lengths.
        let mut g = super::TwoLevelGrid {
            params: self.params,
            leaf_density: self.level2.density[0],
            blocks: words
                .chunks_exact(8)
                .take(cells)
                .map(super::leaf::LeafBlock::from_words)
                .collect(),
            leaf_begin: ctx.read_pod(&self.leaf_begin)?,
            leaves: leaves.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
            refs: ctx.read_pod(&self.refs)?,
            top_refs: self.top_refs,
            cell_frames: self.level2.cell_frames(&self.params),
            spanning: read_spanning(ctx, &self.spanning, self.params.spanning())?,
        };
        g.leaf_begin.truncate(cells);
        g.leaves.truncate(leaf_cells);
        g.refs.truncate(leaf_refs);
        Ok(g)
    }
}

fn over_limit(what: &str, total: u64) -> Error {
    Error::OverBindingLimit {
        what: format!("the two-level grid's {total} {what} (32-bit indices)"),
        needed: total * 4,
        limit: u32::MAX as u64 * 4,
        advice: "; lower --leaf-density or --top-density".into(),
    }
}

/// The buffer sizes of a two-level grid: a rebuild given them records every stage in one
/// submission (`BuildKernels::rebuild_two_level`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TwoLevelSizes {
    pub top: UniformSizes,
    pub leaf_cells: u32,
    /// Leaf pairs before the triangle-box test.
    pub leaf_pairs: u32,
    /// Leaf references kept.
    pub leaf_refs: u32,
}

impl TwoLevelSizes {
    pub(crate) fn of(p: &GridParams, l2: &Level2) -> TwoLevelSizes {
        let small = |v: u64| v.min(u32::MAX as u64) as u32;
        TwoLevelSizes {
            top: UniformSizes::of(p),
            leaf_cells: small(l2.leaf_cells()),
            leaf_pairs: small(l2.leaf_box_refs()),
            leaf_refs: small(l2.leaf_refs()),
        }
    }

    fn holds(&self, p: &GridParams, l2: &Level2) -> bool {
        self.top.holds(p)
            // The leaf cell total itself is the key of dropped pairs: it must stay below ~0.
            && l2.leaf_cells() <= self.leaf_cells as u64
            && l2.leaf_box_refs() <= self.leaf_pairs as u64
            && l2.leaf_refs() <= self.leaf_refs as u64
    }

    fn usable(&self) -> bool {
        self.top.usable()
            && self.leaf_cells > 0
            && self.leaf_cells < u32::MAX
            && self.leaf_pairs > 0
            && self.leaf_refs > 0
    }
}

impl GpuTwoLevel {
    /// This grid's exact sizes, for a rebuild of the same scene.
    pub fn sizes(&self) -> TwoLevelSizes {
        TwoLevelSizes::of(&self.params, &self.level2)
    }
}

impl BuildKernels {
    /// The top skip of a grid whose `blocks` hold `cells` top cells (their words 0 written), with
    /// its barrier.
    pub(crate) fn record_top_skip(
        &self,
        rec: &mut Recorder,
        ctx: &Context,
        opts: &TwoLevelOptions,
        params: &Buffer,
        blocks: &Buffer,
        cells: u32,
    ) -> Result<()> {
        let up_to = opts.top.top_skip_fused_up_to;
        self.leaf
            .skip
            .record(rec, ctx, params, blocks, cells, up_to)
    }

    /// The most top cells whose top skip runs in one dispatch (`stages::TopSkip::fused_cells`).
    pub fn top_skip_fused_cells(&self) -> u32 {
        self.leaf.skip.fused_cells
    }

    /// Builds the two-level grid at exact sizes (four submissions, three host readbacks).
    pub fn build_two_level(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &TwoLevelOptions,
    ) -> Result<(GpuTwoLevel, BuildTimings)> {
        self.build_two_level_with(ctx, scene, opts, opts.top.triangles, true, None)
    }

    /// Builds again at the sizes of an earlier build of the same scene and options
    /// (`GpuTwoLevel::sizes`): one submission, no mid-build readback; where this build needs
    /// more, it is built again at its exact sizes (the timings then include both).
    pub fn rebuild_two_level(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &TwoLevelOptions,
        sizes: TwoLevelSizes,
    ) -> Result<(GpuTwoLevel, BuildTimings)> {
        self.build_two_level_with(ctx, scene, opts, opts.top.triangles, true, Some(sizes))
    }

    /// The two-level build, with the gather pass for `triangles` (the irregular grid, which
    /// gathers its own references, asks for none), at `sizes` where given; without the top skip
    /// unless `top_skip` (the irregular build records it beside its expansion,
    /// `record_top_skip`).
    pub(crate) fn build_two_level_with(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &TwoLevelOptions,
        triangles: TriLayout,
        top_skip: bool,
        sizes: Option<TwoLevelSizes>,
    ) -> Result<(GpuTwoLevel, BuildTimings)> {
        if !(opts.leaf_density.is_finite() && opts.leaf_density > 0.0) {
            bail!(
                "leaf density must be a positive number, got {}",
                opts.leaf_density
            );
        }
        sized_or_exact(ctx, sizes.filter(TwoLevelSizes::usable), |s| {
            self.try_two_level(ctx, scene, opts, triangles, top_skip, s)
        })
    }

    /// One attempt of the build; None where `sizes` were given and this build needs more.
    fn try_two_level(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &TwoLevelOptions,
        triangles: TriLayout,
        top_skip: bool,
        sizes: Option<TwoLevelSizes>,
    ) -> Result<Attempt<GpuTwoLevel>> {
        let mut passes = opts.top.timing.timer(ctx, STAGE_NAMES.len() as u32 + 1)?;
        let l2_bytes = size_of::<Level2>() as u64;
        let l2_at = size_of::<GridParams>() as u64;
        let top_sizes = sizes.map(|s| s.top);
        let top = self.record_uniform(
            ctx,
            scene,
            &opts.top,
            &mut passes,
            &TOP,
            l2_bytes,
            top_sizes,
            Some((TOP_SPANNING, opts.spanning)),
        )?;
        let crate::grid::build::TopLevel {
            params,
            cap: top_cap,
            params_buf,
            cells: top_cells,
            pairs: top_pairs,
            primary: top_primary,
            recorder: mut rec,
            scratch_bytes: top_scratch,
            spanning,
        } = top;
        let cells = match params {
            Some(p) => u32::try_from(p.cells()).map_err(|_| over_limit("top cells", p.cells()))?,
            None => top_cap.cells,
        };
        let (keys, vals) = top_pairs.sorted(top_primary);
        let top_refs = TopRefs {
            keys,
            vals,
            count: top_pairs.count,
        };
        let blocks = ctx.buffer("leaf blocks", cells as u64 * 32, MemoryKind::Device)?;
        let extents = LeafBounds::output(ctx, cells)?;
        let alt = ctx.buffer("coarse leaf blocks", cells as u64 * 32, MemoryKind::Device)?;
        let candidates = ctx.buffer(
            "leaf candidates",
            LeafCount::candidate_bytes(cells),
            MemoryKind::Device,
        )?;
        let leaf_begin = ctx.buffer("first leaf cells", cells as u64 * 4, MemoryKind::Device)?;
        let leaf_counts = ctx.buffer(
            "leaf counts per top reference",
            top_refs.count as u64 * 4,
            MemoryKind::Device,
        )?;
        let cell_scan = self.scanner.scratch(ctx, cells)?;
        let ref_scan = self.scanner.scratch(ctx, top_refs.count)?;
        let readback = ctx.buffer("leaf totals readback", PARAMS_BYTES, MemoryKind::Readback)?;
        // A rebuild allocates the leaf level now, at the earlier build's sizes.
        let leaf_level = match sizes {
            Some(s) => Some(self.leaf_level(ctx, s.leaf_cells, s.leaf_pairs, s.leaf_refs)?),
            None => None,
        };
        let mut level2 = Level2 {
            leaf_begin: leaf_begin.shader_address(),
            blocks: blocks.shader_address(),
            density: [opts.leaf_density, 0.0, 0.0, 0.0],
            leaf_cells: leaf_level
                .as_ref()
                .map_or([0; 2], |l| l.leaves.shader_address()),
            spanning: spanning.as_ref().map_or([0; 2], Buffer::shader_address),
            ..Default::default()
        };

        // After the top level's stages: leaf resolutions and counts, scanned. The buffers the leaf
        // stages clear first are filled beside the parameters' update, under its barrier
        // (`Recorder::fill_early`), rather than each behind a barrier of its own; a rebuild's
        // pair tile counts too (a first build allocates them later).
        let update = level2;
        rec.pass(&mut passes, LEAF_BOUNDS, |r| {
            r.update(&params_buf, l2_at, bytemuck::bytes_of(&update));
            LeafBounds::clear_early(r, &extents);
            r.fill_early(&candidates, 0);
            if let Some(t) = leaf_level.as_ref().and_then(|l| l.tiles.as_ref()) {
                CompactPairs::clear_early(r, t);
            }
            r.barrier(&[&params_buf]);
            self.leaf
                .bounds
                .record(r, scene, &params_buf, &top_refs, &extents)
        })?;
        let lanes = self.leaf.res.lanes(cells, opts.top.leaf_res_lanes)?;
        rec.pass(&mut passes, LEAF_RES, |r| {
            self.leaf.res.record(
                r,
                &params_buf,
                &top_cells,
                &extents,
                cells,
                lanes,
                &blocks,
                &alt,
            )
        })?;
        rec.pass(&mut passes, LEAF_PROBE, |r| {
            self.leaf.count.record_probe(
                r,
                scene,
                &params_buf,
                &top_refs,
                &blocks,
                (&extents, &alt, &top_cells),
                &candidates,
            )
        })?;
        let choice = Choice {
            top_ranges: &top_cells,
            candidates: &candidates,
            alt: &alt,
            extents: &extents,
        };
        rec.pass(&mut passes, LEAF_CHOICE, |r| {
            self.leaf
                .choose
                .record(r, &params_buf, &choice, cells, &blocks, &leaf_begin)
        })?;
        // The first leaf cells' scan, which the leaf count does not read: timed by stage it runs
        // alone, so that its figure is its own; else beside the count (`Recorder::beside`),
        // unless `BuildOptions::beside` leaves it alone.
        let beside = opts.top.beside_stages().leaf_cell_scan;
        rec.pass(&mut passes, LEAF_CELL_SCAN, |r| {
            let scan = |r: &mut Recorder| self.scanner.record(r, &leaf_begin, cells, &cell_scan);
            if beside {
                r.beside(scan)
            } else {
                scan(r)
            }
        })?;
        rec.pass(&mut passes, LEAF_COUNT, |r| {
            self.leaf
                .count
                .record(r, scene, &params_buf, &top_refs, &blocks, &leaf_counts)
        })?;
        rec.pass(&mut passes, LEAF_SCAN, |r| {
            self.scanner
                .record(r, &leaf_counts, top_refs.count, &ref_scan)
        })?;
        let (params, leaf, cap, leaf_cells) = match (params, leaf_level) {
            (Some(params), _) => {
                // A first build: the host reads the exact leaf totals (submission 2 ends).
                let back = submit_and_read::<Level2>(rec, &params_buf, l2_at, &readback)?;
                level2.totals = back.totals;
                level2.max_dims = back.max_dims;
                // The cell-frame references (kept.y), which the update below must not reset.
                level2.kept = back.kept;
                rec = ctx.recorder()?;
                drop((cell_scan, ref_scan, extents, alt, candidates));
                let leaf_cells = level2.leaf_cells();
                let total = level2.leaf_box_refs();
                // The leaf cell total itself is the key of dropped pairs.
                if leaf_cells >= u32::MAX as u64 {
                    return Err(over_limit("leaf cells", leaf_cells).into());
                }
                if total > u32::MAX as u64 {
                    return Err(over_limit("leaf references", total).into());
                }
                // Kept references are not known yet: their buffer comes after the sort.
                let leaf = self.leaf_level(ctx, leaf_cells as u32, total as u32, 0)?;
                level2.leaf_cells = leaf.leaves.shader_address();
                rec.update(&params_buf, l2_at, bytemuck::bytes_of(&level2));
                rec.barrier(&[&params_buf]);
                (Some(params), leaf, None, leaf_cells as u32)
            }
            // A rebuild: the scratch above lives until the one submission is done.
            (None, Some(leaf)) => match sizes {
                Some(s) => (None, leaf, Some(s), s.leaf_cells),
                None => bail!("a one-submission two-level build needs its leaf sizes"),
            },
            (None, None) => bail!("a one-submission two-level build needs its leaf sizes"),
        };
        let LeafLevel {
            pairs,
            leaves,
            tiles,
            kept,
        } = leaf;

        // Leaf pairs, the kept ones moved ahead and sorted, and the leaf cells' ranges. The
        // ranges and (where sized already) the sort's state are filled beside the pairs pass; a
        // first build's pair tile counts, allocated after leaf bounds, are filled by the pairs
        // pass itself (`fill_ready`).
        let sort_cleared = kept.is_some();
        rec.pass(&mut passes, LEAF_PAIRS, |r| {
            r.fill_early(&leaves, 0);
            if let Some(k) = &kept {
                self.sorter.clear_early(r, &k.sort_scratch);
            }
            self.leaf.pairs.record(
                r,
                scene,
                &params_buf,
                &top_refs,
                &blocks,
                &leaf_counts,
                &pairs,
                tiles.as_ref(),
            )
        })?;
        let KeptLevel { sort_scratch, refs } = match kept {
            Some(kept) => kept,
            None => {
                // A first build: the host reads how many pairs were kept (submission 3 ends) and
                // sorts and keeps exactly them.
                level2.kept = submit_and_read::<Level2>(rec, &params_buf, l2_at, &readback)?.kept;
                rec = ctx.recorder()?;
                self.kept_level(ctx, level2.leaf_refs() as u32, pairs.count)?
            }
        };
        // A rebuild sorts and keeps its earlier count: the slots past this build's kept pairs
        // get the key ~0, which sorts after every leaf cell (as the dropped pairs do where the
        // pairs are sorted without their compaction).
        let kept_slots = (refs.size / 4).min(pairs.count as u64) as u32;
        let compacted = tiles.is_some();
        let sorted_slots = self.compact_pairs.sorted_slots(pairs.count, kept_slots);
        let kept_word =
            params_buf.shader_address_at(l2_at + std::mem::offset_of!(Level2, kept) as u64);
        rec.pass(&mut passes, LEAF_COMPACT, |r| {
            if !sort_cleared {
                self.sorter.clear_early(r, &sort_scratch);
            }
            match &tiles {
                Some(t) => {
                    self.compact_pairs
                        .record(r, &self.scanner, t, &pairs, kept_word, kept_slots)
                }
                None => Ok(()),
            }
        })?;
        let mut sorted = None;
        rec.pass(&mut passes, LEAF_SORT, |r| {
            sorted = Some(pairs.record_sort_n(
                r,
                self,
                &sort_scratch,
                compacted,
                sorted_slots,
                sort_bits(leaf_cells as u64 + 1),
            )?);
            Ok(())
        })?;
        let (sorted_keys, sorted_vals) = sorted.expect("the sort was recorded");
        let scratch_bytes = top_scratch
            + leaf_counts.size
            + pairs.bytes()
            + tiles.as_ref().map_or(0, Tiles::bytes)
            + sort_scratch.bytes()
            + top_cells.size;
        // The kept references are the sorted pairs' values, copied as the ranges are found.
        rec.pass(&mut passes, LEAF_RANGES, |r| {
            let copy = CopyPrefix {
                vals: sorted_vals,
                dst: &refs,
                count: kept_slots,
                after: None,
            };
            self.ranges.record(
                r,
                sorted_keys,
                sorted_slots,
                &leaves,
                leaf_cells,
                Some(copy),
            )
        })?;
        if top_skip {
            rec.pass(&mut passes, TOP_SKIP, |r| {
                self.record_top_skip(r, ctx, opts, &params_buf, &blocks, cells)
            })?;
        }
        let tris = self.record_gather(
            ctx,
            &mut rec,
            &mut passes,
            scene,
            &refs,
            kept_slots,
            triangles,
        )?;
        let params = match (params, cap) {
            (Some(p), _) => {
                rec.submit_and_wait()?;
                p
            }
            (None, cap) => {
                let block: ParamsBlock = submit_and_read(rec, &params_buf, 0, &readback)?;
                if !cap.is_some_and(|c| c.holds(&block.grid, &block.level2)) {
                    return Ok(None);
                }
                level2 = block.level2;
                block.grid
            }
        };
        let stages = passes.times()?;
        let grid = GpuTwoLevel {
            params,
            level2,
            params_buf,
            blocks,
            leaf_begin,
            leaves,
            refs,
            top_refs: params.total_refs(),
            spanning,
            tris,
        };
        Ok(Some((grid, stages, scratch_bytes)))
    }

    /// The leaf level's buffers for `leaf_cells` cells and `pairs` candidate pairs, and those
    /// sized by the kept pairs where `kept` is known (a rebuild).
    fn leaf_level(
        &self,
        ctx: &Context,
        leaf_cells: u32,
        pairs: u32,
        kept: u32,
    ) -> Result<LeafLevel> {
        Ok(LeafLevel {
            pairs: WritePairs::output(ctx, pairs)?,
            leaves: CellRanges::output(ctx, leaf_cells as u64)?,
            tiles: self.compact_pairs.tiles(ctx, &self.scanner, pairs)?,
            kept: match kept {
                0 => None,
                k => Some(self.kept_level(ctx, k, pairs)?),
            },
        })
    }

    /// The sort's scratch and the references' buffer for `kept` kept pairs of `pairs` candidates.
    fn kept_level(&self, ctx: &Context, kept: u32, pairs: u32) -> Result<KeptLevel> {
        let sorted = self.compact_pairs.sorted_slots(pairs, kept);
        Ok(KeptLevel {
            sort_scratch: self.sorter.scratch(ctx, &self.scanner, sorted)?,
            refs: ctx.buffer("leaf references", kept as u64 * 4, MemoryKind::Device)?,
        })
    }
}

/// The whole parameter buffer, as a rebuild reads it back at the end.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ParamsBlock {
    grid: GridParams,
    level2: Level2,
}

/// The leaf level's pair and cell buffers, and the pairs' tile counts.
struct LeafLevel {
    pairs: crate::grid::stages::Pairs,
    leaves: Buffer,
    /// Where the pairs are compacted.
    tiles: Option<Tiles>,
    kept: Option<KeptLevel>,
}

/// What is sized by the kept leaf pairs: the sort's scratch and the references.
struct KeptLevel {
    sort_scratch: crate::prims::SortScratch,
    refs: Buffer,
}
