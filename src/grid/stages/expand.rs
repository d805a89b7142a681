//! Irregular stage 3: the leaf-cell map and every live cell's expanded box, written compacted
//! (glsl/grid/expand.comp).

use super::cells_init::MergeState;
use super::ItemKernel;
use crate::shaders;
use crate::vk::{Buffer, Context, DeviceKind, Recorder};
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

/// `MODE_SLOTS`, `MODE_LIST` and `MODE_CELLS` in glsl/grid/expand.comp.
const MODE_SLOTS: u32 = 0;
const MODE_LIST: u32 = 1;
const MODE_CELLS: u32 = 2;

/// The scanned live flags (each live cell's id), reference counts (its first reference) and
/// sub-cell counts (its sub-grid's first sub-cell).
pub struct Numbering<'a> {
    pub ids: &'a Buffer,
    pub begins: &'a Buffer,
    pub sub_bases: &'a Buffer,
}

pub struct Expand {
    kernel: ItemKernel,
}

impl Expand {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(Expand {
            kernel: ItemKernel::new::<Push>(ctx, "expand", shaders::EXPAND, workgroup)?,
        })
    }

    /// Whether a build over `slots` leaf cells expands one invocation per live cell
    /// (`IrregularOptions::expand_by_cell_from`) and so needs `record`'s `live_slots`.
    pub fn by_cell(ctx: &Context, slots: u32, from: Option<u32>) -> bool {
        let from = from.unwrap_or(match ctx.info.kind {
            DeviceKind::Cpu => crate::grid::irregular::rules::EXPAND_BY_CELL_FROM_CPU,
            _ => crate::grid::irregular::rules::EXPAND_BY_CELL_FROM,
        });
        super::env_switch("GRIDRAY_EXPAND_BY_CELL").unwrap_or(slots >= from)
    }

    /// `live_slots` (a word per cell of `cells`): where the expansion runs one invocation per live
    /// cell (`by_cell`), first the map and each live cell's slot, then the cells; None: one
    /// invocation per slot does both.
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        rec: &mut Recorder,
        params: &Buffer,
        state: &MergeState,
        refs0: &Buffer,
        numbering: &Numbering,
        irr: &crate::grid::irregular::IrregularOptions,
        map: &Buffer,
        cells: &Buffer,
        live_slots: Option<&Buffer>,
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
        if let Some(list) = live_slots {
            push.mode = MODE_LIST;
            self.kernel.dispatch(rec, params, &push, state.slots)?;
            rec.barrier(&[list]);
            push.mode = MODE_CELLS;
            self.kernel.dispatch(rec, params, &push, cells_cap)?;
        } else {
            self.kernel.dispatch(rec, params, &push, state.slots)?;
        }
        rec.barrier(&[map, cells]);
        Ok(())
    }
}
