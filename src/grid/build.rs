//! GPU grid construction: the paper's six stages, each its own pipeline and named timed pass.
//!
//! A first build has two submissions. Submission 1: bounds and resolution -> count -> prefix sum;
//! the host then reads the parameter block (resolution, exact 64-bit reference total) and
//! allocates the pair and cell buffers at their exact sizes. Submission 2: write pairs -> radix
//! sort -> cell ranges.
//!
//! A rebuild of the same scene (`BuildKernels::rebuild`) knows those sizes from the earlier
//! build, so all six stages go into one submission with no host round trip; the host reads the
//! parameter block once the build is done and, where the scene now needs more, builds again at
//! the exact sizes.

use super::cpu::Grid;
use super::params::{initial_params, GridParams};
use super::stages::{
    Bounds, CellRanges, Count, Gather, GatheredTris, Pairs, Spanning, TriLayout, WritePairs,
    GATHER_STAGE,
};
use crate::error::Error;
use crate::prims::{sort_bits, Scanner, Sorter};
use crate::scene::Scene;
use crate::vk::{Buffer, Context, HostStats, MemoryKind, PassTime, PassTimer, Recorder};
use anyhow::{anyhow, bail, Result};
use serde::Serialize;
use std::time::Instant;

/// The build's stages in order: the names of its timed passes, defined once.
pub const STAGE_NAMES: [&str; 6] = [
    "bounds",
    "count",
    "scan",
    "write pairs",
    "sort",
    "cell ranges",
];

#[derive(Clone, Debug)]
pub struct BuildOptions {
    /// The paper's k: target cells per triangle.
    pub density: f32,
    /// Cap on the total cell count; the device's binding limit lowers it further.
    pub max_cells: u32,
    /// Workgroup size of every build stage.
    pub workgroup: u32,
    /// Where traversal reads the triangles; other than `Indexed`, the build ends with the gather
    /// pass that copies them (`stages::Gather`). Default: `GRIDRAY_GATHER`'s, else indexed.
    pub triangles: TriLayout,
    /// How the build's GPU time is taken: per stage, or per whole submission.
    pub timing: BuildTiming,
    /// Two-level and irregular grids: the top skip runs in one dispatch for top grids of up to
    /// this many cells (None: the device's default, `stages::TopSkip::record`). This changes the
    /// build's speed, never its result (tests use both).
    pub top_skip_fused_up_to: Option<u32>,
    /// Two-level and irregular grids: lanes per top cell in the leaf resolution (a power of two up
    /// to the subgroup size; None: the device's default, `stages::LeafRes::lanes`). This changes
    /// the build's speed, never its result (tests use several).
    pub leaf_res_lanes: Option<u32>,
    /// Timed whole: which short stages run beside the next one (None: `GRIDRAY_BESIDE`'s, else
    /// all of them). Timed per stage every stage runs alone whatever this says. This changes the
    /// build's speed, never its result (tests use each).
    pub beside: Option<BesideStages>,
}

/// How a build's GPU time is taken.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum BuildTiming {
    /// A timestamp pair around every stage; the build's time is their sum.
    #[default]
    Stages,
    /// A timestamp pair around each whole submission and none between its stages, as a driver's
    /// build of one command is timed: the build's time is the submissions' sum, with no stage
    /// figures.
    Whole,
}

/// The short stages whose output the next stage does not need, which a build timed whole runs
/// beside that stage (`Recorder::beside`), as it would untimed: each saves its barrier's wait,
/// but takes multiprocessors the next stage could use (docs/results.md §43-44).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BesideStages {
    /// The two-level grid's scan of each top cell's first leaf cell, beside the leaf count.
    pub leaf_cell_scan: bool,
    /// The two-level grid's top skip, beside the irregular grid's expansion.
    pub top_skip: bool,
    /// The irregular grid's compaction of the references, beside its expansion, where their count
    /// is known before it (a rebuild, or a build without sub-grids).
    pub refs_compact: bool,
}

impl BesideStages {
    pub const ALL: BesideStages = BesideStages {
        leaf_cell_scan: true,
        top_skip: true,
        refs_compact: true,
    };
    pub const NONE: BesideStages = BesideStages {
        leaf_cell_scan: false,
        top_skip: false,
        refs_compact: false,
    };

