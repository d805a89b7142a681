//! The driver's Vulkan ray-tracing pipeline as a GPU peer: acceleration structures built by the
//! driver from the very vertex and index buffers the grid is built from, the same RAYS records in
//! and HITS records out, build and trace timed with timestamps (see `vk::rt`).

use super::PeerTrace;
use crate::grid::GpuScene;
use crate::traverse::{Hit, Ray};
use crate::vk::{Context, MemoryKind, RtPipeline, RtScene};
use anyhow::Result;

/// The driver's structures built for speed of construction.
pub struct FastBuild(RtScene);

impl FastBuild {
    /// Builds again in place; returns the GPU time of both levels.
    pub fn rebuild(&mut self, ctx: &Context) -> Result<f64> {
        ctx.rebuild_rt_scene(&mut self.0)?;
        Ok(self.0.build_ms)
    }
}

pub struct KhrRt {
    scene: RtScene,
    closest: RtPipeline,
    any: Option<RtPipeline>,
}

impl KhrRt {
    /// Builds the driver's structures over `gs`; fails with the reason where the context has no
    /// ray tracing (open it with `ContextOptions::ray_tracing`).
    pub fn build(ctx: &Context, gs: &GpuScene) -> Result<KhrRt> {
        if let Some(why) = ctx.ray_tracing_unavailable() {
            anyhow::bail!("the khr-rt backend is unavailable: {why}");
        }
        let scene = ctx.build_rt_scene(&gs.verts, gs.vertices, &gs.indices, gs.triangles, false)?;
        let closest = ctx.rt_pipeline(false)?;
        Ok(KhrRt {
            scene,
            closest,
            any: None,
        })
    }

    /// Rebuilds the traced structures (`PREFER_FAST_TRACE`) in place, for repeated build timings.
    pub fn rebuild(&mut self, ctx: &Context) -> Result<()> {
        ctx.rebuild_rt_scene(&mut self.scene)
    }

    /// Structures built with `PREFER_FAST_BUILD`, the driver's quickest (timed, not traced here):
    /// the fair figure beside a build-time comparison. Rebuild them with [`FastBuild::rebuild`].
    pub fn fast_build(ctx: &Context, gs: &GpuScene) -> Result<FastBuild> {
        Ok(FastBuild(ctx.build_rt_scene(
            &gs.verts,
            gs.vertices,
            &gs.indices,
            gs.triangles,
            true,
        )?))
    }

    /// GPU time of the last build, bottom and top level together.
    pub fn build_ms(&self) -> f64 {
        self.scene.build_ms
    }

    pub fn memory_bytes(&self) -> u64 {
        self.scene.memory_bytes()
    }

    /// Most rays one launch takes: the rays must fit one storage binding. Callers that stream
    /// rays from a file batch by it, so that each batch is one launch.
    pub fn max_batch(ctx: &Context) -> usize {
        (ctx.max_binding_bytes() / 32).max(1) as usize
    }

    /// Traces `rays`, in launches of at most [`KhrRt::max_batch`] rays; `ms` is the GPU time of
    /// the launches added up.
    pub fn trace(&mut self, ctx: &Context, rays: &[Ray], any_hit: bool) -> Result<PeerTrace> {
        if any_hit && self.any.is_none() {
            self.any = Some(ctx.rt_pipeline(true)?);
        }
        let pipeline = if any_hit {
            self.any.as_ref().expect("created above")
        } else {
            &self.closest
        };
        let mut out = PeerTrace {
            hits: Vec::with_capacity(rays.len()),
            ms: 0.0,
        };
        for chunk in rays.chunks(Self::max_batch(ctx)) {
            let ray_buf = ctx.upload("khr-rt rays", bytemuck::cast_slice(chunk))?;
            let hit_buf = ctx.buffer("khr-rt hits", chunk.len() as u64 * 16, MemoryKind::Device)?;
            out.ms += ctx.trace_rt(
                pipeline,
                &self.scene,
                &ray_buf,
                &hit_buf,
                chunk.len() as u32,
            )?;
            out.hits.extend(ctx.read_pod::<Hit>(&hit_buf)?);
        }
        Ok(out)
    }
}
