//! Last stage of every structure: the references' triangles copied into reference order
//! (glsl/grid/gather_tris.comp), 48 bytes per reference, which traversal reads instead of the
//! reference, the indices and the vertices. Off by default (`BuildOptions::gather`;
//! `GRIDRAY_GATHER=1` turns it on): on the H100 it was 1-12% faster on primary rays from inside and
//! on some random rays, but up to 21% slower from outside, with 6x the structure's memory; on
//! lavapipe it was 1.3-1.6x faster (docs/results.md §13).

use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// The pass's name in every build report.
pub const GATHER_STAGE: &str = "gather triangles";

/// Bytes per gathered reference (`GatheredTri` in glsl/traverse/gathered.glsl).
pub const GATHERED_BYTES: u64 = 48;

/// Whether this process's builds gather the triangles by default: `GRIDRAY_GATHER=1`.
pub fn gather_enabled() -> bool {
    std::env::var("GRIDRAY_GATHER").is_ok_and(|v| v == "1")
}

/// Matches `Push` in glsl/grid/gather_tris.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    verts: [u32; 2],
    indices: [u32; 2],
    refs: [u32; 2],
    tris: [u32; 2],
    n: u32,
    triangles: u32,
}

pub struct Gather {
    kernel: Kernel,
}

impl Gather {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        let desc = KernelDesc::new(
            "gather_tris",
            shaders::GATHER_TRIS,
            0,
            size_of::<Push>() as u32,
        )
        .local(workgroup, 1);
        Ok(Gather {
            kernel: ctx.kernel(&desc)?,
        })
    }

    /// The gathered triangles of `n` references, at exact size.
    pub fn output(ctx: &Context, n: u64) -> Result<Buffer> {
        ctx.buffer(
            "triangles in reference order",
            n * GATHERED_BYTES,
            MemoryKind::Device,
        )
    }

    /// Records the copy of the `n` references' triangles in `refs` into `out`.
    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        refs: &Buffer,
        n: u32,
        out: &Buffer,
    ) -> Result<()> {
        if n == 0 {
            return Ok(());
        }
        let push = Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            refs: refs.shader_address(),
            tris: out.shader_address(),
            n,
            triangles: scene.triangles,
        };
        let groups = n.div_ceil(self.kernel.local[0]);
        rec.dispatch_linear(&self.kernel, &[], bytemuck::bytes_of(&push), groups)?;
        rec.barrier(&[out]);
        Ok(())
    }
}
