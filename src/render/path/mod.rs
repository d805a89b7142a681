//! The wavefront path tracer: every stage its own compute pipeline and timed pass, per sample
//!
//! - camera: one stratified, jittered ray per pixel and a fresh path;
//! - then per bounce: extend (closest hit through gridray's traversal kernel, over a queue whose
//!   length the device wrote), shade (emission, a light sample as a shadow ray, the BSDF sample
//!   for the next ray, Russian roulette), shadow (any hit through the traversal kernel), compact
//!   (unoccluded shadow rays add their light; the live paths are scanned with the library's GPU
//!   scan and moved to the other queue);
//! - accumulate: the sample's radiance added to each pixel's sum.
//!
//! One submission per sample; nothing is read back between passes. Shader features (materials,
//! smooth normals, emitters, glass) are specialization constants, and their buffers exist only
//! where the scene needs them.

mod frame;
mod kernels;
mod shading;

pub use shading::{oct_encode, ShadingData};

use crate::backend::gpu_grid::GpuGridBackend;
use crate::backend::Backend as _;
use crate::scene::{Camera, Scene};
use crate::vk::{Buffer, Context, MemoryKind};
use anyhow::{bail, Result};
use frame::{FrameBlock, PassPush};
use kernels::{Features, PathKernels};
use serde::Serialize;

/// What the renderer computes per pixel (`--shade`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ShadeMode {
    /// Path tracing with next-event estimation and MIS.
    #[default]
    Path,
    /// Emission and direct light only (one bounce).
    Direct,
    /// Ambient occlusion within a tenth of the scene's extent.
    Ao,
    /// The shading normal as a colour.
    Normals,
}

impl ShadeMode {
    fn spec(self) -> u32 {
        match self {
            ShadeMode::Path => 0,
            ShadeMode::Direct => 1,
            ShadeMode::Ao => 2,
            ShadeMode::Normals => 3,
        }
    }
}

/// Light from outside the scene, used where the scene has no emitters of its own.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Environment {
    pub zenith: [f32; 3],
    pub horizon: [f32; 3],
    pub ground: [f32; 3],
    /// Towards the sun (normalised by the renderer).
    pub sun_dir: [f32; 3],
    pub sun_rgb: [f32; 3],
    /// Angular radius of the sun, degrees.
    pub sun_degrees: f32,
}

impl Environment {
    /// A uniform sky of radiance `l` and no sun (the furnace tests' environment).
    pub fn uniform(l: f32) -> Self {
        Environment {
            zenith: [l; 3],
            horizon: [l; 3],
            ground: [l; 3],
            sun_dir: [0.0, 1.0, 0.0],
            sun_rgb: [0.0; 3],
            sun_degrees: 0.5,
        }
    }
}

impl Default for Environment {
    fn default() -> Self {
        Environment {
            zenith: [0.25, 0.45, 0.95],
            horizon: [0.85, 0.9, 1.0],
            ground: [0.3, 0.28, 0.25],
            sun_dir: [0.35, 0.8, 0.45],
            sun_rgb: [25000.0, 23500.0, 21000.0],
            sun_degrees: 0.27,
        }
    }
}

#[derive(Clone, Debug)]
pub struct PathOptions {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    /// Surface interactions a path may scatter at.
    pub bounces: u32,
    /// Russian roulette from this bounce on.
    pub rr_start: u32,
    pub seed: u32,
    pub mode: ShadeMode,
    /// Next-event estimation with MIS (off: pure path tracing, for tests).
    pub nee: bool,
    pub environment: Environment,
}

impl Default for PathOptions {
    fn default() -> Self {
        PathOptions {
            width: 512,
            height: 512,
            spp: 16,
            bounces: 8,
            rr_start: 3,
            seed: 1,
            mode: ShadeMode::Path,
            nee: true,
            environment: Environment::default(),
        }
    }
}