    /// `GRIDRAY_BESIDE`, for measurements: `0` none, `1` or unset all, else a comma list of
    /// `scan`, `skip` and `compact`, those alone (other words are ignored).
    pub fn from_env() -> BesideStages {
        match std::env::var("GRIDRAY_BESIDE").as_deref() {
            Err(_) | Ok("1") => BesideStages::ALL,
            Ok("0") => BesideStages::NONE,
            Ok(list) => {
                let has = |name: &str| list.split(',').any(|w| w.trim() == name);
                BesideStages {
                    leaf_cell_scan: has("scan"),
                    top_skip: has("skip"),
                    refs_compact: has("compact"),
                }
            }
        }
    }
}

impl BuildOptions {
    /// The stages that run beside the next one: none timed per stage, so that each stage's
    /// timestamps time it and nothing else; timed whole, `beside`'s.
    pub fn beside_stages(&self) -> BesideStages {
        match self.timing {
            BuildTiming::Stages => BesideStages::NONE,
            BuildTiming::Whole => self.beside.unwrap_or_else(BesideStages::from_env),
        }
    }
}

impl BuildTiming {
    /// The timer of a build of at most `passes` passes.
    pub(crate) fn timer(self, ctx: &Context, passes: u32) -> Result<PassTimer> {
        match self {
            BuildTiming::Stages => ctx.pass_timer(passes),
            BuildTiming::Whole => ctx.submission_timer(passes),
        }
    }
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            density: 5.0,
            max_cells: super::DEFAULT_MAX_CELLS,
            workgroup: 256,
            triangles: TriLayout::or_env(TriLayout::Indexed),
            timing: BuildTiming::Stages,
            top_skip_fused_up_to: None,
            leaf_res_lanes: None,
            beside: None,
        }
    }
}

/// The scene as the GPU sees it.
pub struct GpuScene {
    pub verts: Buffer,
    pub indices: Buffer,
    pub triangles: u32,
    pub vertices: u32,
}

impl GpuScene {
    /// The scene's vertices and indices in device memory. They are read through their device
    /// addresses, so their size is bounded by device memory only, not by a storage binding.
    pub fn upload(ctx: &Context, scene: &Scene) -> Result<GpuScene> {
        Ok(GpuScene {
            verts: ctx.upload("vertices", bytemuck::cast_slice(&scene.positions))?,
            indices: ctx.upload("indices", bytemuck::cast_slice(&scene.indices))?,
            triangles: scene.indices.len() as u32,
            vertices: scene.positions.len() as u32,
        })
    }
}

/// The structure traversal reads.
pub struct GpuGrid {
    pub params: GridParams,
    pub params_buf: Buffer,
    pub cells: Buffer,
    pub refs: Buffer,
    /// The copies of the triangles traversal reads (see `stages::Gather`), unless it reads the
    /// scene's indices and vertices.
    pub tris: Option<GatheredTris>,
}

impl GpuGrid {
    pub fn memory_bytes(&self) -> u64 {
        self.params_buf.size + self.cells.size + self.refs.size + tris_bytes(&self.tris)
    }

    /// This grid's exact sizes, for a rebuild of the same scene (`BuildKernels::rebuild`).
    pub fn sizes(&self) -> UniformSizes {
        UniformSizes::of(&self.params)
    }

    /// Copies the structure back (for tests and statistics): its cells and references, without
    /// the unused tail a rebuild's buffers can have.
    pub fn download(&self, ctx: &Context) -> Result<Grid> {
        let cells: Vec<u32> = ctx.read_pod(&self.cells)?;
        let mut refs: Vec<u32> = ctx.read_pod(&self.refs)?;
        refs.truncate(self.params.total_refs() as usize);
        Ok(Grid {
            params: self.params,
            cells: cells
                .chunks_exact(2)
                .take(self.params.cells() as usize)
                .map(|c| [c[0], c[1]])
                .collect(),
            refs,
            spanning: Vec::new(),
        })
    }
}

/// The buffer sizes of a uniform grid (or a two-level grid's top level): its cells and its
/// references. A rebuild given them records every stage in one submission.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UniformSizes {
    pub cells: u32,
    pub refs: u32,
}

impl UniformSizes {
    /// The sizes of a build whose parameter block is `p`.
    pub fn of(p: &GridParams) -> UniformSizes {
        UniformSizes {
            cells: p.cells().min(u32::MAX as u64) as u32,
            refs: p.total_refs().min(u32::MAX as u64) as u32,
        }
    }

