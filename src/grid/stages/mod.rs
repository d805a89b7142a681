//! The grid builds' stages of their own (scan and sort are the generic primitives in `prims`), one
//! file each: a `#[repr(C)]` push-constant struct matching its shader in `glsl/grid/`, its kernel,
//! the buffers it produces sized exactly, and a `record` call. The `leaf_*` stages build the second
//! level of the two-level grid; `cells_init`, `merge`, `expand` and `compact_refs` build the
//! irregular grid from it.

mod bounds;
mod cell_ranges;
mod cells_init;
mod compact_pairs;
mod compact_refs;
mod copy_cells;
mod count;
mod expand;
mod gather;
mod leaf_bounds;
mod leaf_choose;
mod leaf_count;
mod leaf_pairs;
mod leaf_res;
mod merge;
mod spanning;
mod sub_pairs;
mod top_skip;
mod write_pairs;

pub use bounds::Bounds;
pub use cell_ranges::{CellRanges, CopyPrefix};
pub use cells_init::{CellsInit, MergeState, MERGE_CELL_BYTES};
pub use compact_pairs::{CompactPairs, Tiles};
pub use compact_refs::CompactRefs;
pub use copy_cells::{CopyCells, COPY_CELLS_STAGE};
pub use count::Count;
pub use expand::{Beside, Expand, Numbering};
pub use gather::{Gather, GatheredTris, TriLayout, GATHERED_BYTES, GATHER_STAGE};
pub use leaf_bounds::{Extents, LeafBounds};
pub use leaf_choose::{Choice, LeafChoose};
pub use leaf_count::{LeafCount, TopRefs};
pub use leaf_pairs::LeafPairs;
pub use leaf_res::LeafRes;
pub use merge::{LiveCounts, Merge, MergeInputs, MergePlan, SubCounts};
pub use spanning::Spanning;
pub use sub_pairs::{SubInputs, SubPairs};
pub use top_skip::TopSkip;
pub use write_pairs::{Pairs, WritePairs};

use crate::vk::{Buffer, Context, DeviceKind, Kernel, KernelDesc, Recorder};

/// Pair slots per invocation of the pairs passes that drop pairs, where their subgroups take runs
/// of slots, from `PAIR_LONG_RUNS_FROM` slots (one below): `PAIR_SPREAD_ROUNDS` and
/// `PAIR_LONG_RUNS_FROM` in glsl/grid/pairs_spread.glsl.
const PAIR_SPREAD_ROUNDS: u32 = 8;
const PAIR_LONG_RUNS_FROM: u32 = 1 << 20;
/// `PAIR_RUNS` and `PAIR_LONG_RUNS_FROM` in glsl/grid/pairs_spread.glsl.
const PAIR_RUNS_ID: u32 = 8;
const PAIR_LONG_RUNS_ID: u32 = 9;

/// How the pairs passes that drop pairs (leaf and sub-grid pairs) lay out their work, and from
/// how many slots their kept pairs are compacted before the sort.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PairLayout {
    /// Each subgroup a run of pair slots (GPUs), else its width of references (`pair_runs`).
    pub runs: bool,
    /// Slots from which the runs are `PAIR_SPREAD_ROUNDS` subgroup widths long instead of one.
    pub long_runs_from: u32,
    /// Slots from which the kept pairs are compacted (`CompactPairs`).
    pub compact_from: u32,
}

impl PairLayout {
    /// The device's defaults, with this process's overrides (`GRIDRAY_PAIR_RUNS`,
    /// `GRIDRAY_PAIR_LONG_RUNS_FROM`, `GRIDRAY_PAIR_COMPACT_FROM`).
    pub fn for_device(ctx: &Context) -> PairLayout {
        PairLayout {
            runs: pair_runs(ctx),
            long_runs_from: env_count("GRIDRAY_PAIR_LONG_RUNS_FROM").unwrap_or(PAIR_LONG_RUNS_FROM),
            compact_from: env_count("GRIDRAY_PAIR_COMPACT_FROM")
                .unwrap_or(compact_pairs::COMPACT_FROM),
        }
    }

    /// A pairs pass's kernel description with this layout's constants.
    fn desc(self, desc: KernelDesc) -> KernelDesc {
        desc.spec(PAIR_RUNS_ID, self.runs as u32)
            .spec(PAIR_LONG_RUNS_ID, self.long_runs_from)
    }

    /// The invocations of such a pass over `slots` pair slots of `refs` references.
    fn invocations(self, slots: u32, refs: u32) -> u32 {
        match self.runs {
            true if slots >= self.long_runs_from => slots.div_ceil(PAIR_SPREAD_ROUNDS),
            true => slots,
            false => refs,
        }
    }
}

/// Whether the pairs passes that drop pairs give each subgroup a run of pair slots (GPUs: every
/// subgroup has the same work however the pairs fall to references) or its width of references
/// (CPU devices, which run every invocation in turn: there the runs' searches and repeated
/// set-ups cost more than the balance gains). `GRIDRAY_PAIR_RUNS=0|1` picks one.
fn pair_runs(ctx: &Context) -> bool {
    gpu_variant(ctx, "GRIDRAY_PAIR_RUNS") != 0
}

