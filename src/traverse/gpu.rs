//! Launching the traversal kernel: over a camera (rays generated in the kernel) or a ray buffer,
//! as the paper's one-invocation-per-ray 2D launch or as persistent subgroups that fetch work with
//! one atomic per subgroup.

use super::{Hit, Intersector, Ray};
use crate::grid::irregular::GpuIrregular;
use crate::grid::two_level::GpuTwoLevel;
use crate::grid::{GatheredTris, GpuGrid, GpuScene, GridParams, TriLayout};
use crate::scene::Camera;
use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, MemoryKind};
use anyhow::{bail, Result};
use serde::Serialize;
use std::collections::HashMap;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum TraceMode {
    /// One invocation per ray, a 2D dispatch over the image (the paper's launch).
    Plain,
    /// Persistent workgroups; each subgroup fetches subgroup-size rays with one atomic.
    Subgroup,
}

#[derive(Clone, Debug)]
pub struct TraceOptions {
    pub workgroup: [u32; 2],
    pub mode: TraceMode,
    /// Workgroups launched in subgroup mode; 0: enough for `PERSISTENT_SUBGROUPS` subgroups.
    pub persistent_groups: u32,
    /// Require this subgroup size (needs subgroup size control).
    pub subgroup_size: Option<u32>,
    pub intersector: Intersector,
    /// Occlusion queries: any hit in [tmin, tmax].
    pub any_hit: bool,
}

impl Default for TraceOptions {
    fn default() -> Self {
        TraceOptions {
            workgroup: [8, 8],
            mode: TraceMode::Subgroup,
            persistent_groups: 0,
            subgroup_size: None,
            intersector: Intersector::Watertight,
            any_hit: false,
        }
    }
}

pub struct TraceResult {
    pub hits: Vec<Hit>,
    /// GPU time of the traversal dispatch.
    pub gpu_ms: f64,
    /// Host wall time including upload of rays and readback of hits.
    pub host_ms: f64,
    /// Rays the device stopped at its loop budget, whose hits the CPU mirror computed instead.
    pub cut_rays: usize,
}

/// A GPU structure the traversal kernels walk, borrowed for a launch.
#[derive(Clone, Copy)]
pub enum Accel<'a> {
    Uniform(&'a GpuGrid),
    TwoLevel(&'a GpuTwoLevel),
    Irregular(&'a GpuIrregular),
}

impl<'a> From<&'a GpuGrid> for Accel<'a> {
    fn from(g: &'a GpuGrid) -> Self {
        Accel::Uniform(g)
    }
}

impl<'a> From<&'a GpuTwoLevel> for Accel<'a> {
    fn from(g: &'a GpuTwoLevel) -> Self {
        Accel::TwoLevel(g)
    }
}

impl<'a> From<&'a GpuIrregular> for Accel<'a> {
    fn from(g: &'a GpuIrregular) -> Self {
        Accel::Irregular(g)
    }
}

/// Which traversal kernel a structure needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Walk {
    Uniform,
    TwoLevel,
    Irregular,
}

