//! Stage 1: the scene's bounding box and, in the last workgroup to finish, the grid resolution,
//! written into the parameter block (no host round trip).

use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, MemoryKind, Recorder};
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

/// Workgroups reduce grid-stride over the triangles. This many fill any device, and the last
/// workgroup reads their boxes (32 bytes each) after one counter atomic per workgroup.
const MAX_GROUPS: u32 = 1024;

/// Bytes of one workgroup's box in the partials buffer (two uvec4).
const PARTIAL_BYTES: u64 = 32;

pub struct Bounds {
    kernel: Kernel,
    workgroup: u32,
}

impl Bounds {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new("bounds", shaders::BOUNDS, 2, size_of::<Push>() as u32)
            .local(workgroup, 1);
        Ok(Bounds {
            kernel: ctx.kernel(&desc)?,
            workgroup,
        })
    }

    fn groups(&self, scene: &GpuScene) -> u32 {
        scene
            .triangles
            .div_ceil(self.workgroup)
            .clamp(1, MAX_GROUPS)
    }

    /// The workgroups' boxes of `scene`'s stage, exactly sized (scratch of the first submission).
    pub fn partials(&self, ctx: &Context, scene: &GpuScene) -> Result<Buffer> {
        ctx.buffer(
            "bounds partials",
            self.groups(scene) as u64 * PARTIAL_BYTES,
            MemoryKind::Device,
        )
    }

    /// Records the stage into `params`, which must hold `initial_params()`, with `partials` from
    /// `partials()`.
    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        partials: &Buffer,
        density: f32,
        max_cells: u32,
    ) -> Result<()> {
        let groups = self.groups(scene);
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
            &[params, partials],
            bytemuck::bytes_of(&push),
            [groups, 1, 1],
        )?;
        rec.barrier(&[params]);
        Ok(())
    }
}
