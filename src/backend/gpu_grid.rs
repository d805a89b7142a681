//! gridray's own GPU backend: the grid build (uniform, two-level or irregular) and its 3D-DDA traversal
//! kernel.

use super::{Backend, BackendOptions, BuildReport, Clock, Gpu, Structure, Traced};
use crate::grid::irregular::{GpuIrregular, IrregularOptions};
use crate::grid::two_level::{GpuTwoLevel, TwoLevelOptions};
use crate::grid::{BuildOptions, GpuGrid, GpuScene, GridParams};
use crate::ray::Ray;
use crate::scene::{Camera, Scene};
use crate::traverse::{Accel, TraceOptions, TraceResult, Tracer};
use anyhow::Result;

/// The structure one backend built.
// One per backend, never in a collection: the variants' size difference costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum Built {
    Uniform(GpuGrid),
    TwoLevel(GpuTwoLevel),
    Irregular(GpuIrregular),
}

impl Built {
    pub fn accel(&self) -> Accel<'_> {
        match self {
            Built::Uniform(g) => Accel::Uniform(g),
            Built::TwoLevel(g) => Accel::TwoLevel(g),
            Built::Irregular(g) => Accel::Irregular(g),
        }
    }
    pub fn memory_bytes(&self) -> u64 {
        match self {
            Built::Uniform(g) => g.memory_bytes(),
            Built::TwoLevel(g) => g.memory_bytes(),
            Built::Irregular(g) => g.memory_bytes(),
        }
    }
}

pub struct GpuGridBackend<'a> {
    gpu: &'a Gpu,
    scene: GpuScene,
    built: Built,
    tracer: Tracer,
    structure: Structure,
    build: BuildOptions,
    leaf: LeafOptions,
    trace: TraceOptions,
    report: BuildReport,
}

/// What the structures built over a leaf level take beyond the top level's build options.
#[derive(Clone, Copy)]
struct LeafOptions {
    density: f32,
    irregular: IrregularOptions,
    spanning: u32,
}

impl<'a> GpuGridBackend<'a> {
    pub fn new(gpu: &'a Gpu, scene: &Scene, opts: &BackendOptions) -> Result<Self> {
        let gs = GpuScene::upload(&gpu.ctx, scene)?;
        let build = BuildOptions {
            density: opts.structure.grid_density(opts),
            max_cells: opts.max_cells,
            workgroup: gpu.kernels.workgroup,
            triangles: opts.triangles,
            timing: opts.build_timing,
            top_skip_fused_up_to: None,
            leaf_res_lanes: None,
            beside: None,
        };
        let trace = TraceOptions {
            intersector: opts.intersector,
            ..opts.trace.clone()
        };
        let leaf = LeafOptions {
            density: opts.leaf_density,
            irregular: opts.irregular,
            spanning: opts.spanning,
        };
        let (built, report) = build_on(
            &gpu.ctx,
            &gpu.kernels,
            &gs,
            opts.structure,
            &build,
            leaf,
            None,
        )?;
        Ok(GpuGridBackend {
            gpu,
            scene: gs,
            built,
            tracer: Tracer::default(),
            structure: opts.structure,
            build,
            leaf,
            trace,
            report,
        })
    }

    pub fn built(&self) -> &Built {
        &self.built
    }

    /// The uniform grid, if that is what was built.
    pub fn grid(&self) -> Option<&GpuGrid> {
        match &self.built {
            Built::Uniform(g) => Some(g),
            Built::TwoLevel(_) | Built::Irregular(_) => None,
        }
    }

    /// The scene as the device holds it.
    pub fn gpu_scene(&self) -> &GpuScene {
        &self.scene
    }

    /// The build kernels' scan (the renderer's compaction uses it).
    pub fn scanner(&self) -> &crate::grid::Scanner {
        &self.gpu.kernels.scanner
    }

    /// Records a traversal of a ray queue on the device (see `Tracer::record_queue`) with this
    /// backend's launch: closest hits, or with `any_hit` occlusion.
    pub fn record_queue(
        &mut self,
        rec: &mut crate::vk::Recorder<'_>,
        rays: &crate::vk::Buffer,
        hits: &crate::vk::Buffer,
        work: &crate::vk::Buffer,
        capacity: u32,
        any_hit: bool,
    ) -> Result<()> {
        let opts = TraceOptions {
            any_hit,
            ..self.trace.clone()
        };
        let accel = self.built.accel();
        self.tracer.record_queue(
            rec,
            &self.gpu.ctx,
            &self.scene,
            accel,
            rays,
            hits,
            work,
            capacity,
            &opts,
        )?;
        rec.global_barrier();
        Ok(())
    }

    pub fn structure(&self) -> Structure {
        self.structure
    }

    /// Primary rays generated in the kernel from `camera`, one per pixel of a `width` x `height`
    /// image, without a ray buffer.
    pub fn trace_camera(
        &mut self,
        camera: &Camera,
        width: u32,
        height: u32,
    ) -> Result<TraceResult> {
        let opts = self.trace.clone();
        self.trace_camera_with(camera, [width, height], &opts)
    }