impl<'a> Accel<'a> {
    /// Bindings 0 and 1 of the kernel: the parameter block and the top-level cells.
    fn bindings(self) -> [&'a Buffer; 2] {
        match self {
            Accel::Uniform(g) => [&g.params_buf, &g.cells],
            Accel::TwoLevel(g) => [&g.params_buf, &g.leaf_begin],
            Accel::Irregular(g) => [&g.params_buf, &g.leaf_begin],
        }
    }
    /// The references and, where the build copied them, the triangles traversal reads.
    fn refs_and_tris(self) -> (&'a Buffer, Option<&'a GatheredTris>) {
        match self {
            Accel::Uniform(g) => (&g.refs, g.tris.as_ref()),
            Accel::TwoLevel(g) => (&g.refs, g.tris.as_ref()),
            Accel::Irregular(g) => (&g.refs, g.tris.as_ref()),
        }
    }
    /// Where the structure's triangles are read.
    fn triangles(self) -> TriLayout {
        self.refs_and_tris()
            .1
            .map_or(TriLayout::Indexed, |t| t.layout)
    }
    /// What the kernel's `refs` address points at: the triangles copied in reference order where
    /// the structure has them, else the references.
    fn refs(self) -> &'a Buffer {
        match self.refs_and_tris() {
            (_, Some(t)) if t.layout == TriLayout::ByReference => &t.buf,
            (refs, _) => refs,
        }
    }
    /// What the kernel's `verts` address points at: the triangles copied in triangle order where
    /// the structure has them, else the scene's vertices.
    fn verts(self, scene: &GpuScene) -> [u32; 2] {
        match self.refs_and_tris().1 {
            Some(t) if t.layout == TriLayout::ByTriangle => t.buf.shader_address(),
            _ => scene.verts.shader_address(),
        }
    }
    /// Whether the structure's leaf levels may walk in their top cell's frame (the kernel is then
    /// built with `CELL_FRAMES`).
    pub fn cell_frames(self) -> bool {
        match self {
            Accel::Uniform(_) => false,
            Accel::TwoLevel(g) => g.level2.cell_frames(&g.params),
            Accel::Irregular(g) => g.level2.cell_frames(&g.params),
        }
    }
    /// Whether the structure has sub-grids (the kernel is then built with `SUB_GRIDS`).
    fn sub_grids(self) -> bool {
        matches!(self, Accel::Irregular(g) if g.sub_cell_count > 0)
    }
    /// Whether the structure has a copy of each leaf cell's cell (the kernel is then built with
    /// `SLOT_CELLS`).
    fn slot_cells(self) -> bool {
        matches!(self, Accel::Irregular(g) if g.slot_cells.is_some())
    }
    /// What selects the structure's traversal kernel.
    fn kind(self) -> KernelKind {
        (
            self.walk(),
            self.triangles(),
            self.cell_frames(),
            self.sub_grids(),
            self.slot_cells(),
        )
    }
    fn walk(self) -> Walk {
        match self {
            Accel::Uniform(_) => Walk::Uniform,
            Accel::TwoLevel(_) => Walk::TwoLevel,
            Accel::Irregular(_) => Walk::Irregular,
        }
    }
    pub fn params(self) -> GridParams {
        match self {
            Accel::Uniform(g) => g.params,
            Accel::TwoLevel(g) => g.params,
            Accel::Irregular(g) => g.params,
        }
    }
}

/// The id a ray stopped at the loop budget comes back with (`CUT_ID` in the shader).
pub const CUT: u32 = u32::MAX - 2;

/// Ray source of a queue on the device: a ray buffer whose count the device wrote (see
/// `Tracer::record_queue`).
const QUEUE: u32 = 2;

/// Loop iterations one invocation may run: llvmpipe (and any software implementation) ends a
/// shader's loops after 65,535 iterations, so those devices get a budget safely below it; GPUs run
/// without one.
fn loop_budget(ctx: &Context) -> u32 {
    if ctx.info.kind == crate::vk::DeviceKind::Cpu || ctx.info.driver_name.contains("llvmpipe") {
        65_000
    } else {
        0
    }
}

/// The rays of a job, as the kernel makes them (camera rays) or as given.
fn job_rays(job: &TraceJob<'_>) -> Vec<Ray> {
    match job {
        TraceJob::Camera {
            camera,
            width,
            height,
        } => super::raygen::camera_rays(camera, *width, *height),
        TraceJob::Rays(r) => r.to_vec(),
    }
}