    /// Whether buffers of these sizes hold the build whose parameter block is `p`.
    pub fn holds(&self, p: &GridParams) -> bool {
        p.cells() <= self.cells as u64 && p.total_refs() <= self.refs as u64
    }

    /// Sizes a one-submission build can use (an empty earlier build cannot size one).
    pub(crate) fn usable(&self) -> bool {
        self.cells > 0 && self.refs > 0
    }
}

/// The exact sizes of the build whose parameter block is `p`, or why they do not fit 32-bit
/// indices.
fn exact_sizes(p: &GridParams) -> Result<UniformSizes> {
    let total = p.total_refs();
    // The pairs and the sort's histogram are reached through device addresses (no binding
    // limit); references are 32-bit indices.
    if total > u32::MAX as u64 {
        return Err(Error::OverBindingLimit {
            what: format!("the grid's {total} cell/triangle references (32-bit indices)"),
            needed: total * 4,
            limit: u32::MAX as u64 * 4,
            advice: "; lower --density".into(),
        }
        .into());
    }
    Ok(UniformSizes::of(p))
}

/// One attempt of a build: the structure, its stage times and its peak scratch bytes; None where
/// it was recorded at given sizes that turned out too small.
pub(crate) type Attempt<T> = Option<(T, Vec<PassTime>, u64)>;

/// Runs `attempt` at `sizes`, and where those did not hold the build, again at exact sizes (None);
/// the timings' host time and submissions then cover both attempts.
pub(crate) fn sized_or_exact<T, S>(
    ctx: &Context,
    sizes: Option<S>,
    mut attempt: impl FnMut(Option<S>) -> Result<Attempt<T>>,
) -> Result<(T, BuildTimings)> {
    let start = BuildStart::now(ctx);
    let (built, stages, scratch_bytes) = match attempt(sizes)? {
        Some(b) => b,
        None => {
            attempt(None)?.ok_or_else(|| anyhow!("an exact-size build did not fit its sizes"))?
        }
    };
    Ok((built, BuildTimings::new(stages, start, scratch_bytes, ctx)))
}

/// Ends `rec` with a copy of the `T` at byte `at` of `src` into `readback`, submits, waits, and
/// returns it.
pub(crate) fn submit_and_read<T: bytemuck::Pod>(
    rec: Recorder<'_>,
    src: &Buffer,
    at: u64,
    readback: &Buffer,
) -> Result<T> {
    submit_and_read_parts(rec, &[(src, at, size_of::<T>() as u64)], readback)
}

/// Ends `rec` with copies of the parts `(src, at, bytes)` laid end to end into `readback`,
/// submits, waits, and returns them as one `T` of their total size.
pub(crate) fn submit_and_read_parts<T: bytemuck::Pod>(
    rec: Recorder<'_>,
    parts: &[(&Buffer, u64, u64)],
    readback: &Buffer,
) -> Result<T> {
    debug_assert_eq!(
        parts.iter().map(|p| p.2).sum::<u64>(),
        size_of::<T>() as u64
    );
    let words = submit_and_read_words(rec, parts, readback)?;
    Ok(bytemuck::pod_read_unaligned(bytemuck::cast_slice(&words)))
}

/// As `submit_and_read_parts`, for parts of any total size (whole words): their words in order.
pub(crate) fn submit_and_read_words(
    mut rec: Recorder<'_>,
    parts: &[(&Buffer, u64, u64)],
    readback: &Buffer,
) -> Result<Vec<u32>> {
    let mut to = 0;
    for &(src, at, bytes) in parts {
        rec.copy(src, readback, at, to, bytes);
        to += bytes;
    }
    anyhow::ensure!(
        to <= readback.size && to.is_multiple_of(4),
        "{to} bytes read back into '{}' of {}",
        readback.name,
        readback.size
    );
    rec.host_barrier(&[readback]);
    rec.submit_and_wait()?;
    Ok(bytemuck::pod_collect_to_vec(
        &readback.mapped()?[..to as usize],
    ))
}

/// The first `n` triangle ids of a structure's spanning list (`GridParams::spanning`), if it has
/// one.
pub(crate) fn read_spanning(ctx: &Context, list: &Option<Buffer>, n: u32) -> Result<Vec<u32>> {
    let mut ids: Vec<u32> = match list {
        Some(b) => ctx.read_pod(b)?,
        None => Vec::new(),
    };
    ids.truncate(n as usize);
    Ok(ids)
}