    /// `trace_camera` with another launch (workgroup, mode, subgroup size) than the backend's.
    pub fn trace_camera_with(
        &mut self,
        camera: &Camera,
        size: [u32; 2],
        opts: &TraceOptions,
    ) -> Result<TraceResult> {
        let (ctx, gs, accel) = (&self.gpu.ctx, &self.scene, self.built.accel());
        self.tracer
            .trace_camera(ctx, gs, accel, camera, size[0], size[1], opts)
    }

    /// Builds again with the build stages at another workgroup size (the kernels of `kernels`).
    pub fn build_with(&self, kernels: &crate::grid::BuildKernels) -> Result<BuildReport> {
        let build = BuildOptions {
            workgroup: kernels.workgroup,
            ..self.build.clone()
        };
        let ctx = &self.gpu.ctx;
        let prev = Some(&self.built);
        Ok(build_on(
            ctx,
            kernels,
            &self.scene,
            self.structure,
            &build,
            self.leaf,
            prev,
        )?
        .1)
    }
}

/// Builds `structure`; a rebuild passes the structure it replaces (`prev`), whose sizes let the
/// uniform and two-level builds run in one submission and the irregular build in two.
fn build_on(
    ctx: &crate::vk::Context,
    kernels: &crate::grid::BuildKernels,
    gs: &GpuScene,
    structure: Structure,
    build: &BuildOptions,
    leaf: LeafOptions,
    prev: Option<&Built>,
) -> Result<(Built, BuildReport)> {
    let two_level = TwoLevelOptions {
        top: build.clone(),
        leaf_density: leaf.density,
        spanning: leaf.spanning,
    };
    Ok(match (structure, prev) {
        (Structure::Uniform, Some(Built::Uniform(p))) => {
            let (g, t) = kernels.rebuild(ctx, gs, build, p.sizes())?;
            (Built::Uniform(g), t.into())
        }
        (Structure::Uniform, _) => {
            let (g, t) = kernels.build(ctx, gs, build)?;
            (Built::Uniform(g), t.into())
        }
        (Structure::TwoLevel, Some(Built::TwoLevel(p))) => {
            let (g, t) = kernels.rebuild_two_level(ctx, gs, &two_level, p.sizes())?;
            (Built::TwoLevel(g), t.into())
        }
        (Structure::TwoLevel, _) => {
            let (g, t) = kernels.build_two_level(ctx, gs, &two_level)?;
            (Built::TwoLevel(g), t.into())
        }
        (Structure::Irregular, Some(Built::Irregular(p))) => {
            let irr = &leaf.irregular;
            let (g, t) = kernels.rebuild_irregular(ctx, gs, &two_level, irr, p.sizes())?;
            (Built::Irregular(g), t.into())
        }
        (Structure::Irregular, _) => {
            let (g, t) = kernels.build_irregular(ctx, gs, &two_level, &leaf.irregular)?;
            (Built::Irregular(g), t.into())
        }
    })
}

impl From<crate::grid::BuildTimings> for BuildReport {
    fn from(t: crate::grid::BuildTimings) -> Self {
        BuildReport {
            ms: t.gpu_total_ms,
            clock: Clock::GpuTimestamps,
            stages: t.stages,
            host_ms: t.host_ms,
            scratch_bytes: t.scratch_bytes,
            host: t.host,
        }
    }
}

impl Backend for GpuGridBackend<'_> {
    fn label(&self) -> &'static str {
        match self.structure {
            Structure::Uniform => "gridray",
            Structure::TwoLevel => "gridray-two-level",
            Structure::Irregular => "gridray-irregular",
        }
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
        let (built, report) = build_on(
            &self.gpu.ctx,
            &self.gpu.kernels,
            &self.scene,
            self.structure,
            &self.build,
            self.leaf,
            Some(&self.built),
        )?;
        self.built = built;
        self.report = report;
        Ok(self.report.clone())
    }
    fn memory_bytes(&self) -> Option<u64> {
        Some(self.built.memory_bytes())
    }
    fn max_batch(&self) -> usize {
        (self.gpu.ctx.max_binding_bytes() / 32).max(1) as usize
    }
    fn trace(&mut self, rays: &[Ray], any_hit: bool) -> Result<Traced> {
        let opts = TraceOptions {
            any_hit,
            ..self.trace.clone()
        };
        let accel = self.built.accel();
        let r = self
            .tracer
            .trace_rays(&self.gpu.ctx, &self.scene, accel, rays, &opts)?;
        Ok(Traced {
            hits: r.hits,
            ms: r.gpu_ms,
            host_ms: r.host_ms,
            finished_on_cpu: r.cut_rays,
        })
    }
    fn grid_params(&self) -> Option<GridParams> {
        Some(self.built.accel().params())
    }
    fn finish(&self) -> Result<()> {
        self.gpu.ctx.check_validation()
    }
}
