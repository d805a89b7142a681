//! Irregular stage 2: the merge rounds (glsl/grid/merge.comp, glsl/grid/merge_blocks.comp),
//! then the owners finished, the live cells counted and their sub-grids chosen
//! (glsl/grid/merge_owners.comp).

use super::cells_init::MergeState;
use super::ItemKernel;
use crate::grid::irregular::IrregularOptions;
use crate::shaders;
use crate::vk::{Buffer, Context, DeviceKind, KernelDesc, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/merge.comp (104 bytes, within the 128 every device takes).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    cells0: [u32; 2],
    cells1: [u32; 2],
    refs0: [u32; 2],
    arena0: [u32; 2],
    arena1: [u32; 2],
    links: [u32; 2],
    next_links: [u32; 2],
    counter: [u32; 2],
    lists: [u32; 2],
    slots: u32,
    axis: u32,
    mode: u32,
    merge_cap: u32,
    /// The rounds run: they place the state words, and bound each chain of links.
    rounds: u32,
    /// A round: its index, which places its arena fill and state words.
    round: u32,
    arena_cap: [u32; 2],
}

impl Push {
    fn new(state: &MergeState, links: usize, mode: u32) -> Self {
        Push {
            cells0: state.cells[0].shader_address(),
            cells1: state.cells[1].shader_address(),
            arena0: state.arenas[0].shader_address(),
            arena1: state.arenas[1].shader_address(),
            links: state.links[links].shader_address(),
            next_links: state.links[1 - links].shader_address(),
            counter: state.counter.shader_address(),
            lists: state.lists.as_ref().map_or([0, 0], |b| b.shader_address()),
            slots: state.slots,
            mode,
            rounds: state.rounds,
            arena_cap: state.arena_words(),
            ..Zeroable::zeroed()
        }
    }
}

/// Matches `Push` in glsl/grid/merge_blocks.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct BlockPush {
    axes: [u32; 4],
    cells0: [u32; 2],
    links0: [u32; 2],
    links1: [u32; 2],
    refs0: [u32; 2],
    counter: [u32; 2],
    rounds: u32,
    tops: u32,
    merge_cap: u32,
    blocks_word: u32,
    budget: u32,
    lower: u32,
    counts_left: u32,
}

/// How a build's merge runs: the blocks that fit `budget` shared words (0: none) merged in
/// shared memory first, one workgroup per top cell (of `tops`), then the rounds over the grid
/// for the others, unless `grid_rounds` is false (an earlier build of the same scene left them
/// no block; the build then checks that this one did not either: `MergeState::blocks_word`).
#[derive(Clone, Copy, Debug)]
pub struct MergePlan {
    pub budget: u32,
    pub tops: u32,
    pub grid_rounds: bool,
    /// `IrregularOptions::merge_cap`.
    pub merge_cap: u32,
}

/// What the block pass and the rounds over the grid work on: the grid's parameters, the merge
/// state, the two-level grid's references, the rounds `(axis, level)` and the plan.
#[derive(Clone, Copy)]
pub struct MergeInputs<'a> {
    pub params: &'a Buffer,
    pub state: &'a MergeState,
    pub refs0: &'a Buffer,
    pub rounds: &'a [(u32, u32)],
    pub plan: MergePlan,
}

/// Per slot after the rounds: 1 for a live cell, and its listed reference count (0 for a cell
/// with a sub-grid).
pub struct LiveCounts {
    pub live: Buffer,
    pub counts: Buffer,
}

/// Per slot: the sub-cells of its cell's sub-grid and that cell's references (0 without one);
/// scanned in place, each sub-grid's first sub-cell and first reference among all sub-grids'.
pub struct SubCounts {
    pub cells: Buffer,
    pub refs: Buffer,
}

impl SubCounts {
    pub fn new(ctx: &Context, slots: u32) -> Result<Self> {
        Ok(SubCounts {
            cells: ctx.buffer("sub-grid cells", slots as u64 * 4, MemoryKind::Device)?,
            refs: ctx.buffer("sub-grid references", slots as u64 * 4, MemoryKind::Device)?,
        })
    }
}

/// Matches `Push` in glsl/grid/merge_owners.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct OwnersPush {
    cells0: [u32; 2],
    cells1: [u32; 2],
    links: [u32; 2],
    owner: [u32; 2],
    counter: [u32; 2],
    live: [u32; 2],
    counts: [u32; 2],
    sub_cells: [u32; 2],
    sub_refs: [u32; 2],
    slots: u32,
    rounds: u32,
    sub_min: u32,
    sub_density: f32,
}

