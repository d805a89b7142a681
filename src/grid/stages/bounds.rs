//! Stage 1: the scene's bounding box and, in the last workgroup to finish, the grid resolution,
//! written into the parameter block (no host round trip).

use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/bounds.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    verts: [u32; 2],
    indices: [u32; 2],
    triangles: u32,
    density: f32,
    max_cells: u32,
    groups: u32,
}

/// Workgroups reduce grid-stride over the triangles; this many is enough to fill any device.
const MAX_GROUPS: u32 = 4096;

pub struct Bounds {
    kernel: Kernel,
    workgroup: u32,
}

impl Bounds {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new("bounds", shaders::BOUNDS, 1, size_of::<Push>() as u32)
            .local(workgroup, 1);
        Ok(Bounds {
            kernel: ctx.kernel(&desc)?,
            workgroup,
        })
    }

    /// Records the stage into `params`, which must hold `initial_params()`.
    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        density: f32,
        max_cells: u32,
    ) -> Result<()> {
        let groups = scene.triangles.div_ceil(self.workgroup).min(MAX_GROUPS);
        let push = Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            triangles: scene.triangles,
            density,
            max_cells,
            groups,
        };
        rec.dispatch(
            &self.kernel,
            &[params],
            bytemuck::bytes_of(&push),
            [groups, 1, 1],
        )?;
        rec.barrier(&[params]);
        Ok(())
    }
}