/// Bytes of a structure's gathered triangles, if it has them.
pub(crate) fn tris_bytes(tris: &Option<GatheredTris>) -> u64 {
    tris.as_ref().map_or(0, |t| t.buf.size)
}

/// A uniform grid recorded by `record_uniform`: its parameters, its cell ranges and sorted pairs,
/// and the recorder that ends its build, not yet submitted.
pub(crate) struct TopLevel<'c> {
    /// Read back between the submissions; None in a one-submission rebuild (the parameter block
    /// is read after the build).
    pub params: Option<GridParams>,
    /// The sizes the buffers have.
    pub cap: UniformSizes,
    pub params_buf: Buffer,
    pub cells: Buffer,
    pub pairs: Pairs,
    /// Whether the sorted pairs are in `pairs.keys`/`vals` (else in the `alt_` pair).
    pub primary: bool,
    pub recorder: Recorder<'c>,
    pub scratch_bytes: u64,
    /// The spanning triangles' list (its length in `GridParams::span`), where asked for.
    pub spanning: Option<Buffer>,
}

#[derive(Clone, Debug, Serialize)]
pub struct BuildTimings {
    /// GPU milliseconds of each stage, in STAGE_NAMES order.
    pub stages: Vec<PassTime>,
    /// Sum of the stages (GPU time; excludes the host round trip between submissions).
    pub gpu_total_ms: f64,
    /// Host wall time of the whole build, allocation and the mid-build readbacks included.
    pub host_ms: f64,
    /// Of `host_ms`: creating buffers, and waiting on the build's submissions (GPU time included).
    pub host: HostStats,
    /// Peak bytes of temporary buffers during the build.
    pub scratch_bytes: u64,
}

/// When a build started, on the host clock and in the context's host counters.
pub(crate) struct BuildStart {
    at: Instant,
    stats: HostStats,
}

impl BuildStart {
    pub fn now(ctx: &Context) -> BuildStart {
        BuildStart {
            at: Instant::now(),
            stats: ctx.host_stats(),
        }
    }
}

impl BuildTimings {
    pub(crate) fn new(
        stages: Vec<PassTime>,
        start: BuildStart,
        scratch_bytes: u64,
        ctx: &Context,
    ) -> Self {
        BuildTimings {
            gpu_total_ms: stages.iter().map(|s| s.ms).sum(),
            stages,
            host_ms: start.at.elapsed().as_secs_f64() * 1e3,
            host: ctx.host_stats().since(start.stats),
            scratch_bytes,
        }
    }
}

/// Every build pipeline, created once per device and workgroup size.
pub struct BuildKernels {
    bounds: Bounds,
    count: Count,
    spanning: Spanning,
    write: WritePairs,
    pub(crate) gather: Gather,
    pub(crate) ranges: CellRanges,
    pub compact_pairs: super::stages::CompactPairs,
    pub(crate) leaf: super::two_level::LeafKernels,
    pub(crate) irregular: super::irregular::IrregularKernels,
    pub scanner: Scanner,
    pub sorter: Sorter,
    pub workgroup: u32,
}

impl BuildKernels {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<BuildKernels> {
        Self::with_pair_layout(ctx, workgroup, super::stages::PairLayout::for_device(ctx))
    }

    /// `new` with the pairs passes' layout given, for tests of each (the device's default:
    /// `PairLayout::for_device`).
    pub fn with_pair_layout(
        ctx: &Context,
        workgroup: u32,
        pairs: super::stages::PairLayout,
    ) -> Result<BuildKernels> {
        let wg = workgroup;
        Ok(BuildKernels {
            bounds: Bounds::new(ctx, wg)?,
            count: Count::new(ctx, wg)?,
            spanning: Spanning::new(ctx)?,
            write: WritePairs::new(ctx, wg)?,
            gather: Gather::new(ctx, wg)?,
            ranges: CellRanges::new(ctx, wg)?,
            compact_pairs: super::stages::CompactPairs::new(ctx, wg, pairs.compact_from)?,
            leaf: super::two_level::LeafKernels::new(ctx, wg, pairs)?,
            irregular: super::irregular::IrregularKernels::new(ctx, wg, pairs)?,
            scanner: Scanner::new(ctx, wg)?,
            sorter: Sorter::new(ctx, wg)?,
            workgroup: wg,
        })
    }