pub struct Merge {
    kernel: ItemKernel,
    /// A top cell's block per workgroup (glsl/grid/merge_blocks.comp), one kernel per size class
    /// (ascending), each taking the blocks larger than the class before it.
    blocks: Vec<BlockClass>,
    /// The largest class's shared words.
    pub block_words: u32,
    /// The same kernel with the work lists' code (`WORK_LISTS`), for the rounds that list or
    /// run on a list.
    listing: ItemKernel,
    owners: ItemKernel,
}

/// `AXIS_COPIES`, `MAX_GROUPS_X` and `WORK_LISTS` in glsl/grid/merge.comp.
const AXIS_COPIES_ID: u32 = 21;
const MAX_GROUPS_X_ID: u32 = 22;
const WORK_LISTS_ID: u32 = 23;

/// `mode` in glsl/grid/merge.comp, a round's flags: it lists the next round's slots
/// (`LISTS_NEXT`), it runs over the list of the round before (`ON_LIST`).
const LISTS_NEXT: u32 = 2;
const ON_LIST: u32 = 4;

/// The first round that runs over a work list, of `rounds` (each `(axis, level)`): the first one
/// after every axis has had a round, so that a cell stuck along every axis drops out. Earlier
/// rounds would list almost every slot, for nothing but the list's atomics.
pub fn first_listed_round(rounds: &[(u32, u32)]) -> usize {
    rounds.iter().take_while(|r| r.1 == 0).count().max(1)
}

/// Whether a round runs one of three copies of its body, each with the axis a constant (1), or
/// one body reading the axis from the push constants (0). On GPUs the copies keep the boxes out of
/// local memory (the H100's rounds ran 8-16% faster); on CPU devices, where indexing costs
/// nothing, the one body is faster (lavapipe's rounds took 70% longer with the copies).
/// `GRIDRAY_MERGE_AXIS_COPIES=0|1` picks one, for tests and measurements.
fn axis_copies(ctx: &Context) -> u32 {
    super::gpu_variant(ctx, "GRIDRAY_MERGE_AXIS_COPIES")
}

/// One size class of the block merge: its kernel, the shared words it holds for a block, and its
/// invocations per block.
struct BlockClass {
    kernel: ItemKernel,
    words: u32,
    workgroup: u32,
}

/// `BLOCK_WORDS` in glsl/grid/merge_blocks.comp.
const BLOCK_WORDS_ID: u32 = 2;
/// The block merge's size classes, (shared words, invocations): a block of n leaf cells and r
/// references takes 7 n + 2 r words, and goes to the smallest class that holds it. A kernel's
/// shared memory is fixed at its size, and its resident workgroups per multiprocessor follow
/// from it, so small blocks (most of them) get a small class; the largest blocks, whose rounds
/// are each block's longest, get the most invocations. The last class takes all the device's
/// shared memory (`u32::MAX`). `GRIDRAY_MERGE_BLOCK_CLASSES=words:invocations,...` sets them, for
/// measurements.
const BLOCK_CLASSES: [(u32, u32); 3] = [(1024, 32), (4096, 128), (u32::MAX, 1024)];

/// The size classes from `GRIDRAY_MERGE_BLOCK_CLASSES`, else `BLOCK_CLASSES`: ascending, each
/// within the device's `room` words and `invocations`, the last one's words cut to `room`.
fn block_classes(room: u32, invocations: u32) -> Vec<(u32, u32)> {
    let parsed: Option<Vec<(u32, u32)>> = std::env::var("GRIDRAY_MERGE_BLOCK_CLASSES")
        .ok()
        .and_then(|v| {
            v.split(',')
                .map(|c| {
                    let (w, g) = c.split_once(':')?;
                    Some((w.trim().parse().ok()?, g.trim().parse().ok()?))
                })
                .collect()
        });
    let mut out: Vec<(u32, u32)> = Vec::new();
    for (w, g) in parsed.unwrap_or_else(|| BLOCK_CLASSES.to_vec()) {
        let (w, g) = (w.min(room), g.clamp(1, invocations.max(1)));
        if w >= 16 && out.last().is_none_or(|l| w > l.0) {
            out.push((w, g));
        }
    }
    out
}

