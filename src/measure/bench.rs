//! The bench experiment (the paper's Table 2 and beyond), per scene: grid statistics, every build
//! stage (median, min, max), traversal of the inside, outside and random ray sets, the CPU mirror
//! on the same work with its agreement, and with peers every other backend on the same rays, each
//! judged against the float64 reference.

use super::raysets::bench_sets;
use super::runner::{measure, BackendResult, Judged, Measured, Plan};
use super::stats::{work_sample, StageStat, Stat, WorkStats};
use crate::backend::{self, BackendKind, BackendOptions, Gpu, Structure};
use crate::ray::Hit;
use crate::scene::Scene;
use crate::traverse::{Intersector, TraceMode};
use anyhow::Result;
use serde::Serialize;

/// What one bench run measures.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Rays per set: a `w` x `h` image (and as many random rays).
    pub size: [u32; 2],
    pub runs: u32,
    pub mode: TraceMode,
    pub workgroup: [u32; 2],
    /// Also run the CPU mirror.
    pub cpu: bool,
    /// Also run Embree and the driver's pipeline, and judge every backend.
    pub peers: bool,
    pub reference_rays: usize,
    pub seed: u64,
    /// gridray's structures: the first is detailed (stages, ray sets, CPU mirror); with peers,
    /// every one is a row of the peers table.
    pub structures: Vec<Structure>,
    /// Top and leaf densities of the two-level grid.
    pub structure_options: BackendOptions,
}

#[derive(Serialize, Clone, Debug)]
pub struct RaySetResult {
    pub name: &'static str,
    pub rays: usize,
    pub gpu: Stat,
    pub gpu_mrays_per_s: f64,
    pub host_ms: f64,
    pub hits: usize,
    /// Fraction of rays on which GPU and CPU agree (hit or miss, and t within 1e-5).
    pub agreement: Option<f64>,
    pub cpu_ms: Option<f64>,
    pub cpu_mrays_per_s: Option<f64>,
    /// Cells visited and triangle tests per ray, counted on the CPU mirror (with the mirror).
    pub work: Option<WorkStats>,
}

#[derive(Serialize, Clone, Debug)]
pub struct SceneResult {
    pub scene: String,
    pub triangles: usize,
    /// The structure the build stages and ray sets are of.
    pub structure: Structure,
    /// Resolution of the grid (of the two-level grid's top level).
    pub grid: [u32; 3],
    pub references: u64,
    /// Spanning triangles the structure tests for every ray instead of listing them in cells.
    pub spanning: u32,
    pub structure_bytes: u64,
    pub stages: Vec<StageStat>,
    pub build: Stat,
    pub build_host_ms: f64,
    pub cpu_build: Option<Stat>,
    pub ray_sets: Vec<RaySetResult>,
    /// With peers: gridray's GPU and CPU backends, Embree and the driver's pipeline on the same
    /// rays, each judged against the float64 reference.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub peers: Vec<BackendResult>,
}

fn agreement(a: &[Hit], b: &[Hit]) -> f64 {
    let same = a
        .iter()
        .zip(b)
        .filter(|(x, y)| {
            x.is_hit() == y.is_hit()
                && (!x.is_hit() || (x.t - y.t).abs() <= 1e-5 * x.t.abs().max(y.t.abs()))
        })
        .count();
    same as f64 / a.len().max(1) as f64
}

/// A peer backend measured, or its row saying why it is unavailable.
fn peer(
    kind: BackendKind,
    intersector: Intersector,
    ctx: (&Scene, &Gpu, &[super::RaySet]),
    plan: &mut Plan<'_>,
    judged: &Judged<'_>,
) -> Result<BackendResult> {
    let (scene, gpu, sets) = ctx;
    let label = match (kind, intersector) {
        (BackendKind::Embree, Intersector::Watertight) => "embree-robust",
        _ => backend::name(kind),
    };
    if let Some(e) = backend::unavailable(kind, Some(gpu)) {
        return Ok(BackendResult::unavailable(label, e.to_string()));
    }
    let opts = BackendOptions {
        intersector,
        ..Default::default()
    };
    let mut b = backend::create(kind, scene, Some(gpu), &opts)?;
    Ok(measure(b.as_mut(), sets, plan, Some(judged))?.result)
}

/// Judges a measured backend's hits after the fact (gridray's own rows, measured before the
/// reference existed).
fn judge(m: &Measured, sets: &[super::RaySet], judged: &Judged<'_>) -> BackendResult {
    let mut r = m.result.clone();
    for (k, s) in r.sets.iter_mut().enumerate() {
        s.accuracy = Some(judged.references[k].evaluate(judged.scene, &sets[k].rays, &m.hits[k]));
    }
    r
}