/// Finishes the rays the device cut at its loop budget on the CPU mirror of the same kernel, over
/// the device's own scene and grid; returns how many there were.
fn finish_cut(
    ctx: &Context,
    scene: &GpuScene,
    grid: Accel<'_>,
    job: &TraceJob<'_>,
    opts: &TraceOptions,
    hits: &mut [Hit],
) -> Result<usize> {
    let cut: Vec<usize> = (0..hits.len()).filter(|&i| hits[i].id == CUT).collect();
    if cut.is_empty() {
        return Ok(0);
    }
    let cpu_scene = crate::scene::Scene {
        name: "device copy".into(),
        positions: ctx.read_pod(&scene.verts)?,
        indices: ctx.read_pod(&scene.indices)?,
        ..Default::default()
    };
    let rays = job_rays(job);
    let q = super::Query {
        intersector: opts.intersector,
        any_hit: opts.any_hit,
    };
    let finish = |hits: &mut [Hit], s: super::CpuStructure| {
        for &i in &cut {
            hits[i] = super::trace_cpu_structure(&cpu_scene, s, &rays[i], q);
        }
    };
    match grid {
        Accel::Uniform(g) => finish(hits, super::CpuStructure::Uniform(&g.download(ctx)?)),
        Accel::TwoLevel(g) => finish(hits, super::CpuStructure::TwoLevel(&g.download(ctx)?)),
        Accel::Irregular(g) => finish(hits, super::CpuStructure::Irregular(&g.download(ctx)?)),
    }
    Ok(cut.len())
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Push {
    eye: [f32; 4],
    corner: [f32; 4],
    du: [f32; 4],
    dv: [f32; 4],
    width: u32,
    height: u32,
    ray_count: u32,
    row_pitch: u32,
    rounds: u32,
    /// Interval of camera rays (read at run time like a ray buffer's, never a compile-time constant).
    cam_tmin: f32,
    cam_tmax: f32,
    _pad: u32,
    /// Device addresses of the vertices (or the triangles in triangle order), indices and sorted
    /// references (or the triangles in reference order).
    verts: [u32; 2],
    indices: [u32; 2],
    refs: [u32; 2],
}

/// A structure's kernel: its walk, triangle layout, cell frames, sub-grids and cell copies.
type KernelKind = (Walk, TriLayout, bool, bool, bool);

type KernelKey = (
    KernelKind,
    u32,
    TraceMode,
    [u32; 2],
    Option<u32>,
    Intersector,
    bool,
);

/// Traversal kernels, created on first use per variant and kept.
#[derive(Default)]
pub struct Tracer {
    kernels: HashMap<KernelKey, Kernel>,
}

pub enum TraceJob<'a> {
    Camera {
        camera: &'a Camera,
        width: u32,
        height: u32,
    },
    Rays(&'a [Ray]),
}

impl Tracer {
    fn kernel(
        &mut self,
        ctx: &Context,
        (walk, triangles, frames, subs, slot_cells): KernelKind,
        source: u32,
        opts: &TraceOptions,
    ) -> Result<&Kernel> {
        let key = (
            (walk, triangles, frames, subs, slot_cells),
            source,
            opts.mode,
            opts.workgroup,
            opts.subgroup_size,
            opts.intersector,
            opts.any_hit,
        );
        if let std::collections::hash_map::Entry::Vacant(slot) = self.kernels.entry(key) {
            // The double-precision fallback of the watertight test where the device has it.
            let spirv = match (walk, ctx.info.shader_float64) {
                (Walk::Uniform, true) => shaders::TRAVERSE_FP64,
                (Walk::Uniform, false) => shaders::TRAVERSE,
                (Walk::TwoLevel, true) => shaders::TRAVERSE_TWO_LEVEL_FP64,
                (Walk::TwoLevel, false) => shaders::TRAVERSE_TWO_LEVEL,
                (Walk::Irregular, true) => shaders::TRAVERSE_IRREGULAR_FP64,
                (Walk::Irregular, false) => shaders::TRAVERSE_IRREGULAR,
            };
            let mut desc =
                KernelDesc::new("traverse", spirv, 5, std::mem::size_of::<Push>() as u32)
                    .uniform(0)
                    .local(opts.workgroup[0], opts.workgroup[1])
                    .spec(2, source.min(1))
                    .spec(7, (source == QUEUE) as u32)
                    .spec(3, (opts.mode == TraceMode::Subgroup) as u32)
                    .spec(4, opts.intersector.spec_value())
                    .spec(5, opts.any_hit as u32)
                    .spec(6, loop_budget(ctx))
                    .spec(8, triangles.kernel_value())
                    .spec(9, super::cpu::top_skip() as u32)
                    .spec(10, flat_walk() as u32)
                    .spec(11, test_chunk())
                    // CPU devices divide exactly; GPUs get their quotients corrected.
                    .spec(12, (ctx.info.kind == crate::vk::DeviceKind::Cpu) as u32)
                    .spec(13, probe() as u32)
                    .spec(14, frames as u32)
                    .spec(15, shared_tests())
                    .spec(16, subs as u32)
                    .spec(17, slot_cells as u32)
                    .spec(18, prefetch_refs(triangles) as u32);
            desc.subgroup_size = opts.subgroup_size;
            let desc = desc.label(format!(
                "{walk:?}, {:?} launch, {:?}, {}{}{}",
                opts.mode,
                opts.intersector,
                if opts.any_hit {
                    "any hit"
                } else {
                    "closest hit"
                },
                match triangles {
                    TriLayout::Indexed => "",
                    TriLayout::ByTriangle => ", triangles copied per triangle",
                    TriLayout::ByReference => ", triangles copied per reference",
                },
                if slot_cells {
                    ", cells copied per leaf cell"
                } else {
                    ""
                }
            ));
            slot.insert(ctx.kernel(&desc)?);
        }
        Ok(&self.kernels[&key])
    }

    #[allow(clippy::too_many_arguments)]
    pub fn trace_camera<'g>(
        &mut self,
        ctx: &Context,
        scene: &GpuScene,
        grid: impl Into<Accel<'g>>,
        camera: &Camera,
        width: u32,
        height: u32,
        opts: &TraceOptions,
    ) -> Result<TraceResult> {
        let grid = grid.into();
        // An image whose hits or rays exceed one storage binding is traced as batches of its
        // primary rays (exactly the rays the kernel makes), in as many launches as it needs.
        let per_launch = (ctx.max_binding_bytes() / 32).max(1);
        if width as u64 * height as u64 > per_launch {
            let rays = super::raygen::camera_rays(camera, width, height);
            let mut out = TraceResult {
                hits: Vec::with_capacity(rays.len()),
                gpu_ms: 0.0,
                host_ms: 0.0,
                cut_rays: 0,
            };
            for chunk in rays.chunks(per_launch as usize) {
                let r = self.trace_rays(ctx, scene, grid, chunk, opts)?;
                out.hits.extend(r.hits);
                out.gpu_ms += r.gpu_ms;
                out.host_ms += r.host_ms;
                out.cut_rays += r.cut_rays;
            }
            return Ok(out);
        }
        self.trace(
            ctx,
            scene,
            grid,
            TraceJob::Camera {
                camera,
                width,
                height,
            },
            opts,
        )
    }

    /// Records a traversal of the rays in `rays` whose count the device wrote at word 1 of
    /// `work` (word 0 must be 0 when it runs: the persistent launch's counter), at most `capacity`
    /// of them, into `hits`. Nothing is read back: a ray the device's loop budget cuts comes back
    /// with the id `CUT`, for the caller to count.
    #[allow(clippy::too_many_arguments)]
    pub fn record_queue<'g>(
        &mut self,
        rec: &mut crate::vk::Recorder<'_>,
        ctx: &Context,
        scene: &GpuScene,
        grid: impl Into<Accel<'g>>,
        rays: &Buffer,
        hits: &Buffer,
        work: &Buffer,
        capacity: u32,
        opts: &TraceOptions,
    ) -> Result<()> {
        let grid = grid.into();
        let mut push = base_push(scene, grid);
        push.ray_count = capacity;
        let groups = launch_shape(ctx, opts, 1, capacity.max(1) as u64, &mut push);
        let kernel = self.kernel(ctx, grid.kind(), QUEUE, opts)?;
        let [b0, b1] = grid.bindings();
        rec.dispatch(
            kernel,
            &[b0, b1, rays, hits, work],
            bytemuck::bytes_of(&push),
            groups,
        )?;
        rec.barrier(&[hits]);
        Ok(())
    }

    pub fn trace_rays<'g>(
        &mut self,
        ctx: &Context,
        scene: &GpuScene,
        grid: impl Into<Accel<'g>>,
        rays: &[Ray],
        opts: &TraceOptions,
    ) -> Result<TraceResult> {
        self.trace(ctx, scene, grid, TraceJob::Rays(rays), opts)
    }

    pub fn trace<'g>(
        &mut self,
        ctx: &Context,
        scene: &GpuScene,
        grid: impl Into<Accel<'g>>,
        job: TraceJob,
        opts: &TraceOptions,
    ) -> Result<TraceResult> {
        let grid = grid.into();
        let start = Instant::now();
        let (source, count, mut push, rays_buf) = job_push(ctx, scene, grid, &job)?;
        if count == 0 {
            return Ok(TraceResult {
                hits: Vec::new(),
                gpu_ms: 0.0,
                host_ms: 0.0,
                cut_rays: 0,
            });
        }
        if count * 32 > ctx.max_binding_bytes() || count > u32::MAX as u64 {
            bail!("{count} rays in one launch exceed this device's storage binding limit; split them into batches");
        }
        let groups = launch_shape(ctx, opts, source, count, &mut push);
        let hits_buf = ctx.buffer("hits", count * 16, MemoryKind::Device)?;
        let work = ctx.buffer("ray counter", 8, MemoryKind::Device)?;
        let readback = ctx.buffer("hits readback", count * 16, MemoryKind::Readback)?;
        let mut timer = ctx.pass_timer(1)?;
        let kernel = self.kernel(ctx, grid.kind(), source, opts)?;
        let [b0, b1] = grid.bindings();
        let mut rec = ctx.recorder()?;
        rec.fill(&work, 0);
        rec.barrier(&[&work]);
        rec.pass(&mut timer, "traverse", |r| {
            r.dispatch(
                kernel,
                &[b0, b1, &rays_buf, &hits_buf, &work],
                bytemuck::bytes_of(&push),
                groups,
            )?;
            r.barrier(&[&hits_buf]);
            Ok(())
        })?;
        rec.copy(&hits_buf, &readback, 0, 0, count * 16);
        rec.host_barrier(&[&readback]);
        rec.submit_and_wait()?;
        let gpu_ms = timer.times()?[0].ms;
        let mut hits: Vec<Hit> = bytemuck::pod_collect_to_vec(readback.mapped()?);
        let cut_rays = finish_cut(ctx, scene, grid, &job, opts, &mut hits)?;
        Ok(TraceResult {
            hits,
            gpu_ms,
            host_ms: start.elapsed().as_secs_f64() * 1e3,
            cut_rays,
        })
    }
}