    /// Builds the uniform grid at exact sizes: the host reads the reference total between two
    /// submissions.
    pub fn build(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &BuildOptions,
    ) -> Result<(GpuGrid, BuildTimings)> {
        self.build_sized(ctx, scene, opts, None)
    }

    /// Builds again at the sizes of an earlier build of the same scene and options
    /// (`GpuGrid::sizes`): one submission, no mid-build readback. Where this build needs more
    /// than `sizes` (the scene changed), it is built again at its exact sizes; the host time and
    /// submission count then include the first attempt.
    pub fn rebuild(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &BuildOptions,
        sizes: UniformSizes,
    ) -> Result<(GpuGrid, BuildTimings)> {
        self.build_sized(ctx, scene, opts, Some(sizes))
    }

    fn build_sized(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &BuildOptions,
        sizes: Option<UniformSizes>,
    ) -> Result<(GpuGrid, BuildTimings)> {
        sized_or_exact(ctx, sizes.filter(UniformSizes::usable), |s| {
            self.try_build(ctx, scene, opts, s)
        })
    }

    /// One attempt of the build; None where `sizes` were given and this build needs more.
    fn try_build(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &BuildOptions,
        sizes: Option<UniformSizes>,
    ) -> Result<Attempt<GpuGrid>> {
        let mut passes = opts.timing.timer(ctx, STAGE_NAMES.len() as u32 + 1)?;
        let top =
            self.record_uniform(ctx, scene, opts, &mut passes, &STAGE_NAMES, 0, sizes, None)?;
        let TopLevel {
            params,
            cap,
            params_buf,
            cells,
            pairs,
            primary,
            mut recorder,
            scratch_bytes,
            spanning: _,
        } = top;
        // Keep the sorted triangle ids; everything else of the build is released here.
        let refs = if primary { pairs.vals } else { pairs.alt_vals };
        let tris = self.record_gather(
            ctx,
            &mut recorder,
            &mut passes,
            scene,
            &refs,
            pairs.count,
            opts.triangles,
        )?;
        let params = match params {
            Some(p) => {
                recorder.submit_and_wait()?;
                p
            }
            None => {
                let bytes = size_of::<GridParams>() as u64;
                let readback = ctx.buffer("parameter readback", bytes, MemoryKind::Readback)?;
                let p: GridParams = submit_and_read(recorder, &params_buf, 0, &readback)?;
                if !cap.holds(&p) {
                    return Ok(None);
                }
                p
            }
        };
        let stages = passes.times()?;
        let grid = GpuGrid {
            params,
            params_buf,
            cells,
            refs,
            tris,
        };
        Ok(Some((grid, stages, scratch_bytes)))
    }