/// GPU milliseconds of one pass, summed over samples (and, for per-bounce passes, per bounce).
#[derive(Clone, Debug, Serialize)]
pub struct PassTotal {
    pub name: &'static str,
    /// The bounce (hit index) for extend, shade, shadow and compact; absent for the others.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bounce: Option<u32>,
    pub ms: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct RenderReport {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub bounces: u32,
    pub mode: ShadeMode,
    pub seed: u32,
    pub passes: Vec<PassTotal>,
    /// GPU ms of the whole frame (every pass of every sample).
    pub frame_ms: f64,
    /// Host wall time of the frame, less the clock settling before its first sample.
    pub host_ms: f64,
    pub camera_rays: u64,
    pub extension_rays: u64,
    pub shadow_rays: u64,
    /// Mrays/s of each kind: its rays over the GPU time of the passes that trace them.
    pub camera_mrays_per_s: f64,
    pub extension_mrays_per_s: f64,
    pub shadow_mrays_per_s: f64,
    /// Rays the device's loop budget cut (answered as misses or as occluded); 0 on GPUs.
    pub cut_rays: u64,
    /// (name, bytes) of every buffer the renderer made.
    pub buffers: Vec<(&'static str, u64)>,
    pub emitters: u32,
}

/// A rendered image: linear RGB radiance per pixel, rows from the top.
pub struct RenderedImage {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<[f32; 3]>,
    pub report: RenderReport,
}

/// The frame's working buffers, sized for one path per pixel.
struct Queues {
    rays: [Buffer; 2],
    paths: [Buffer; 2],
    hits: Buffer,
    shadow_rays: Buffer,
    shadow_hits: Buffer,
    shadow_rgb: Buffer,
    sample_rgb: Buffer,
    accum: Buffer,
    scan: Buffer,
    stats: Buffer,
    work: Buffer,
    shadow_work: Buffer,
}

impl Queues {
    fn new(ctx: &Context, capacity: u64, pixels: u64, bounces: u32) -> Result<Self> {
        let b = |name: &str, bytes: u64| ctx.buffer(name, bytes, MemoryKind::Device);
        Ok(Queues {
            rays: [
                b("path rays", capacity * 32)?,
                b("path rays", capacity * 32)?,
            ],
            paths: [b("paths", capacity * 32)?, b("paths", capacity * 32)?],
            hits: b("path hits", capacity * 16)?,
            shadow_rays: b("shadow rays", capacity * 32)?,
            shadow_hits: b("shadow hits", capacity * 16)?,
            shadow_rgb: b("shadow light", capacity * 16)?,
            sample_rgb: b("sample radiance", pixels * 16)?,
            accum: b("accumulated radiance", pixels * 16)?,
            scan: b("live paths (scanned)", (capacity + 1) * 4)?,
            stats: b("ray counts", (4 + bounces as u64 + 2) * 4)?,
            work: b("path queue counter", 8)?,
            shadow_work: b("shadow queue counter", 8)?,
        })
    }

    fn list(&self) -> Vec<(&'static str, u64)> {
        vec![
            ("path rays (2 queues)", self.rays[0].size * 2),
            ("paths (2 queues)", self.paths[0].size * 2),
            ("path hits", self.hits.size),
            ("shadow rays", self.shadow_rays.size),
            ("shadow hits", self.shadow_hits.size),
            ("shadow light", self.shadow_rgb.size),
            ("sample radiance", self.sample_rgb.size),
            ("accumulated radiance", self.accum.size),
            ("live paths (scanned)", self.scan.size),
        ]
    }
}

/// Renders `scene` (already built into `backend`) from `camera`.
pub fn render_path(
    ctx: &Context,
    backend: &mut GpuGridBackend<'_>,
    scene: &Scene,
    camera: &Camera,
    opts: &PathOptions,
    mut progress: impl FnMut(u32),
) -> Result<RenderedImage> {
    let start = std::time::Instant::now();
    camera.check()?;
    let (w, h) = (opts.width, opts.height);
    if w == 0 || h == 0 || opts.spp == 0 {
        bail!(
            "image size {w}x{h} with {} samples per pixel renders nothing",
            opts.spp
        );
    }
    let pixels = w as u64 * h as u64;
    if pixels >= u32::MAX as u64 {
        bail!("{w}x{h} pixels are more than one frame holds");
    }
    // One path per pixel in a queue; an image whose queue would pass one storage binding (the
    // traversal kernel binds the rays and hits) goes in tiles of pixels.
    let capacity = pixels.min((ctx.max_binding_bytes() / 32).max(1)) as u32;
    let bounces = match opts.mode {
        ShadeMode::Path => opts.bounces,
        ShadeMode::Direct => 1,
        ShadeMode::Ao | ShadeMode::Normals => 0,
    };
    let shading = ShadingData::upload(ctx, scene)?;
    let q = Queues::new(ctx, capacity as u64, pixels, bounces)?;
    let features = Features {
        mode: opts.mode.spec(),
        materials: shading.materials.is_some(),
        smooth: shading.normals.is_some(),
        emitters: shading.lights.is_some(),
        dielectric: shading.has_dielectric,
        nee: opts.nee,
        textures: shading.texels.is_some(),
    };
    let kernels = PathKernels::new(ctx, features)?;
    let frame = frame_block(scene, camera, opts, bounces, &shading, &q, backend)?;
    let frame_buf = ctx.upload("frame block", bytemuck::bytes_of(&frame))?;
    let scan_scratch = backend.scanner().scratch(ctx, capacity + 1)?;
    let stats_back = ctx.buffer("ray counts readback", q.stats.size, MemoryKind::Readback)?;
    let mut rec = ctx.recorder()?;
    rec.fill(&q.accum, 0);
    rec.fill(&q.sample_rgb, 0);
    rec.fill(&q.stats, 0);
    rec.barrier(&[&q.accum, &q.sample_rgb, &q.stats]);
    rec.submit_and_wait()?;
    let mut totals: Vec<PassTotal> = Vec::new();
    let (mut extension, mut camera_rays, mut shadow_rays, mut cut_rays) = (0u64, 0u64, 0u64, 0u64);
    let shadows = opts.mode != ShadeMode::Normals;
    let tiles: Vec<(u32, u32)> = (0..pixels)
        .step_by(capacity as usize)
        .map(|o| (o as u32, (pixels - o).min(capacity as u64) as u32))
        .collect();
    let mut settle_ms = 0.0;
    for s in 0..opts.spp {
        let mut timer = ctx.pass_timer(tiles.len() as u32 * (1 + 4 * (bounces + 1)) + 1)?;
        let mut rec = ctx.recorder()?;
        rec.fill(&q.stats, 0);
        rec.barrier(&[&q.stats]);
        for &(offset, count) in &tiles {
            record_tile(
                &mut rec,
                &mut timer,
                backend,
                &kernels,
                &q,
                &frame_buf,
                &scan_scratch,
                Tile {
                    sample: s,
                    offset,
                    count,
                    capacity,
                    bounces,
                    shadows,
                },
            )?;
        }
        rec.pass(&mut timer, "accumulate", |r| {
            let push = PassPush {
                sample_index: s,
                capacity,
                ..Default::default()
            };
            kernels.accumulate.run(r, &frame_buf, &push, pixels as u32)
        })?;
        rec.copy(&q.stats, &stats_back, 0, 0, q.stats.size);
        rec.host_barrier(&[&stats_back]);
        if s == 0 {
            // The GPU idled while the host created the kernels (recording the first sample made
            // the traversal kernels, which a driver compiles where its cache lacks them) and may
            // have lowered its clocks: on the H100 seconds of such host work took the SM clock
            // to 345 MHz and the frame was timed up to 4x slow (docs/results.md §28). The clocks
            // are brought up before the first timed sample (nothing on CPU devices).
            settle_ms = crate::measure::clock::ClockSettler::new(ctx)?
                .settle_after_idle(ctx)?
                .wall_ms;
        }
        rec.submit_and_wait()?;
        let stats: Vec<u32> = bytemuck::pod_collect_to_vec(stats_back.mapped()?);
        cut_rays += stats[0] as u64;
        shadow_rays += stats[1] as u64;
        camera_rays += stats[2] as u64;
        extension += stats[3..3 + bounces as usize]
            .iter()
            .map(|&n| n as u64)
            .sum::<u64>();
        add_times(&mut totals, &timer.times()?);
        progress(s + 1);
    }
    backend.finish()?;
    let accum: Vec<[f32; 4]> = ctx.read_pod(&q.accum)?;
    let inv = 1.0 / opts.spp as f32;
    let rgb = accum
        .iter()
        .take(pixels as usize)
        .map(|a| [a[0] * inv, a[1] * inv, a[2] * inv])
        .collect();
    let ms_of = |names: &[&str]| {
        totals
            .iter()
            .filter(|t| names.contains(&t.name))
            .map(|t| t.ms)
            .sum::<f64>()
    };
    let per_kind = |rays: u64, names: &[&str], bounce_filter: &dyn Fn(Option<u32>) -> bool| {
        let ms: f64 = totals
            .iter()
            .filter(|t| names.contains(&t.name) && bounce_filter(t.bounce))
            .map(|t| t.ms)
            .sum();
        crate::measure::stats::mrays_per_s(rays as usize, ms)
    };
    let mut buffers = q.list();
    buffers.extend(shading.buffers());
    let report = RenderReport {
        width: w,
        height: h,
        spp: opts.spp,
        bounces,
        mode: opts.mode,
        seed: opts.seed,
        frame_ms: ms_of(&[
            "camera",
            "extend",
            "shade",
            "shadow",
            "compact",
            "accumulate",
        ]),
        host_ms: start.elapsed().as_secs_f64() * 1e3 - settle_ms,
        camera_mrays_per_s: per_kind(camera_rays, &["extend"], &|b| b == Some(0)),
        extension_mrays_per_s: per_kind(extension, &["extend"], &|b| b.is_some_and(|b| b > 0)),
        shadow_mrays_per_s: per_kind(shadow_rays, &["shadow"], &|_| true),
        camera_rays,
        extension_rays: extension,
        shadow_rays,
        cut_rays,
        passes: totals,
        buffers,
        emitters: shading.light_count,
    };
    Ok(RenderedImage {
        width: w,
        height: h,
        rgb,
        report,
    })
}

/// One tile of one sample: its pixels and the queue it runs in.
struct Tile {
    sample: u32,
    offset: u32,
    count: u32,
    capacity: u32,
    bounces: u32,
    shadows: bool,
}

/// Records a tile's passes: camera, then per bounce extend, shade, shadow and compact (the last
/// bounce only extends and shades: its paths end there).
#[allow(clippy::too_many_arguments)]
fn record_tile(
    rec: &mut crate::vk::Recorder<'_>,
    timer: &mut crate::vk::PassTimer,
    backend: &mut GpuGridBackend<'_>,
    kernels: &PathKernels,
    q: &Queues,
    frame: &Buffer,
    scan_scratch: &crate::prims::ScanScratch,
    t: Tile,
) -> Result<()> {
    let push = |bounce: u32, cur: usize| PassPush {
        sample_index: t.sample,
        bounce,
        cur: cur as u32,
        capacity: t.capacity,
        offset: t.offset,
        count: t.count,
        _pad: [0; 2],
    };
    let cap = t.capacity;
    rec.pass(timer, "camera", |r| {
        kernels.camera.run(r, frame, &push(0, 0), t.count)
    })?;
    let mut cur = 0usize;
    for b in 0..=t.bounces {
        rec.pass(timer, "extend", |r| {
            backend.record_queue(r, &q.rays[cur], &q.hits, &q.work, cap, false)
        })?;
        rec.pass(timer, "shade", |r| {
            kernels.shade.run(r, frame, &push(b, cur), cap)
        })?;
        // The last bounce's shading adds emission only, except the single bounce of ambient
        // occlusion, whose shadow rays are the image.
        let last = b == t.bounces;
        if last && !(t.shadows && t.bounces == 0) {
            break;
        }
        if t.shadows {
            rec.pass(timer, "shadow", |r| {
                backend.record_queue(r, &q.shadow_rays, &q.shadow_hits, &q.shadow_work, cap, true)
            })?;
        }
        rec.pass(timer, "compact", |r| {
            kernels.connect.run(r, frame, &push(b, cur), cap + 1)?;
            if !last {
                backend
                    .scanner()
                    .record(r, &q.scan, cap + 1, scan_scratch)?;
                kernels.scatter.run(r, frame, &push(b, cur), cap)?;
            }
            Ok(())
        })?;
        if last {
            break;
        }
        cur = 1 - cur;
    }
    Ok(())
}

/// Adds one sample's pass times: per-bounce passes keyed by their bounce (their order within the
/// sample gives it), the others by name.
fn add_times(totals: &mut Vec<PassTotal>, times: &[crate::vk::PassTime]) {
    let mut bounce = 0u32;
    for t in times {
        if t.name == "camera" {
            bounce = 0;
        }
        let b = match t.name {
            "extend" => {
                let b = bounce;
                bounce += 1;
                Some(b)
            }
            "shade" | "shadow" | "compact" => Some(bounce.saturating_sub(1)),
            _ => None,
        };
        match totals
            .iter_mut()
            .find(|x| x.name == t.name && x.bounce == b)
        {
            Some(x) => x.ms += t.ms,
            None => totals.push(PassTotal {
                name: t.name,
                bounce: b,
                ms: t.ms,
            }),
        }
    }
}

fn frame_block(
    scene: &Scene,
    camera: &Camera,
    opts: &PathOptions,
    bounces: u32,
    shading: &ShadingData,
    q: &Queues,
    backend: &GpuGridBackend<'_>,
) -> Result<FrameBlock> {
    let basis = camera.basis(opts.width, opts.height);
    let (lo, hi) = scene.bounds();
    let extent = (hi - lo).max_element().max(1e-30);
    let magnitude = lo.abs().max(hi.abs()).max_element();
    let env = &opts.environment;
    let sun = glam::Vec3::from(env.sun_dir).normalize_or(glam::Vec3::Y);
    let v4 = |v: glam::Vec3, w: f32| v.extend(w).to_array();
    let c4 = |c: [f32; 3]| [c[0], c[1], c[2], 0.0];
    let addr = |b: &Option<Buffer>| b.as_ref().map(|b| b.shader_address()).unwrap_or([0, 0]);
    let gs = backend.gpu_scene();
    Ok(FrameBlock {
        eye: v4(basis.eye, 0.0),
        corner: v4(basis.corner, 0.0),
        du: v4(basis.du, 0.0),
        dv: v4(basis.dv, 0.0),
        sky_zenith: c4(env.zenith),
        sky_horizon: c4(env.horizon),
        ground: c4(env.ground),
        sun_dir: v4(sun, env.sun_degrees.to_radians().cos()),
        sun_rgb: c4(env.sun_rgb),
        size: [opts.width, opts.height, opts.width * opts.height, opts.spp],
        cfg: [opts.seed, bounces, opts.rr_start, shading.light_count],
        // The ray offset covers rounding at the scene's magnitude and a little of its extent.
        scalars: [
            shading.total_power,
            1e-5 * extent + 4e-7 * magnitude,
            0.1 * extent,
            0.0,
        ],
        verts: gs.verts.shader_address(),
        indices: gs.indices.shader_address(),
        normals: addr(&shading.normals),
        mat_index: addr(&shading.mat_index),
        materials: addr(&shading.materials),
        lights: addr(&shading.lights),
        light_cdf: addr(&shading.light_cdf),
        texcoords: addr(&shading.texcoords),
        texels: addr(&shading.texels),
        rays: [q.rays[0].shader_address(), q.rays[1].shader_address()],
        paths: [q.paths[0].shader_address(), q.paths[1].shader_address()],
        hits: q.hits.shader_address(),
        shadow_rays: q.shadow_rays.shader_address(),
        shadow_hits: q.shadow_hits.shader_address(),
        shadow_rgb: q.shadow_rgb.shader_address(),
        sample_rgb: q.sample_rgb.shader_address(),
        accum: q.accum.shader_address(),
        scan: q.scan.shader_address(),
        stats: q.stats.shader_address(),
        work: q.work.shader_address(),
        shadow_work: q.shadow_work.shader_address(),
    })
}
