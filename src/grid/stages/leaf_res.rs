//! Two-level stage 2: each top cell's fine and coarse leaf blocks (glsl/grid/leaf_res.comp).

use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, DeviceKind, KernelDesc, Recorder};
use anyhow::{bail, Result};
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/leaf_res.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    top_ranges: [u32; 2],
    lo: [u32; 2],
    hi: [u32; 2],
    blocks: [u32; 2],
    alt: [u32; 2],
    cells: u32,
    lanes: u32,
}

/// The most invocations the stage takes on GPUs when it gives a top cell several lanes. On the
/// H100 (docs/results.md §42, the stage per lane count) 32 lanes were fastest on the room and the
/// teapot (a few hundred top cells), 8 on the bunny and the stadium (7,854 and 10,648), 2 on
/// Conference (37,800) and 1 on the Dragon (99,360): past about 2^17 invocations the extra tests
/// cost more than the shorter chain saves.
const LANE_BUDGET: u64 = 1 << 17;
/// `GROUPS` in glsl/grid/leaf_res.comp: the pipeline with the lane-group path.
const GROUPS_ID: u32 = 2;

pub struct LeafRes {
    /// One invocation per top cell, built without the lane-group path (its registers made the
    /// one-lane search 7% slower on the Dragon).
    plain: ItemKernel,
    /// Lane groups.
    kernel: ItemKernel,
    /// The largest lane group per top cell the kernel can take: the subgroup size where full
    /// subgroups are guaranteed, else 1.
    max_lanes: u32,
    /// Lanes per top cell on GPUs (CPU devices take 1: their lanes run in turn, so only the
    /// extra tests would show), unless a build asks for others.
    gpu: bool,
}

impl LeafRes {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new("leaf_res", shaders::LEAF_RES, 1, size_of::<Push>() as u32)
            .local(workgroup, 1);
        let kernel = ItemKernel::with(ctx, desc.clone().spec(GROUPS_ID, 1).full_subgroups())?;
        // Lane groups only where the pipeline could require full subgroups.
        let sub = ctx.info.subgroup_size;
        let max_lanes = if kernel.full_subgroups() && sub.is_power_of_two() {
            sub
        } else {
            1
        };
        Ok(LeafRes {
            plain: ItemKernel::with(ctx, desc.spec(GROUPS_ID, 0))?,
            kernel,
            max_lanes,
            gpu: ctx.info.kind != DeviceKind::Cpu,
        })
    }

    /// Lanes per top cell for a build of `cells` top cells: `asked` (a power of two up to
    /// `max_lanes`) where given, else `GRIDRAY_LEAF_RES_LANES` where set (for measurements), else
    /// on GPUs the most of 32, 8 and 2 lanes that keep the stage within `LANE_BUDGET`
    /// invocations, else 1.
    pub fn lanes(&self, cells: u32, asked: Option<u32>) -> Result<u32> {
        let asked = asked.or_else(|| super::env_count("GRIDRAY_LEAF_RES_LANES"));
        if let Some(l) = asked {
            if l == 0 || !l.is_power_of_two() || l > self.max_lanes {
                bail!(
                    "leaf resolution lanes {l}: a power of two up to {} on this device",
                    self.max_lanes
                );
            }
            return Ok(l);
        }
        if !self.gpu {
            return Ok(1);
        }
        // Two lanes run the two searches side by side; four add nothing (one test per round
        // each); from eight each search tests 2^depth - 1 mids per round (16 was not faster
        // than 8 or 32 where measured).
        let fits = |l: u32| l <= self.max_lanes && cells as u64 * l as u64 <= LANE_BUDGET;
        Ok([32, 8, 2].into_iter().find(|&l| fits(l)).unwrap_or(1))
    }

    /// From the top level's cell ranges and the content extents, writes the fine `blocks` and the
    /// coarse `alt` blocks (8 words per top cell each).
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        top_ranges: &Buffer,
        extents: &super::leaf_bounds::Extents,
        cells: u32,
        lanes: u32,
        blocks: &Buffer,
        alt: &Buffer,
    ) -> Result<()> {
        let push = Push {
            top_ranges: top_ranges.shader_address(),
            lo: extents.lo.shader_address(),
            hi: extents.hi.shader_address(),
            blocks: blocks.shader_address(),
            alt: alt.shader_address(),
            cells,
            lanes,
        };
        let Some(items) = cells.checked_mul(lanes) else {
            bail!("leaf resolution: {cells} top cells at {lanes} lanes each pass 2^32 invocations");
        };
        let kernel = if lanes > 1 { &self.kernel } else { &self.plain };
        kernel.dispatch(rec, params, &push, items)?;
        rec.barrier(&[params, blocks, alt]);
        Ok(())
    }
}
