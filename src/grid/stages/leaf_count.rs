//! Two-level stage 2: leaf cells per top-level reference (glsl/grid/leaf_count.comp).

use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Matches `Push` in glsl/grid/leaf_count.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    verts: [u32; 2],
    indices: [u32; 2],
    top_keys: [u32; 2],
    top_vals: [u32; 2],
    leaf_res: [u32; 2],
    counts: [u32; 2],
    refs: u32,
    _pad: u32,
}

/// The top level's sorted references: cell ids and triangle ids, `count` of each.
pub struct TopRefs<'a> {
    pub keys: &'a Buffer,
    pub vals: &'a Buffer,
    pub count: u32,
}

pub struct LeafCount {
    kernel: Kernel,
    workgroup: u32,
}

impl LeafCount {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new(
            "leaf_count",
            shaders::LEAF_COUNT,
            1,
            size_of::<Push>() as u32,
        )
        .local(workgroup, 1);
        Ok(LeafCount {
            kernel: ctx.kernel(&desc)?,
            workgroup,
        })
    }

    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        params: &Buffer,
        top: &TopRefs,
        leaf_res: &Buffer,
        counts: &Buffer,
    ) -> Result<()> {
        let push = Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            top_keys: top.keys.shader_address(),
            top_vals: top.vals.shader_address(),
            leaf_res: leaf_res.shader_address(),
            counts: counts.shader_address(),
            refs: top.count,
            _pad: 0,
        };
        rec.dispatch_linear(
            &self.kernel,
            &[params],
            bytemuck::bytes_of(&push),
            top.count.div_ceil(self.workgroup),
        )?;
        rec.barrier(&[params, counts]);
        Ok(())
    }
}