/// Push constants with the scene's and the structure's addresses and nothing else set.
fn base_push(scene: &GpuScene, grid: Accel<'_>) -> Push {
    Push {
        eye: [0.0; 4],
        corner: [0.0; 4],
        du: [0.0; 4],
        dv: [0.0; 4],
        width: 0,
        height: 0,
        ray_count: 0,
        row_pitch: 0,
        rounds: 0,
        cam_tmin: 0.0,
        cam_tmax: f32::INFINITY,
        _pad: 0,
        verts: grid.verts(scene),
        indices: scene.indices.shader_address(),
        refs: grid.refs().shader_address(),
    }
}

/// The job's ray source (0 camera, 1 ray buffer), ray count, push constants and ray buffer.
fn job_push(
    ctx: &Context,
    scene: &GpuScene,
    grid: Accel<'_>,
    job: &TraceJob<'_>,
) -> Result<(u32, u64, Push, Buffer)> {
    let mut push = base_push(scene, grid);
    Ok(match *job {
        TraceJob::Camera {
            camera,
            width,
            height,
        } => {
            if width == 0 || height == 0 {
                bail!("image size {width}x{height} is empty");
            }
            let b = camera.basis(width, height);
            push.eye = b.eye.extend(0.0).to_array();
            push.corner = b.corner.extend(0.0).to_array();
            push.du = b.du.extend(0.0).to_array();
            push.dv = b.dv.extend(0.0).to_array();
            (push.width, push.height, push.row_pitch) = (width, height, width);
            let none = ctx.buffer("no rays", 16, MemoryKind::Device)?;
            (0, width as u64 * height as u64, push, none)
        }
        TraceJob::Rays(rays) => {
            push.ray_count = rays.len() as u32;
            let buf = ctx.upload("rays", bytemuck::cast_slice(rays))?;
            (1, rays.len() as u64, push, buf)
        }
    })
}

