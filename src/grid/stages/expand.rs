//! Irregular stage 3: the leaf-cell map and every live cell's expanded box, written compacted
//! (glsl/grid/expand.comp).

use super::cells_init::MergeState;
use super::ItemKernel;
use crate::grid::irregular::{ExpandLayout, IrregularOptions};
use crate::shaders;
use crate::vk::{Buffer, Context, DeviceKind, KernelDesc, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/expand.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    cur: [u32; 2],
    refs0: [u32; 2],
    arena0: [u32; 2],
    arena1: [u32; 2],
    counter: [u32; 2],
    owner: [u32; 2],
    ids: [u32; 2],
    begins: [u32; 2],
    map: [u32; 2],
    cells: [u32; 2],
    sub_bases: [u32; 2],
    live_slots: [u32; 2],
    slots: u32,
    expand: u32,
    cells_cap: u32,
    budget: u32,
    arena_word: u32,
    sub_min: u32,
    sub_density: f32,
    mode: u32,
}

/// `MODE_SLOTS`, `MODE_LIST`, `MODE_CELLS` and `MODE_GROUPS` in glsl/grid/expand.comp.
const MODE_SLOTS: u32 = 0;
const MODE_LIST: u32 = 1;
const MODE_CELLS: u32 = 2;
const MODE_GROUPS: u32 = 3;
/// `GROUPS` in glsl/grid/expand.comp.
const GROUPS_ID: u32 = 24;

/// The scanned live flags (each live cell's id), reference counts (its first reference) and
/// sub-cell counts (its sub-grid's first sub-cell).
pub struct Numbering<'a> {
    pub ids: &'a Buffer,
    pub begins: &'a Buffer,
    pub sub_bases: &'a Buffer,
}

/// Commands recorded to run beside the expanding dispatch (`Recorder::beside`).
pub type Beside<'f> = dyn FnMut(&mut Recorder<'_>) -> Result<()> + 'f;

pub struct Expand {
    kernel: ItemKernel,
    /// The same shader for `ExpandLayout::Groups` alone (`GROUPS` set).
    groups: ItemKernel,
    /// The device's subgroup size: `ExpandLayout::Groups` launches as many invocations per cell.
    subgroup: u32,
}

impl Expand {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(Expand {
            kernel: ItemKernel::new::<Push>(ctx, "expand", shaders::EXPAND, workgroup)?,
            groups: ItemKernel::with(
                ctx,
                KernelDesc::new("expand", shaders::EXPAND, 1, size_of::<Push>() as u32)
                    .local(workgroup, 1)
                    .spec(GROUPS_ID, 1)
                    .label("by subgroup".into()),
            )?,
            subgroup: ctx.info.subgroup_size.max(1),
        })
    }

    /// The layout of a build over `slots` leaf cells that makes `cells` cells: `irr`'s, else the
    /// environment's, else the device's default (`ExpandLayout::for_build`). All but `Slots`
    /// need `record`'s `live_slots`.
    pub fn layout(ctx: &Context, slots: u32, cells: u32, irr: &IrregularOptions) -> ExpandLayout {
        irr.expand_layout
            .or_else(ExpandLayout::from_env)
            .unwrap_or_else(|| {
                ExpandLayout::for_build(ctx.info.kind == DeviceKind::Cpu, slots, cells)
            })
    }

    /// In `layout` (`Expand::layout`), with `live_slots` (a word per cell of `cells`) where that
    /// is by live cell or by subgroup: first the map and each live cell's slot, then the cells.
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        state: &MergeState,
        refs0: &Buffer,
        numbering: &Numbering,
        irr: &IrregularOptions,
        map: &Buffer,
        cells: &Buffer,
        layout: ExpandLayout,
        live_slots: Option<&Buffer>,
        beside: Option<&mut Beside>,
    ) -> Result<()> {
        let expand = irr.expand.then_some(irr.expand_work);
        // A rebuild's cell buffer can hold fewer cells than this build makes.
        let cells_cap =
            (cells.size / crate::grid::irregular::CELL_BYTES).min(u32::MAX as u64) as u32;
        let mut push = Push {
            cur: state.cells[0].shader_address(),
            refs0: refs0.shader_address(),
            arena0: state.arenas[0].shader_address(),
            arena1: state.arenas[1].shader_address(),
            counter: state.counter.shader_address(),
            owner: state.owner.shader_address(),
            ids: numbering.ids.shader_address(),
            begins: numbering.begins.shader_address(),
            map: map.shader_address(),
            cells: cells.shader_address(),
            sub_bases: numbering.sub_bases.shader_address(),
            live_slots: live_slots.map_or([0; 2], |b| b.shader_address()),
            slots: state.slots,
            expand: expand.is_some() as u32,
            cells_cap,
            budget: expand.unwrap_or(0),
            arena_word: state.final_arena_word(),
            sub_min: irr.sub_min,
            sub_density: irr.sub_density,
            mode: MODE_SLOTS,
        };
        // Recorded right before the expanding dispatch, to run beside it.
        let beside = |rec: &mut Recorder| match beside {
            Some(f) => rec.beside(f),
            None => Ok(()),
        };
        match (layout, live_slots) {
            (ExpandLayout::Slots, _) => {
                beside(rec)?;
                self.kernel.dispatch(rec, params, &push, state.slots)?
            }
            (_, None) => anyhow::bail!("the expansion by {layout:?} needs its list of live cells"),
            (_, Some(list)) => {
                push.mode = MODE_LIST;
                self.kernel.dispatch(rec, params, &push, state.slots)?;
                rec.barrier(&[list]);
                // A subgroup per cell takes a subgroup's width of invocations each (the shader
                // takes any launch size: each subgroup strides over the cells).
                let (kernel, mode, width) = match layout {
                    ExpandLayout::Groups => (&self.groups, MODE_GROUPS, self.subgroup),
                    _ => (&self.kernel, MODE_CELLS, 1),
                };
                push.mode = mode;
                beside(rec)?;
                kernel.dispatch(rec, params, &push, cells_cap.saturating_mul(width))?;
            }
        }
        rec.barrier(&[map, cells]);
        Ok(())
    }
}