    /// Appends the gather pass for `layout` to `rec` (over the `n` references in `refs`, or over
    /// the scene's triangles), and returns its output; nothing for `Indexed`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn record_gather(
        &self,
        ctx: &Context,
        rec: &mut Recorder,
        passes: &mut PassTimer,
        scene: &GpuScene,
        refs: &Buffer,
        n: u32,
        layout: TriLayout,
    ) -> Result<Option<GatheredTris>> {
        let (refs, n) = match layout {
            TriLayout::Indexed => return Ok(None),
            TriLayout::ByTriangle => (None, scene.triangles),
            TriLayout::ByReference => (Some(refs), n),
        };
        let buf = Gather::output(ctx, n as u64)?;
        rec.pass(passes, GATHER_STAGE, |r| {
            self.gather.record(r, scene, refs, n, &buf)
        })?;
        Ok(Some(GatheredTris { buf, layout }))
    }

    /// Records the six stages of a uniform grid under the pass names `names`, with `extra_params`
    /// bytes after the parameter block (for a level built on top of it). Without `sizes` the first
    /// submission runs here and the host reads the exact sizes; with `sizes` (a rebuild) every
    /// stage goes into one recorder at those sizes. The recorder is returned unsubmitted so that a
    /// caller can append to it. With `spanning` (a pass name and the list's capacity, which may be
    /// 0) the spanning pass runs between the count and the scan, under that name.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn record_uniform<'c>(
        &self,
        ctx: &'c Context,
        scene: &GpuScene,
        opts: &BuildOptions,
        passes: &mut PassTimer,
        names: &[&'static str; 6],
        extra_params: u64,
        sizes: Option<UniformSizes>,
        spanning: Option<(&'static str, u32)>,
    ) -> Result<TopLevel<'c>> {
        let [bounds, count, scan, write_pairs, sort, cell_ranges] = *names;
        let limit = ctx.max_binding_bytes();
        let max_cells = opts
            .max_cells
            .min((limit / 8).min(u32::MAX as u64) as u32)
            .max(1);
        if !(opts.density.is_finite() && opts.density > 0.0) {
            bail!("density must be a positive number, got {}", opts.density);
        }
        let params_buf = ctx.buffer(
            "grid parameters",
            size_of::<GridParams>() as u64 + extra_params,
            MemoryKind::Device,
        )?;
        let counts = Count::output(ctx, scene)?;
        let scan_scratch = self.scanner.scratch(ctx, scene.triangles)?;
        let partials = self.bounds.partials(ctx, scene)?;
        let list = match spanning {
            Some((_, capacity)) => Some(Spanning::output(ctx, capacity)?),
            None => None,
        };
        let mut initial = initial_params();
        initial.span[0] = spanning.map_or(0, |(_, capacity)| capacity);

        // Bounds and resolution, count, (the spanning pass,) prefix sum.
        let mut rec = ctx.recorder()?;
        // The initial parameters and zeros past them, in one update.
        let mut words = bytemuck::bytes_of(&initial).to_vec();
        words.resize(params_buf.size as usize, 0);
        rec.update(&params_buf, 0, &words);
        rec.barrier(&[&params_buf]);
        rec.pass(passes, bounds, |r| {
            self.bounds
                .record(r, scene, &params_buf, &partials, opts.density, max_cells)
        })?;
        rec.pass(passes, count, |r| {
            self.count
                .record(r, scene, &params_buf, &counts, list.as_ref())
        })?;
        if let (Some((name, capacity)), Some(list)) = (spanning, &list) {
            rec.pass(passes, name, |r| {
                // A list of no room: the count stage listed none, so the pass would keep none
                // (span.z, 0 in the initial parameters) and change nothing. Its dispatch and
                // barrier cost 3.4 us of the teapot's build on the H200.
                if capacity == 0 {
                    return Ok(());
                }
                self.spanning.record(r, &params_buf, &counts, list)
            })?;
        }
        rec.pass(passes, scan, |r| {
            self.scanner
                .record(r, &counts, scene.triangles, &scan_scratch)
        })?;
        let (params, cap, sort_bits_needed) = match sizes {
            Some(cap) => {
                rec.keep(scan_scratch);
                rec.keep(partials);
                // Slots past this build's totals hold the key ~0, which must sort after every
                // cell: one key value more than the cells.
                (None, cap, sort_bits(cap.cells as u64 + 1))
            }
            None => {
                let readback =
                    ctx.buffer("parameter readback", params_buf.size, MemoryKind::Readback)?;
                let params: GridParams = submit_and_read(rec, &params_buf, 0, &readback)?;
                rec = ctx.recorder()?;
                drop(scan_scratch);
                drop(partials);
                let cap = exact_sizes(&params)?;
                (Some(params), cap, sort_bits(params.cells()))
            }
        };
        let n = cap.refs;
        let pairs = WritePairs::output(ctx, n)?;
        let cells = CellRanges::output(ctx, cap.cells as u64)?;
        let sort_scratch = self.sorter.scratch(ctx, &self.scanner, n)?;
        let scratch_bytes = counts.size + pairs.bytes() + sort_scratch.bytes();

        // Write pairs, sort, cell ranges. The sort's state and the cell ranges are filled beside
        // the write pairs pass, which uses neither.
        rec.pass(passes, write_pairs, |r| {
            self.sorter.clear_early(r, &sort_scratch);
            r.fill_early(&cells, 0);
            self.write
                .record(r, scene, &params_buf, &counts, &pairs, cap.cells)
        })?;
        let primary = rec.pass(passes, sort, |r| {
            pairs.record_sort(r, self, &sort_scratch, sort_bits_needed)
        })?;
        let sorted_keys = pairs.sorted(primary).0;
        rec.pass(passes, cell_ranges, |r| {
            self.ranges
                .record(r, sorted_keys, n, &cells, cap.cells, None)
        })?;
        rec.keep(counts);
        rec.keep(sort_scratch);
        Ok(TopLevel {
            params,
            cap,
            params_buf,
            cells,
            pairs,
            primary,
            recorder: rec,
            scratch_bytes,
            spanning: list,
        })
    }
}
