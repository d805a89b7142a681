//! Last stage of every structure where traversal reads copies of the triangles
//! (glsl/grid/gather_tris.comp), 48 bytes per record (the three vertices, the triangle id beside
//! the first): per triangle in triangle order (`TriLayout::ByTriangle`, the fast-trace preset's),
//! or per reference in reference order (`TriLayout::ByReference`). On the H100 the copy per
//! triangle traced 23 of 24 bench sets 0.2-8.6% faster at the fast-trace preset, Sponza's outside
//! rays 3.8% slower (docs/results.md §30);
//! the copy per reference was 1-12% faster on some sets and up to 21% slower from outside, for
//! 6x the structure's memory (§13, §28).

use super::ItemKernel;
use crate::grid::GpuScene;
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// The pass's name in every build report.
pub const GATHER_STAGE: &str = "gather triangles";

/// Bytes per gathered reference (`GatheredTri` in glsl/traverse/gathered.glsl).
pub const GATHERED_BYTES: u64 = 48;

/// Where traversal reads a reference's triangle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum TriLayout {
    /// The scene's three indices, then its three vertices: no copy, three dependent loads.
    #[default]
    Indexed,
    /// A copy of each triangle's vertices in triangle order, 48 bytes per triangle: the
    /// reference, then the triangle's one record.
    ByTriangle,
    /// A copy of each reference's triangle in reference order, 48 bytes per reference: one
    /// record, which holds the triangle id.
    ByReference,
}

impl TriLayout {
    /// The layout `GRIDRAY_GATHER` asks for, if it is set: `0` indexed, `1` by reference, `2`
    /// by triangle (it overrides the presets, so that a test run can cover every layout).
    pub fn from_env() -> Option<TriLayout> {
        match std::env::var("GRIDRAY_GATHER").ok()?.as_str() {
            "0" => Some(TriLayout::Indexed),
            "1" => Some(TriLayout::ByReference),
            "2" => Some(TriLayout::ByTriangle),
            _ => None,
        }
    }

    /// The layout where the caller names none: `GRIDRAY_GATHER`'s, else `preset`.
    pub fn or_env(preset: TriLayout) -> TriLayout {
        TriLayout::from_env().unwrap_or(preset)
    }

    /// Its command-line name.
    pub fn name(self) -> &'static str {
        match self {
            TriLayout::Indexed => "indexed",
            TriLayout::ByTriangle => "by-triangle",
            TriLayout::ByReference => "by-reference",
        }
    }

    /// The traversal kernel's `GATHERED` for it.
    pub fn kernel_value(self) -> u32 {
        match self {
            TriLayout::Indexed => 0,
            TriLayout::ByReference => 1,
            TriLayout::ByTriangle => 2,
        }
    }
}

/// A structure's copy of the triangles and its layout (never `Indexed`).
pub struct GatheredTris {
    pub buf: Buffer,
    pub layout: TriLayout,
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
    kernel: ItemKernel,
}

impl Gather {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Self> {
        Ok(Gather {
            kernel: ItemKernel::unbound::<Push>(
                ctx,
                "gather_tris",
                shaders::GATHER_TRIS,
                workgroup,
            )?,
        })
    }

    /// `n` gathered triangles (records), at exact size.
    pub fn output(ctx: &Context, n: u64) -> Result<Buffer> {
        ctx.buffer("gathered triangles", n * GATHERED_BYTES, MemoryKind::Device)
    }

    /// Records the copy of the `n` references' triangles in `refs` into `out` (without `refs`,
    /// of the first `n` triangles in triangle order).
    pub fn record(
        &self,
        rec: &mut Recorder,
        scene: &GpuScene,
        refs: Option<&Buffer>,
        n: u32,
        out: &Buffer,
    ) -> Result<()> {
        if n == 0 {
            return Ok(());
        }
        let push = Push {
            verts: scene.verts.shader_address(),
            indices: scene.indices.shader_address(),
            refs: refs.map_or([0, 0], |b| b.shader_address()),
            tris: out.shader_address(),
            n,
            triangles: scene.triangles,
        };
        self.kernel.dispatch_unbound(rec, &push, n)?;
        rec.barrier(&[out]);
        Ok(())
    }
}