/// `WG_REDUCE` in glsl/prims/wg_reduce.glsl.
const REDUCE_SCOPE_ID: u32 = 20;

/// An on/off override from the environment variable `var` (`0` or `1`, for tests and
/// measurements); None where it is unset or holds anything else.
pub(crate) fn env_switch(var: &str) -> Option<bool> {
    match std::env::var(var).as_deref() {
        Ok("0") => Some(false),
        Ok("1") => Some(true),
        _ => None,
    }
}

/// A count from the environment variable `var` (for measurements); None where it is unset or not
/// a number.
fn env_count(var: &str) -> Option<u32> {
    std::env::var(var).ok().and_then(|v| v.parse().ok())
}

/// A build variant chosen per device kind: 1 on GPUs, 0 on CPU devices, unless the environment
/// variable `var` is `0` or `1` (see `env_switch`).
pub(crate) fn gpu_variant(ctx: &Context, var: &str) -> u32 {
    env_switch(var).unwrap_or(ctx.info.kind != DeviceKind::Cpu) as u32
}

/// Where the stages that fold counts into one counter reduce before their atomic: 1, the
/// workgroup, on GPUs (one atomic per workgroup: atomics on one address queue behind each other),
/// 0, the subgroup, on CPU devices (whose barriers cost more than the atomics they save).
/// `GRIDRAY_WG_REDUCE=0|1` picks one, for tests and measurements.
pub(crate) fn reduce_scope(ctx: &Context) -> u32 {
    gpu_variant(ctx, "GRIDRAY_WG_REDUCE")
}

/// The shape most stages share: a one-dimensional kernel with one bound buffer (or none, where
/// the push constants hold every address) and push constants of type `P`, launched with one
/// invocation per item (a triangle, a reference, a pair, a cell).
pub(crate) struct ItemKernel {
    kernel: Kernel,
}

impl ItemKernel {
    pub fn new<P>(
        ctx: &Context,
        name: &'static str,
        spirv: &'static [u8],
        workgroup: u32,
    ) -> anyhow::Result<Self> {
        Self::with_bindings::<P>(ctx, name, spirv, 1, workgroup)
    }

    /// A kernel without bound buffers (see `dispatch_unbound`).
    pub fn unbound<P>(
        ctx: &Context,
        name: &'static str,
        spirv: &'static [u8],
        workgroup: u32,
    ) -> anyhow::Result<Self> {
        Self::with_bindings::<P>(ctx, name, spirv, 0, workgroup)
    }

    fn with_bindings<P>(
        ctx: &Context,
        name: &'static str,
        spirv: &'static [u8],
        bindings: u32,
        workgroup: u32,
    ) -> anyhow::Result<Self> {
        let push = size_of::<P>() as u32;
        Self::with(
            ctx,
            KernelDesc::new(name, spirv, bindings, push).local(workgroup, 1),
        )
    }

    pub fn with(ctx: &Context, desc: KernelDesc) -> anyhow::Result<Self> {
        Ok(ItemKernel {
            kernel: ctx.kernel(&desc.spec(REDUCE_SCOPE_ID, reduce_scope(ctx)))?,
        })
    }

    /// Whether the pipeline requires full subgroups (`Kernel::full_subgroups`).
    pub fn full_subgroups(&self) -> bool {
        self.kernel.full_subgroups
    }

    /// Records `items` invocations with `bound` at binding 0.
    pub fn dispatch<P: bytemuck::Pod>(
        &self,
        rec: &mut Recorder,
        bound: &Buffer,
        push: &P,
        items: u32,
    ) -> anyhow::Result<()> {
        self.launch(rec, &[bound], push, items)
    }

    /// Records `items` invocations of a kernel made by `unbound`.
    pub fn dispatch_unbound<P: bytemuck::Pod>(
        &self,
        rec: &mut Recorder,
        push: &P,
        items: u32,
    ) -> anyhow::Result<()> {
        self.launch(rec, &[], push, items)
    }

    /// Records invocations of the kernel in as many workgroups as the `VkDispatchIndirectCommand`
    /// at byte `offset` of `args` names (written by earlier device work), with `bound` at
    /// binding 0.
    pub fn dispatch_indirect<P: bytemuck::Pod>(
        &self,
        rec: &mut Recorder,
        bound: &Buffer,
        push: &P,
        args: &Buffer,
        offset: u64,
    ) -> anyhow::Result<()> {
        rec.dispatch_indirect(
            &self.kernel,
            &[bound],
            bytemuck::bytes_of(push),
            args,
            offset,
        )
    }

    fn launch<P: bytemuck::Pod>(
        &self,
        rec: &mut Recorder,
        bound: &[&Buffer],
        push: &P,
        items: u32,
    ) -> anyhow::Result<()> {
        rec.dispatch_linear(
            &self.kernel,
            bound,
            bytemuck::bytes_of(push),
            items.div_ceil(self.kernel.local[0]),
        )
    }
}
