//! gridray's own GPU backend: the six-stage grid build and the 3D-DDA traversal kernel.

use super::{Backend, BackendOptions, BuildReport, Clock, Gpu, Traced};
use crate::grid::{BuildOptions, GpuGrid, GpuScene, GridParams};
use crate::ray::Ray;
use crate::scene::{Camera, Scene};
use crate::traverse::{TraceOptions, TraceResult, Tracer};
use anyhow::Result;

pub struct GpuGridBackend<'a> {
    gpu: &'a Gpu,
    scene: GpuScene,
    grid: GpuGrid,
    tracer: Tracer,
    build: BuildOptions,
    trace: TraceOptions,
    report: BuildReport,
}

impl<'a> GpuGridBackend<'a> {
    pub fn new(gpu: &'a Gpu, scene: &Scene, opts: &BackendOptions) -> Result<Self> {
        let gs = GpuScene::upload(&gpu.ctx, scene)?;
        let build = BuildOptions {
            density: opts.density,
            max_cells: opts.max_cells,
            workgroup: gpu.kernels.workgroup,
        };
        let (grid, t) = gpu.kernels.build(&gpu.ctx, &gs, &build)?;
        let trace = TraceOptions {
            intersector: opts.intersector,
            ..opts.trace.clone()
        };
        Ok(GpuGridBackend {
            gpu,
            scene: gs,
            grid,
            tracer: Tracer::default(),
            build,
            trace,
            report: t.into(),
        })
    }

    pub fn grid(&self) -> &GpuGrid {
        &self.grid
    }

    /// Primary rays generated in the kernel from `camera`, one per pixel of a `width` x `height`
    /// image, without a ray buffer.
    pub fn trace_camera(
        &mut self,
        camera: &Camera,
        width: u32,
        height: u32,
    ) -> Result<TraceResult> {
        let (ctx, gs, grid) = (&self.gpu.ctx, &self.scene, &self.grid);
        self.tracer
            .trace_camera(ctx, gs, grid, camera, width, height, &self.trace)
    }
}

impl From<crate::grid::BuildTimings> for BuildReport {
    fn from(t: crate::grid::BuildTimings) -> Self {
        BuildReport {
            ms: t.gpu_total_ms,
            clock: Clock::GpuTimestamps,
            stages: t.stages,
            host_ms: t.host_ms,
            scratch_bytes: t.scratch_bytes,
        }
    }
}

impl Backend for GpuGridBackend<'_> {
    fn label(&self) -> &'static str {
        "gridray"
    }
    fn device(&self) -> String {
        self.gpu.ctx.info.name.clone()
    }
    fn clock(&self) -> Clock {
        Clock::GpuTimestamps
    }
    fn build_report(&self) -> &BuildReport {
        &self.report
    }
    fn rebuild(&mut self) -> Result<BuildReport> {
        let (grid, t) = self
            .gpu
            .kernels
            .build(&self.gpu.ctx, &self.scene, &self.build)?;
        self.grid = grid;
        self.report = t.into();
        Ok(self.report.clone())
    }
    fn memory_bytes(&self) -> Option<u64> {
        Some(self.grid.memory_bytes())
    }
    fn max_batch(&self) -> usize {
        (self.gpu.ctx.max_binding_bytes() / 32).max(1) as usize
    }
    fn trace(&mut self, rays: &[Ray], any_hit: bool) -> Result<Traced> {
        let opts = TraceOptions {
            any_hit,
            ..self.trace.clone()
        };
        let r = self
            .tracer
            .trace_rays(&self.gpu.ctx, &self.scene, &self.grid, rays, &opts)?;
        Ok(Traced {
            hits: r.hits,
            ms: r.gpu_ms,
            host_ms: r.host_ms,
            finished_on_cpu: r.cut_rays,
        })
    }
    fn grid_params(&self) -> Option<GridParams> {
        Some(self.grid.params)
    }
    fn finish(&self) -> Result<()> {
        self.gpu.ctx.check_validation()
    }
}
