//! `gridray bench`: Table 2 of the paper and beyond. Per scene: grid statistics, every build stage
//! (median, min, max), traversal of primary rays from inside and from outside and of uniform random
//! rays, host wall times, agreement with the CPU mirror, the multi-threaded CPU version on the same
//! work, and each figure beside its target.

use super::args::BenchArgs;
use super::clock::ClockSettler;
use super::peers::{BackendResult, Judged};
use super::report::{after_warmup, median};
use crate::grid::{build_cpu, BuildOptions, GpuScene, STAGE_NAMES};
use crate::scene::cameras;
use crate::traverse::raygen::{camera_rays, random_rays};
use crate::traverse::{trace_cpu_all, Hit, Query, Ray, TraceOptions, Tracer};
use crate::vk::Context;
use anyhow::{bail, Context as _, Result};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Shared scenes looked for when none are named, relative to `--scene-dir`.
const SHARED: [&str; 6] = [
    "bunny/bunny.obj",
    "sponza/sponza.obj.gz",
    "sibenik/sibenik.obj.gz",
    "conference/conference.obj.gz",
    "dragon/dragon.obj.gz",
    "teapot/teapot.obj",
];

#[derive(Serialize, Clone, Copy)]
pub struct Stat {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

pub fn stat(v: &[f64]) -> Stat {
    Stat {
        median: median(v.to_vec()),
        min: v.iter().copied().fold(f64::INFINITY, f64::min),
        max: v.iter().copied().fold(0.0, f64::max),
    }
}

#[derive(Serialize)]
pub struct RaySetResult {
    pub name: &'static str,
    pub rays: usize,
    pub gpu_ms: Stat,
    pub gpu_mrays_per_s: f64,
    pub host_ms: f64,
    pub hits: usize,
    /// Fraction of rays on which GPU and CPU agree (hit or miss, and t within 1e-5).
    pub agreement: f64,
    pub cpu_ms: Option<f64>,
    pub cpu_mrays_per_s: Option<f64>,
}

#[derive(Serialize)]
pub struct SceneResult {
    pub scene: String,
    pub triangles: usize,
    pub grid: [u32; 3],
    pub references: u64,
    pub structure_bytes: u64,
    pub stages_ms: Vec<(&'static str, Stat)>,
    pub build_gpu_ms: Stat,
    pub build_host_ms: f64,
    pub cpu_build_ms: Option<f64>,
    pub ray_sets: Vec<RaySetResult>,
    /// With `--peers`: gridray's GPU and CPU backends, Embree and the driver's pipeline on the
    /// same rays, each judged against the float64 reference.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub peers: Vec<super::peers::BackendResult>,
}

/// Reference figures from the brief (an H200 that day for the GPU peers; Embree 3 on 16 and on 2
/// cores): (scene, driver RT inside/outside/random Mrays/s, driver BVH build ms, Embree-16
/// inside/outside/random, Embree-2 inside/outside/random).
type Peer = (
    &'static str,
    [f64; 3],
    f64,
    Option<[f64; 3]>,
    Option<[f64; 3]>,
);
const PEERS: [Peer; 3] = [
    (
        "conference",
        [3111.0, 7051.0, 1648.0],
        1.25,
        Some([52.0, 99.0, 48.0]),
        Some([9.1, 17.9, 6.5]),
    ),
    ("sponza", [2146.0, 5177.0, 1449.0], 0.58, None, None),
    ("bunny", [2849.0, 4978.0, 1482.0], 0.52, None, None),
];
/// Build-time targets on the H100/H200 (ms of GPU time).
const BUILD_TARGETS: [(&str, f64); 2] = [("conference", 0.3), ("dragon", 0.8)];

/// One ray set's timed GPU runs and hits, and the CPU version's, kept for `--peers`.
struct Traced {
    gpu_ms: Vec<f64>,
    gpu_hits: Vec<Hit>,
    cpu_ms: f64,
    cpu_hits: Vec<Hit>,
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

pub fn scene_list(a: &BenchArgs) -> Vec<String> {
    if !a.scenes.is_empty() {
        return a.scenes.clone();
    }
    let mut v = vec!["builtin".to_string()];
    for s in SHARED {
        let p = a.scene_dir.join(s);
        if p.exists() {
            v.push(p.display().to_string());
        } else {
            eprintln!(
                "gridray: skipping {s}: not found under {}",
                a.scene_dir.display()
            );
        }
    }
    v
}

pub fn run(a: &BenchArgs) -> Result<()> {
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let (ctx, kernels) = super::open_gpu_with(&a.gpu, 256, a.peers)?;
    let mut tracer = Tracer::default();
    let mut clock = ClockSettler::new(&ctx)?;
    let mut settles = 0u32;
    let mut settle = |clock: &mut ClockSettler| -> Result<()> {
        if clock.settle(&ctx)?.wall_ms > 0.0 {
            settles += 1;
        }
        Ok(())
    };
    let [w, h] = a.size;
    let opts = TraceOptions {
        workgroup: a.workgroup,
        mode: a.mode,
        ..Default::default()
    };
    let mut results = Vec::new();
    let bar = indicatif::ProgressBar::new(scene_list(a).len() as u64);
    for spec in scene_list(a) {
        bar.set_message(spec.clone());
        let scene = super::load_scene(Some(&spec))?;
        let gs = GpuScene::upload(&ctx, &scene)?;
        let mut grid = None;
        let mut cpu_builds = Vec::new();
        settle(&mut clock)?;
        let builds = after_warmup(a.runs, || {
            let (g, t) = kernels.build(&ctx, &gs, &BuildOptions::default())?;
            grid = Some(g);
            Ok(t)
        })?;
        let grid = grid.expect("built");
        let cpu_build_ms = (!a.no_cpu).then(|| {
            cpu_builds = (0..a.runs.min(3))
                .map(|_| {
                    let t = Instant::now();
                    let g = build_cpu(
                        &scene,
                        5.0,
                        crate::grid::DEFAULT_MAX_CELLS.min((ctx.max_binding_bytes() / 8) as u32),
                    );
                    std::hint::black_box(&g);
                    t.elapsed().as_secs_f64() * 1e3
                })
                .collect();
            median(cpu_builds.clone())
        });
        // The CPU mirror traces over the grid built from the GPU's parameters, so the two traverse
        // the same cells.
        let reference_grid = crate::grid::build_cpu_with(&scene, grid.params);
        let sets: [(&'static str, Vec<Ray>); 3] = [
            ("inside", camera_rays(&cameras::inside(&scene), w, h)),
            ("outside", camera_rays(&cameras::outside(&scene), w, h)),
            ("random", {
                let (lo, hi) = scene.bounds();
                random_rays(lo, hi, (w * h) as usize, 0.0, 0x1234_5678)
            }),
        ];
        let mut ray_sets = Vec::new();
        // Each set's GPU times and hits, and the CPU version's, for the peer comparison.
        let mut traced: Vec<Traced> = Vec::new();
        for (name, rays) in &sets {
            let (name, rays) = (*name, rays);
            let mut hits = Vec::new();
            settle(&mut clock)?;
            let (times, hosts): (Vec<f64>, Vec<f64>) = after_warmup(a.runs, || {
                let r = tracer.trace_rays(&ctx, &gs, &grid, rays, &opts)?;
                hits = r.hits;
                Ok((r.gpu_ms, r.host_ms))
            })?
            .into_iter()
            .unzip();
            let t0 = Instant::now();
            let cpu_hits = trace_cpu_all(&scene, &reference_grid, rays, Query::default());
            let cpu_ms = t0.elapsed().as_secs_f64() * 1e3;
            let g = stat(&times);
            ray_sets.push(RaySetResult {
                name,
                rays: rays.len(),
                gpu_ms: g,
                gpu_mrays_per_s: rays.len() as f64 / (g.median * 1e3),
                host_ms: median(hosts),
                hits: hits.iter().filter(|h| h.is_hit()).count(),
                agreement: agreement(&hits, &cpu_hits),
                cpu_ms: (!a.no_cpu).then_some(cpu_ms),
                cpu_mrays_per_s: (!a.no_cpu).then(|| rays.len() as f64 / (cpu_ms * 1e3)),
            });
            traced.push(Traced {
                gpu_ms: times,
                gpu_hits: hits,
                cpu_ms,
                cpu_hits,
            });
        }
        let peers = if a.peers {
            bar.set_message(format!("{spec}: peers"));
            let j = Judged::new(&scene, &sets, a.reference_rays);
            let gpu_builds: Vec<f64> = builds.iter().map(|b| b.gpu_total_ms).collect();
            let mut rows = vec![BackendResult::measured(
                "gridray",
                ctx.info.name.clone(),
                "GPU timestamps",
                &gpu_builds,
                Some(grid.memory_bytes()),
                (0..sets.len())
                    .map(|k| j.set(k, &traced[k].gpu_ms, &traced[k].gpu_hits))
                    .collect(),
            )];
            if !a.no_cpu {
                rows.push(BackendResult::measured(
                    "gridray-cpu",
                    format!("CPU, {} threads", rayon::current_num_threads()),
                    "host wall",
                    &cpu_builds,
                    None,
                    (0..sets.len())
                        .map(|k| j.set(k, &[traced[k].cpu_ms], &traced[k].cpu_hits))
                        .collect(),
                ));
            }
            // The GPU peer first: measured right after Embree, the driver's acceleration-structure
            // builds came out up to 4x slower (docs/peers.md).
            let khr = super::peers::khr_rt(&ctx, &gs, &j, a.runs, &mut clock)?;
            rows.push(super::peers::embree(&j, a.runs, false)?);
            rows.push(super::peers::embree(&j, a.runs, true)?);
            rows.push(khr);
            rows
        } else {
            Vec::new()
        };
        let stages_ms = (0..6)
            .map(|i| {
                (
                    STAGE_NAMES[i],
                    stat(&builds.iter().map(|b| b.stages_ms[i]).collect::<Vec<_>>()),
                )
            })
            .collect();
        results.push(SceneResult {
            scene: scene.name.clone(),
            triangles: scene.triangle_count(),
            grid: [grid.params.res[0], grid.params.res[1], grid.params.res[2]],
            references: grid.params.total_refs(),
            structure_bytes: grid.memory_bytes(),
            stages_ms,
            build_gpu_ms: stat(&builds.iter().map(|b| b.gpu_total_ms).collect::<Vec<_>>()),
            build_host_ms: median(builds.iter().map(|b| b.host_ms).collect()),
            cpu_build_ms,
            ray_sets,
            peers,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    ctx.check_validation()?;
    let mut md = markdown(&ctx, a, &results);
    if settles > 0 {
        md.push_str(&format!(
            "\nThe GPU was kept busy until its clocks settled before each of gridray's {settles} timed blocks, and before those of the driver's pipeline (src/cli/clock.rs).\n"
        ));
    }
    if a.peers {
        md.push_str(&super::peers::markdown(
            results
                .iter()
                .map(|r| (r.scene.as_str(), r.peers.as_slice())),
        ));
    }
    if let Some(p) = &a.markdown {
        write(p, &md)?;
    }
    if let Some(p) = &a.json {
        write(p, &serde_json::to_string_pretty(&results)?)?;
    }
    print!("{md}");
    Ok(())
}

fn write(p: &Path, text: &str) -> Result<()> {
    std::fs::write(p, text).with_context(|| format!("{}: cannot write", p.display()))
}

fn vs(value: f64, target: f64, higher_is_better: bool) -> String {
    let ratio = if higher_is_better {
        value / target
    } else {
        target / value
    };
    format!(
        "{} vs {} ({ratio:.2}x)",
        three_digits(value),
        three_digits(target)
    )
}

/// About three significant digits: 5528, 289, 12.3, 0.361.
fn three_digits(x: f64) -> String {
    match x.abs() {
        a if a >= 100.0 => format!("{x:.0}"),
        a if a >= 10.0 => format!("{x:.1}"),
        a if a >= 1.0 => format!("{x:.2}"),
        _ => format!("{x:.3}"),
    }
}

pub fn markdown(ctx: &Context, a: &BenchArgs, results: &[SceneResult]) -> String {
    let mut s = format!(
        "Device: {} ({} {}); {}x{} rays per set; medians of {} runs after a warm-up; CPU version on {} threads.\n\n",
        ctx.info.name, ctx.info.driver_name, ctx.info.driver_info, a.size[0], a.size[1], a.runs, rayon::current_num_threads()
    );
    s.push_str("| scene | triangles | grid | references | memory MiB | ");
    s.push_str(&STAGE_NAMES.map(|n| format!("{n} ms")).join(" | "));
    s.push_str(
        " | build ms (min-max) | host ms | CPU build ms | GPU/CPU build |\n|---|---|---|---|---|",
    );
    s.push_str(&"---|".repeat(6));
    s.push_str("---|---|---|---|\n");
    for r in results {
        let stages: Vec<String> = r
            .stages_ms
            .iter()
            .map(|(_, st)| format!("{:.4}", st.median))
            .collect();
        let cpu = r
            .cpu_build_ms
            .map(|c| format!("{c:.1}"))
            .unwrap_or_else(|| "-".into());
        let ratio = r
            .cpu_build_ms
            .map(|c| format!("{:.1}x", c / r.build_gpu_ms.median))
            .unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "| {} | {} | {}x{}x{} | {} | {:.2} | {} | {:.4} ({:.4}-{:.4}) | {:.2} | {cpu} | {ratio} |\n",
            r.scene, r.triangles, r.grid[0], r.grid[1], r.grid[2], r.references, r.structure_bytes as f64 / 1048576.0,
            stages.join(" | "), r.build_gpu_ms.median, r.build_gpu_ms.min, r.build_gpu_ms.max, r.build_host_ms
        ));
    }
    s.push_str("\n| scene | rays | GPU ms (min-max) | GPU Mrays/s | host ms | hits | GPU=CPU | CPU Mrays/s | GPU/CPU |\n|---|---|---|---|---|---|---|---|---|\n");
    for r in results {
        for set in &r.ray_sets {
            let cpu = set
                .cpu_mrays_per_s
                .map(|c| format!("{c:.2}"))
                .unwrap_or_else(|| "-".into());
            let ratio = set
                .cpu_mrays_per_s
                .map(|c| format!("{:.0}x", set.gpu_mrays_per_s / c))
                .unwrap_or_else(|| "-".into());
            s.push_str(&format!(
                "| {} | {} | {:.4} ({:.4}-{:.4}) | {:.1} | {:.2} | {} | {:.4}% | {cpu} | {ratio} |\n",
                r.scene, set.name, set.gpu_ms.median, set.gpu_ms.min, set.gpu_ms.max, set.gpu_mrays_per_s, set.host_ms, set.hits, 100.0 * set.agreement
            ));
        }
    }
    // The GPU targets are the driver pipeline's figures: measured in this run with --peers, else the
    // quoted H100/H200 ones, which only apply on such a GPU. The CPU version's target is half of
    // Embree's speed: measured in this run on the same cores with --peers, else quoted.
    let gpu = ctx.info.kind.contains("GPU");
    s.push_str(&format!(
        "\nTargets (figure vs target, and the ratio; above 1 is better; 'this run' = the peer measured beside gridray, 'quoted' = a figure from an earlier run on the GPU machine){}:\n\n| scene | figure | gridray vs target |\n|---|---|---|\n",
        if gpu { "" } else { "; quoted GPU targets are left out on this device" }
    ));
    for r in results {
        let measured = |backend: &str| {
            r.peers
                .iter()
                .find(|p| p.backend == backend && p.unavailable.is_none() && p.sets.len() == 3)
        };
        let quoted = PEERS.iter().find(|p| p.0 == r.scene);
        let driver: Option<([f64; 3], f64, &str)> = match measured("khr-rt") {
            Some(p) => Some((
                [0, 1, 2].map(|k| p.sets[k].mrays_per_s),
                p.fast_build_ms
                    .or(p.build_ms)
                    .map(|b| b.median)
                    .unwrap_or(0.0),
                "this run",
            )),
            None => quoted.filter(|_| gpu).map(|q| (q.1, q.2, "quoted")),
        };
        let embree: Option<([f64; 3], &str)> = match measured("embree") {
            Some(p) => Some(([0, 1, 2].map(|k| p.sets[k].mrays_per_s), "this run")),
            None => quoted
                .and_then(|q| {
                    if rayon::current_num_threads() <= 2 {
                        q.4
                    } else {
                        q.3
                    }
                })
                .map(|e| (e, "quoted")),
        };
        if gpu {
            for (name, t) in BUILD_TARGETS {
                if r.scene == name {
                    s.push_str(&format!(
                        "| {name} | GPU build ms (target) | {} |\n",
                        vs(r.build_gpu_ms.median, t, false)
                    ));
                }
            }
        }
        let name = &r.scene;
        if let Some((_, rt_build, src)) = driver {
            s.push_str(&format!(
                "| {name} | GPU build ms vs driver BVH build ({src}) | {} |\n",
                vs(r.build_gpu_ms.median, rt_build, false)
            ));
        }
        for (k, set) in r.ray_sets.iter().enumerate() {
            if let Some((rt, _, src)) = driver {
                let (target, label) = if set.name == "random" {
                    (rt[k] / 2.0, "half the driver RT")
                } else {
                    (rt[k], "the driver RT")
                };
                s.push_str(&format!(
                    "| {name} | {} Mrays/s vs {label} ({src}) | {} |\n",
                    set.name,
                    vs(set.gpu_mrays_per_s, target, true)
                ));
            }
            if let (Some((e, src)), Some(c)) = (embree, set.cpu_mrays_per_s) {
                s.push_str(&format!(
                    "| {name} | CPU {} Mrays/s vs half Embree ({src}) | {} |\n",
                    set.name,
                    vs(c, e[k] / 2.0, true)
                ));
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::args::{Cli, Command};
    use crate::cli::peers::BackendSet;
    use clap::Parser;

    fn stat(m: f64) -> Stat {
        Stat {
            median: m,
            min: m,
            max: m,
        }
    }

    fn peer_set(name: &'static str, mrays_per_s: f64) -> BackendSet {
        BackendSet {
            name,
            ms: stat(1.0),
            mrays_per_s,
            hits: 0,
            accuracy: Default::default(),
        }
    }

    fn ray_set(name: &'static str, gpu: f64, cpu: f64) -> RaySetResult {
        RaySetResult {
            name,
            rays: 1,
            gpu_ms: stat(1.0),
            gpu_mrays_per_s: gpu,
            host_ms: 1.0,
            hits: 1,
            agreement: 1.0,
            cpu_ms: Some(1.0),
            cpu_mrays_per_s: Some(cpu),
        }
    }

    /// With --peers the targets are the peers measured in the same run, never the quoted figures.
    #[test]
    fn targets_use_the_peers_measured_in_the_same_run() {
        let ctx = Context::new(&crate::vk::ContextOptions::from_env()).expect("a Vulkan device");
        let Command::Bench(a) = Cli::parse_from(["gridray", "bench", "builtin"]).command else {
            panic!("bench arguments");
        };
        let three = |v: [f64; 3]| {
            vec![
                peer_set("inside", v[0]),
                peer_set("outside", v[1]),
                peer_set("random", v[2]),
            ]
        };
        let driver = BackendResult {
            fast_build_ms: Some(stat(0.5)),
            ..BackendResult::measured(
                "khr-rt",
                "gpu".into(),
                "GPU timestamps",
                &[2.0],
                None,
                three([1000.0, 2000.0, 400.0]),
            )
        };
        let embree = BackendResult::measured(
            "embree",
            "cpu".into(),
            "host wall",
            &[9.0],
            None,
            three([100.0, 200.0, 50.0]),
        );
        let r = SceneResult {
            scene: "sponza".into(), // one of the scenes with quoted figures
            triangles: 1,
            grid: [1, 1, 1],
            references: 1,
            structure_bytes: 1,
            stages_ms: STAGE_NAMES.iter().map(|n| (*n, stat(0.01))).collect(),
            build_gpu_ms: stat(0.25),
            build_host_ms: 1.0,
            cpu_build_ms: Some(5.0),
            ray_sets: vec![
                ray_set("inside", 500.0, 10.0),
                ray_set("outside", 4000.0, 100.0),
                ray_set("random", 100.0, 20.0),
            ],
            peers: vec![driver, embree],
        };
        let md = markdown(&ctx, &a, &[r]);
        for row in [
            "| sponza | GPU build ms vs driver BVH build (this run) | 0.250 vs 0.500 (2.00x) |",
            "| sponza | inside Mrays/s vs the driver RT (this run) | 500 vs 1000 (0.50x) |",
            "| sponza | outside Mrays/s vs the driver RT (this run) | 4000 vs 2000 (2.00x) |",
            "| sponza | random Mrays/s vs half the driver RT (this run) | 100 vs 200 (0.50x) |",
            "| sponza | CPU inside Mrays/s vs half Embree (this run) | 10.0 vs 50.0 (0.20x) |",
            "| sponza | CPU random Mrays/s vs half Embree (this run) | 20.0 vs 25.0 (0.80x) |",
        ] {
            assert!(md.contains(row), "missing {row} in\n{md}");
        }
        assert!(!md.contains("(quoted)"), "{md}");
    }
}