/// Subgroups the persistent launch starts by default, whatever its workgroup shape: about twice
/// what an H100 holds at once at the traversal kernels' 128 registers (132 SMs x 16). A fixed
/// count of 1,024 workgroups gave 8x4 workgroups an eighth of 16x16 ones' subgroups: 1,024 traced
/// 30-45% slower than 4,096 on the H100, 2,048 (the default 8x8) 1-3% (docs/results.md §26).
pub const PERSISTENT_SUBGROUPS: u64 = 4096;

/// Workgroups to launch for `count` rays, setting the row pitch (plain launch over a ray buffer)
/// or the rounds per subgroup (persistent launch) in `push`.
fn launch_shape(
    ctx: &Context,
    opts: &TraceOptions,
    source: u32,
    count: u64,
    push: &mut Push,
) -> [u32; 3] {
    let [wx, wy] = opts.workgroup;
    let max = ctx.info.max_workgroup_count;
    match (opts.mode, source) {
        (TraceMode::Subgroup, _) => {
            // Slots the kernel hands out (camera rays go in whole 8x8 tiles).
            let slots = if source == 0 {
                (push.width.div_ceil(8) * push.height.div_ceil(8)) as u64 * 64
            } else {
                count
            };
            // llvmpipe (a CPU device) runs workgroups one after another and ends a shader
            // invocation's loops after 65535 iterations in total, so there each subgroup takes
            // one batch only and as many groups run as the rays need. (One workgroup whose
            // subgroups took 4,096 batches each came back with 40 of 262,144 rays wrongly missed,
            // not cut: llvmpipe's one count of loop iterations per invocation passed its limit
            // before the loop budget did. The budget's count of a subgroup's iterations is exact
            // for one walk but not for every loop; plausibly its shortfall, a fraction of an
            // iteration per ray, added up over thousands of rays.)
            let rounds: u64 = if ctx.info.kind == crate::vk::DeviceKind::Cpu {
                1
            } else {
                u32::MAX as u64
            };
            let wg = (wx * wy) as u64;
            let needed = slots.div_ceil(wg * rounds);
            let width = opts.subgroup_size.unwrap_or(ctx.info.subgroup_size).max(1) as u64;
            let wanted = match opts.persistent_groups {
                0 => (PERSISTENT_SUBGROUPS * width).div_ceil(wg),
                n => n as u64,
            };
            let groups = wanted.max(needed).clamp(1, max[0] as u64);
            // Every slot must be taken: raise the rounds if the group count hit the limit.
            push.rounds = rounds.max(slots.div_ceil(groups * wg)).min(u32::MAX as u64) as u32;
            [groups as u32, 1, 1]
        }
        (TraceMode::Plain, 0) => [push.width.div_ceil(wx), push.height.div_ceil(wy), 1],
        (TraceMode::Plain, _) => {
            // A near-square virtual image over the ray list (the driver peer's launch lays the
            // same image over it).
            let (side, _) = crate::ray::list_image(count);
            let gx = side.div_ceil(wx).clamp(1, max[0]);
            push.row_pitch = gx * wx;
            [gx, (count as u32).div_ceil(push.row_pitch).div_ceil(wy), 1]
        }
    }
}