impl Merge {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        // Shared memory beside the kernel's own words.
        let room = (ctx.info.max_shared_memory / 4).saturating_sub(16);
        let invocations = ctx
            .info
            .max_workgroup_invocations
            .min(ctx.info.max_workgroup_size[0]);
        let blocks = block_classes(room, invocations)
            .into_iter()
            .map(|(words, workgroup)| {
                let desc = KernelDesc::new(
                    "merge blocks",
                    shaders::MERGE_BLOCKS,
                    1,
                    size_of::<BlockPush>() as u32,
                )
                .local(workgroup, 1)
                .spec(BLOCK_WORDS_ID, words);
                Ok(BlockClass {
                    kernel: ItemKernel::with(ctx, desc)?,
                    words,
                    workgroup,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let block_words = blocks.last().map_or(0, |c| c.words);
        let kernel = |lists: u32| {
            let desc = KernelDesc::new("merge", shaders::MERGE, 1, size_of::<Push>() as u32)
                .local(workgroup, 1)
                .spec(AXIS_COPIES_ID, axis_copies(ctx))
                .spec(MAX_GROUPS_X_ID, ctx.info.max_workgroup_count[0].max(1))
                .spec(WORK_LISTS_ID, lists);
            ItemKernel::with(ctx, desc)
        };
        Ok(Merge {
            kernel: kernel(0)?,
            listing: kernel(1)?,
            owners: ItemKernel::new::<OwnersPush>(
                ctx,
                "merge_owners",
                shaders::MERGE_OWNERS,
                workgroup,
            )?,
            blocks,
            block_words,
        })
    }

    /// The shared words a build's block merge takes: `asked`, never more than this kernel has.
    /// None: the device's default, all it has on GPUs and none on CPU devices, where each block's
    /// barriers cost more than the rounds over the grid (lavapipe: the bunny's merge 108 -> 228
    /// ms); `GRIDRAY_MERGE_BLOCKS=0|1` picks, for measurements.
    pub fn block_budget(&self, ctx: &Context, asked: Option<u32>) -> u32 {
        let on = super::gpu_variant(ctx, "GRIDRAY_MERGE_BLOCKS") != 0;
        asked
            .unwrap_or(if on { self.block_words } else { 0 })
            .min(self.block_words)
    }

    /// Whether rounds of `rounds` over `slots` leaf cells run over work lists (`MergeState::new`
    /// then makes room for them) rather than over every slot: by the late rounds almost every
    /// cell is stuck along every axis, and a round over every slot spends its time copying their
    /// links. Only where some round comes after the first listed one, and then as
    /// `IrregularOptions::merge_lists_from` says by the leaf cells (by default
    /// `rules::MERGE_LISTS_FROM` on GPUs, always on CPU devices), unless
    /// `GRIDRAY_MERGE_WORK_LISTS=0|1` picks, for measurements. The structure is the same either
    /// way.
    pub fn work_lists(ctx: &Context, rounds: &[(u32, u32)], slots: u32, from: Option<u32>) -> bool {
        let from = from.unwrap_or(match ctx.info.kind {
            DeviceKind::Cpu => 0,
            _ => crate::grid::irregular::rules::MERGE_LISTS_FROM,
        });
        rounds.len() > first_listed_round(rounds)
            && super::env_switch("GRIDRAY_MERGE_WORK_LISTS").unwrap_or(slots >= from)
    }

    /// Records one round per `(axis, level)` of `rounds` (as many as `state` was made for), over
    /// the two-level grid's references `refs0`, after `record_blocks` (which clears the counters)
    /// and unless `plan` says the blocks took every cell. Returns which of the two link buffers
    /// holds the last round's links.
    pub fn record_rounds(&self, rec: &mut Recorder, m: &MergeInputs) -> Result<usize> {
        let MergeInputs {
            params,
            state,
            refs0,
            rounds,
            plan,
        } = *m;
        // The counters hold the state words of the rounds `state` was made for.
        anyhow::ensure!(
            rounds.len() == state.rounds as usize,
            "{} merge rounds, but {} planned",
            rounds.len(),
            state.rounds
        );
        if !plan.grid_rounds {
            // Every block merged above, and both link buffers hold its links.
            return Ok(0);
        }
        let mut cur = 0usize;
        // Rounds from `listed` on run over the list the round before wrote, or over every slot
        // where they compact (the listing round sized their dispatch for either).
        let listed = match state.lists {
            Some(_) => first_listed_round(rounds),
            None => rounds.len(),
        };
        for (round, &(axis, _)) in rounds.iter().enumerate() {
            let next_on_list = (listed..rounds.len()).contains(&(round + 1));
            let on_list = round >= listed;
            let mode = (next_on_list as u32 * LISTS_NEXT) | (on_list as u32 * ON_LIST);
            let push = Push {
                refs0: refs0.shader_address(),
                axis,
                merge_cap: plan.merge_cap,
                round: round as u32,
                ..Push::new(state, cur, mode)
            };
            let kernel = match next_on_list || on_list {
                true => &self.listing,
                false => &self.kernel,
            };
            match on_list {
                true => kernel.dispatch_indirect(
                    rec,
                    params,
                    &push,
                    &state.counter,
                    state.dispatch_offset(round),
                )?,
                false => kernel.dispatch(rec, params, &push, state.slots)?,
            }
            let mut written = vec![
                &state.cells[0],
                &state.cells[1],
                &state.links[1 - cur],
                &state.arenas[0],
                &state.arenas[1],
                &state.counter,
            ];
            written.extend(&state.lists);
            // The next round's dispatch reads the counters written here.
            match next_on_list {
                true => rec.barrier_indirect(&written),
                false => rec.barrier(&written),
            }
            cur = 1 - cur;
        }
        Ok(cur)
    }

    /// Clears the counters (the rounds and the owners pass count into them too), then merges
    /// every block that fits `plan.budget` shared words, a workgroup per top cell, and counts the
    /// others (glsl/grid/merge_blocks.comp). Recorded before `record_rounds`.
    pub fn record_blocks(&self, rec: &mut Recorder, m: &MergeInputs) -> Result<()> {
        let (state, rounds, plan) = (m.state, m.rounds, m.plan);
        rec.fill_ready(&state.counter, 0);
        if plan.budget == 0 || rounds.is_empty() {
            return Ok(());
        }
        // Two bits per round's axis.
        anyhow::ensure!(
            rounds.len() <= 64,
            "{} merge rounds, but a block's merge takes at most 64",
            rounds.len()
        );
        let mut axes = [0u32; 4];
        for (r, &(axis, _)) in rounds.iter().enumerate() {
            axes[r / 16] |= axis << (2 * (r % 16));
        }
        let base = BlockPush {
            axes,
            cells0: state.cells[0].shader_address(),
            links0: state.links[0].shader_address(),
            links1: state.links[1].shader_address(),
            refs0: m.refs0.shader_address(),
            counter: state.counter.shader_address(),
            rounds: rounds.len() as u32,
            tops: plan.tops,
            merge_cap: plan.merge_cap,
            blocks_word: state.blocks_word(),
            ..Zeroable::zeroed()
        };
        // The classes up to the budget, each over every top cell (one workgroup each), taking
        // the blocks larger than the class before; the last one counts those it cannot hold.
        // The classes write disjoint blocks, so one barrier follows them all.
        let mut classes = Vec::new();
        let mut lower = 0;
        for c in &self.blocks {
            if lower >= plan.budget {
                break;
            }
            classes.push((c, lower));
            lower = c.words;
        }
        for (i, &(c, lower)) in classes.iter().enumerate() {
            let push = BlockPush {
                budget: plan.budget.min(c.words),
                lower,
                counts_left: (i + 1 == classes.len()) as u32,
                ..base
            };
            let items = plan.tops.checked_mul(c.workgroup).ok_or_else(|| {
                anyhow::anyhow!("{} top cells: too many for one dispatch", plan.tops)
            })?;
            c.kernel.dispatch(rec, m.params, &push, items)?;
        }
        rec.barrier(&[
            &state.cells[0],
            &state.links[0],
            &state.links[1],
            m.refs0,
            &state.counter,
        ]);
        Ok(())
    }

    /// Writes every leaf cell's owner (the end of its chain of links in `state.links[links]`,
    /// the last round's), each slot's live flag and listed reference count, and which live cells
    /// get a sub-grid (`IrregularOptions::sub_min`, `sub_density`) with their sub-cells and
    /// references in `subs`; gathers every live cell into `state.cells[0]`. The counter's words
    /// 0 to 3 (cleared by `record_rounds`) receive the sub-grids' references, the live cells,
    /// their listed references and the sub-cells.
    #[allow(clippy::too_many_arguments)]
    pub fn record_owners(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        state: &MergeState,
        links: usize,
        irr: &IrregularOptions,
        out: &LiveCounts,
        subs: &SubCounts,
    ) -> Result<()> {
        let push = OwnersPush {
            cells0: state.cells[0].shader_address(),
            cells1: state.cells[1].shader_address(),
            links: state.links[links].shader_address(),
            owner: state.owner.shader_address(),
            counter: state.counter.shader_address(),
            live: out.live.shader_address(),
            counts: out.counts.shader_address(),
            sub_cells: subs.cells.shader_address(),
            sub_refs: subs.refs.shader_address(),
            slots: state.slots,
            rounds: state.rounds,
            sub_min: irr.sub_min,
            sub_density: irr.sub_density,
        };
        self.owners.dispatch(rec, params, &push, state.slots)?;
        rec.barrier(&[
            &out.live,
            &out.counts,
            &subs.cells,
            &subs.refs,
            &state.owner,
            &state.counter,
            &state.cells[0],
        ]);
        Ok(())
    }
}