/// Measures one scene.
pub fn run_scene(
    gpu: &Gpu,
    scene: &Scene,
    o: &BenchOptions,
    plan: &mut Plan<'_>,
) -> Result<SceneResult> {
    let sets = bench_sets(scene, o.size[0], o.size[1], o.seed);
    let ours_opts = |structure| BackendOptions {
        structure,
        trace: BackendOptions::launch(o.mode, o.workgroup).trace,
        ..o.structure_options.clone()
    };
    let first = o.structures.first().copied().unwrap_or_default();
    let mut ours = backend::create(BackendKind::Gpu, scene, Some(gpu), &ours_opts(first))?;
    let g = measure(ours.as_mut(), &sets, plan, None)?;
    let params = ours.grid_params().expect("a grid backend");
    // gridray's other structures right after the first, on the same warm GPU. Measured after the
    // CPU mirror and the float64 reference (seconds of host work), the two-level grid's stages
    // came out 2.5-3.5x slower than `build` gives on the H100 (docs/structures.md).
    let mut others = Vec::new();
    if o.peers {
        for &s in o.structures.iter().skip(1) {
            let mut b = backend::create(BackendKind::Gpu, scene, Some(gpu), &ours_opts(s))?;
            others.push(measure(b.as_mut(), &sets, plan, None)?);
        }
    }
    // The CPU mirror walks the cells of the GPU's grid, so that the two trace the same cells.
    let c = if o.cpu {
        let opts = BackendOptions {
            grid_params: Some(params),
            ..ours_opts(first)
        };
        let mut cpu = backend::create(BackendKind::Cpu, scene, Some(gpu), &opts)?;
        let m = measure(cpu.as_mut(), &sets, plan, None)?;
        let work: Vec<Option<WorkStats>> = sets
            .iter()
            .map(|s| {
                cpu.work(&work_sample(&s.rays))
                    .map(|w| WorkStats::of(&w, gpu.ctx.info.subgroup_size))
            })
            .collect();
        Some((m, work))
    } else {
        None
    };
    let (c, work) = match c {
        Some((m, w)) => (Some(m), w),
        None => (None, vec![None; sets.len()]),
    };
    let mut peers = Vec::new();
    if o.peers {
        let judged = Judged::new(scene, &sets, o.reference_rays);
        peers.push(judge(&g, &sets, &judged));
        peers.extend(c.as_ref().map(|c| judge(c, &sets, &judged)));
        peers.extend(others.iter().map(|m| judge(m, &sets, &judged)));
        // The GPU peer first: measured right after Embree, the driver's acceleration-structure
        // builds came out up to 4x slower (docs/peers.md).
        let ctx = (scene, gpu, sets.as_slice());
        let khr = peer(
            BackendKind::KhrRt,
            Intersector::Watertight,
            ctx,
            plan,
            &judged,
        )?;
        peers.push(peer(
            BackendKind::Embree,
            Intersector::Mt,
            ctx,
            plan,
            &judged,
        )?);
        peers.push(peer(
            BackendKind::Embree,
            Intersector::Watertight,
            ctx,
            plan,
            &judged,
        )?);
        peers.push(khr);
    }
    let ray_sets = g
        .result
        .sets
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let cpu = c.as_ref().map(|c| &c.result.sets[k]);
            RaySetResult {
                name: s.name,
                rays: s.rays,
                gpu: s.ms,
                gpu_mrays_per_s: s.mrays_per_s,
                host_ms: s.host_ms,
                hits: s.hits,
                agreement: c.as_ref().map(|c| agreement(&g.hits[k], &c.hits[k])),
                cpu_ms: cpu.map(|x| x.ms.median_ms),
                cpu_mrays_per_s: cpu.map(|x| x.mrays_per_s),
                work: work[k],
            }
        })
        .collect();
    Ok(SceneResult {
        scene: scene.name.clone(),
        triangles: scene.triangle_count(),
        structure: first,
        grid: [params.res[0], params.res[1], params.res[2]],
        references: params.total_refs(),
        spanning: params.spanning(),
        structure_bytes: g.result.memory_bytes.unwrap_or(0),
        stages: g.result.stages.clone(),
        build: g.result.build.unwrap_or_default(),
        build_host_ms: g.result.build_host_ms.unwrap_or(0.0),
        cpu_build: c.as_ref().and_then(|c| c.result.build),
        ray_sets,
        peers,
    })
}
