//! The driver's Vulkan ray-tracing pipeline as a GPU backend: acceleration structures built by the
//! driver from the very vertex and index buffers the grid is built from, the same RAYS records in
//! and HITS records out, build and trace timed with timestamps (the Vulkan mechanics are in
//! `vk::rt`; the shaders, `glsl/peers/khr_rt.*`, and their options are chosen here).

use super::{Backend, BuildReport, Clock, Traced};
use crate::grid::GpuScene;
use crate::ray::{Hit, Ray};
use crate::scene::Scene;
use crate::vk::{Context, MemoryKind, RtPipeline, RtScene, RtShaders};
use anyhow::Result;
use std::time::Instant;

/// What would make the backend available where the device lacks it.
pub const HINT: &str = "it needs a device with VK_KHR_ray_tracing_pipeline and VK_KHR_acceleration_structure (an NVIDIA, AMD or Intel GPU driver; lavapipe has none)";

/// The pipeline's shaders: closest hit, or with `any_hit` the first hit the driver accepts
/// (specialization constant 0 of the ray-generation shader).
fn shaders(any_hit: bool) -> RtShaders {
    RtShaders {
        name: "khr_rt",
        raygen: crate::shaders::KHR_RT_RGEN,
        miss: crate::shaders::KHR_RT_RMISS,
        closest_hit: crate::shaders::KHR_RT_RCHIT,
        raygen_spec: vec![any_hit as u32],
    }
}

pub struct KhrRt<'a> {
    ctx: &'a Context,
    gs: GpuScene,
    scene: RtScene,
    closest: RtPipeline,
    any: Option<RtPipeline>,
    /// Structures built with `PREFER_FAST_BUILD`, made on the first `alternative_build`.
    fast: Option<RtScene>,
    report: BuildReport,
}

impl<'a> KhrRt<'a> {
    /// Builds the driver's structures (`PREFER_FAST_TRACE`) over `scene`; fails with the reason
    /// where the context has no ray tracing (open it with `ContextOptions::ray_tracing`).
    pub fn new(ctx: &'a Context, scene: &Scene) -> Result<KhrRt<'a>> {
        if let Some(reason) = ctx.ray_tracing_unavailable() {
            return Err(crate::Error::Unavailable {
                backend: "khr-rt",
                reason,
                hint: HINT.into(),
            }
            .into());
        }
        let t0 = Instant::now();
        let gs = GpuScene::upload(ctx, scene)?;
        let rt = ctx.build_rt_scene(&gs.verts, gs.vertices, &gs.indices, gs.triangles, false)?;
        let report = report(&rt, t0);
        Ok(KhrRt {
            closest: ctx.rt_pipeline(&shaders(false))?,
            ctx,
            gs,
            scene: rt,
            any: None,
            fast: None,
            report,
        })
    }
}

fn report(rt: &RtScene, t0: Instant) -> BuildReport {
    BuildReport {
        ms: rt.build_ms,
        clock: Clock::GpuTimestamps,
        stages: Vec::new(),
        host_ms: t0.elapsed().as_secs_f64() * 1e3,
        scratch_bytes: 0,
        host: Default::default(),
    }
}

impl Backend for KhrRt<'_> {
    fn label(&self) -> &'static str {
        "khr-rt"
    }
    fn device(&self) -> String {
        self.ctx.info.name.clone()
    }
    fn clock(&self) -> Clock {
        Clock::GpuTimestamps
    }
    fn build_report(&self) -> &BuildReport {
        &self.report
    }
    fn rebuild(&mut self) -> Result<BuildReport> {
        let t0 = Instant::now();
        self.ctx.rebuild_rt_scene(&mut self.scene)?;
        self.report = report(&self.scene, t0);
        Ok(self.report.clone())
    }
    fn memory_bytes(&self) -> Option<u64> {
        Some(self.scene.memory_bytes())
    }
    /// The rays of one launch must fit one storage binding.
    fn max_batch(&self) -> usize {
        (self.ctx.max_binding_bytes() / 32).max(1) as usize
    }
    fn trace(&mut self, rays: &[Ray], any_hit: bool) -> Result<Traced> {
        let t0 = Instant::now();
        if any_hit && self.any.is_none() {
            self.any = Some(self.ctx.rt_pipeline(&shaders(true))?);
        }
        let pipeline = match (any_hit, &self.any) {
            (true, Some(p)) => p,
            _ => &self.closest,
        };
        let ray_buf = self.ctx.upload("khr-rt rays", bytemuck::cast_slice(rays))?;
        let hit_buf = self
            .ctx
            .buffer("khr-rt hits", rays.len() as u64 * 16, MemoryKind::Device)?;
        let ms = self
            .ctx
            .trace_rt(pipeline, &self.scene, &ray_buf, &hit_buf, rays.len() as u32)?;
        let hits = self.ctx.read_pod::<Hit>(&hit_buf)?;
        Ok(Traced {
            hits,
            ms,
            host_ms: t0.elapsed().as_secs_f64() * 1e3,
            finished_on_cpu: 0,
        })
    }
    /// The driver's quickest build (`PREFER_FAST_BUILD`), timed but not traced: the fair figure
    /// beside a build-time comparison.
    fn alternative_build(&mut self) -> Result<Option<f64>> {
        match &mut self.fast {
            Some(f) => self.ctx.rebuild_rt_scene(f)?,
            None => {
                let gs = &self.gs;
                let f = self.ctx.build_rt_scene(
                    &gs.verts,
                    gs.vertices,
                    &gs.indices,
                    gs.triangles,
                    true,
                )?;
                self.fast = Some(f);
            }
        }
        Ok(self.fast.as_ref().map(|f| f.build_ms))
    }
    fn finish(&self) -> Result<()> {
        self.ctx.check_validation()
    }
}