/// A count from the environment (0 where unset or not a number).
fn env_u32(name: &str) -> u32 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Triangle tests per loop iteration of the two-level and irregular grids' one loop
/// (`GRIDRAY_TEST_CHUNK`; 0, the default: a leaf cell's whole list in the iteration that enters
/// it). The same tests and hits either way.
pub fn test_chunk() -> u32 {
    static N: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
    *N.get_or_init(|| env_u32("GRIDRAY_TEST_CHUNK"))
}

/// Whether, and from which imbalance, the lanes of a subgroup share their triangle tests in the
/// two-level and irregular grids' one loop (`GRIDRAY_SHARED_TESTS=k`: where the longest list is
/// at least k times the rounds that sharing takes; 1 shares whenever the whole subgroup is in
/// the loop; 0 never). The same tests and hits either way.
pub fn shared_tests() -> u32 {
    static N: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
    *N.get_or_init(|| env_u32("GRIDRAY_SHARED_TESTS"))
}

/// Whether a list's tests load the next reference while testing the current one: with the
/// triangles copied per triangle, where it was measured (on the H200, beside the cell copies, bench
/// sets -0.6% to +3.1%, 22 of 24 faster; docs/results.md §31), unless
/// `GRIDRAY_PREFETCH_REFS=0|1` says otherwise. The same tests and hits either way.
pub fn prefetch_refs(triangles: TriLayout) -> bool {
    match crate::grid::stages::env_switch("GRIDRAY_PREFETCH_REFS") {
        Some(false) => false,
        Some(true) => triangles != TriLayout::ByReference,
        None => triangles == TriLayout::ByTriangle,
    }
}

/// Measurement only (`GRIDRAY_PROBE=1`): every ray stops after its start (box clip, origin move,
/// shear setup) and comes back a miss, so `bench` times the per-ray cost outside the walk. The
/// hits are wrong by design; never set for answers.
pub fn probe() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var("GRIDRAY_PROBE").is_ok_and(|v| v == "1"))
}

/// Whether the two-level and irregular walks run both levels in one loop (`GRIDRAY_FLAT_WALK=0`
/// nests the leaf walk in the top-level walk instead, to measure it; the hits are the same).
pub fn flat_walk() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var("GRIDRAY_FLAT_WALK").map_or(true, |v| v != "0"))
}
