//! Markdown tables of the bench experiment: build stages, ray sets with the CPU mirror, targets,
//! and the peers side by side. Numbers keep about three significant digits.

use super::bench::{BenchOptions, SceneResult};
use super::judge::Accuracy;
use super::runner::BackendResult;
use crate::vk::DeviceInfo;
use std::fmt::Write as _;

/// About three significant digits: 5528, 289, 12.3, 0.361, 0.00412.
pub fn three_digits(x: f64) -> String {
    match x.abs() {
        a if a >= 100.0 || a == 0.0 => format!("{x:.0}"),
        a if a >= 10.0 => format!("{x:.1}"),
        a if a >= 1.0 => format!("{x:.2}"),
        a if a >= 0.1 => format!("{x:.3}"),
        _ => format!("{x:.2e}"),
    }
}

/// Each stage's median GPU ms as markdown cells: `0.0093 | 0.0043 | ...`.
pub fn stage_cells(stages: &[super::StageStat]) -> String {
    let cells: Vec<String> = stages
        .iter()
        .map(|s| format!("{:.4}", s.ms.median_ms))
        .collect();
    cells.join(" | ")
}

/// A ratio such as 0.43x, 2.00x, 31.5x or 150x.
pub fn ratio(x: f64) -> String {
    match x.abs() {
        a if a >= 100.0 => format!("{x:.0}x"),
        a if a >= 10.0 => format!("{x:.1}x"),
        a if a >= 0.01 || a == 0.0 => format!("{x:.2}x"),
        _ => format!("{x:.1e}x"),
    }
}

/// A fraction as a percentage: 100% when exact, else two decimals (99.98%).
pub fn percent(f: f64) -> String {
    if f >= 1.0 {
        "100%".into()
    } else {
        format!("{:.2}%", 100.0 * f)
    }
}

fn vs(value: f64, target: f64, higher_is_better: bool) -> String {
    let r = if higher_is_better {
        value / target
    } else {
        target / value
    };
    format!(
        "{} vs {} ({})",
        three_digits(value),
        three_digits(target),
        ratio(r)
    )
}

/// Reference figures measured on the GPU machine (an H200 that day for the GPU peers; Embree 3 on
/// 16 and on 2 cores): (scene, driver RT inside/outside/random Mrays/s, driver BVH build ms,
/// Embree-16 inside/outside/random, Embree-2 inside/outside/random).
type Quoted = (
    &'static str,
    [f64; 3],
    f64,
    Option<[f64; 3]>,
    Option<[f64; 3]>,
);
const QUOTED: [Quoted; 3] = [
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

fn stages_table(results: &[SceneResult]) -> String {
    let mut s = String::from("| scene | triangles | grid | references | spanning | memory MiB | ");
    if let Some(r) = results.first() {
        for st in &r.stages {
            let _ = write!(s, "{} ms | ", st.name);
        }
    }
    let n = results.first().map(|r| r.stages.len()).unwrap_or(0);
    s.push_str(
        "build ms (min-max) | host ms | CPU build ms | GPU/CPU build |\n|---|---|---|---|---|---|",
    );
    s.push_str(&"---|".repeat(n));
    s.push_str("---|---|---|---|\n");
    for r in results {
        let cpu = r.cpu_build.map(|c| format!("{:.1}", c.median_ms));
        let ratio_s = r.cpu_build.map(|c| ratio(c.median_ms / r.build.median_ms));
        let _ = writeln!(
            s,
            "| {} | {} | {}x{}x{} | {} | {} | {:.2} | {} | {:.4} ({:.4}-{:.4}) | {:.2} | {} | {} |",
            r.scene,
            r.triangles,
            r.grid[0],
            r.grid[1],
            r.grid[2],
            r.references,
            r.spanning,
            r.structure_bytes as f64 / 1048576.0,
            stage_cells(&r.stages),
            r.build.median_ms,
            r.build.min_ms,
            r.build.max_ms,
            r.build_host_ms,
            cpu.unwrap_or_else(|| "-".into()),
            ratio_s.unwrap_or_else(|| "-".into())
        );
    }
    s
}

fn sets_table(results: &[SceneResult]) -> String {
    let mut s = String::from("\n| scene | rays | GPU ms (min-max) | GPU Mrays/s | host ms | hits | GPU=CPU | CPU Mrays/s | GPU/CPU | top cells / ray | cells / ray | tests / ray (p50, p99, max) | lane use: steps, tests |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in results {
        for set in &r.ray_sets {
            let dash = || "-".to_string();
            let cpu = set.cpu_mrays_per_s.map(three_digits);
            let gc = set.cpu_mrays_per_s.map(|c| ratio(set.gpu_mrays_per_s / c));
            let (tops, cells, tests, lanes) = match set.work {
                Some(w) => (
                    // The uniform grid has one level: its walk is the cells column.
                    if r.structure == crate::backend::Structure::Uniform {
                        dash()
                    } else {
                        format!("{:.1}", w.top_cells_mean)
                    },
                    format!("{:.1}", w.cells_mean),
                    format!(
                        "{:.1} ({}, {}, {})",
                        w.tests_mean, w.tests_p50, w.tests_p99, w.tests_max
                    ),
                    format!(
                        "{:.0}%, {:.0}% of {}",
                        100.0 * w.lane_use_steps,
                        100.0 * w.lane_use_tests,
                        w.width
                    ),
                ),
                None => (dash(), dash(), dash(), dash()),
            };
            let _ = writeln!(
                s,
                "| {} | {} | {:.4} ({:.4}-{:.4}) | {} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.scene,
                set.name,
                set.gpu.median_ms,
                set.gpu.min_ms,
                set.gpu.max_ms,
                three_digits(set.gpu_mrays_per_s),
                set.host_ms,
                set.hits,
                set.agreement.map(percent).unwrap_or_else(dash),
                cpu.unwrap_or_else(dash),
                gc.unwrap_or_else(dash),
                tops,
                cells,
                tests,
                lanes
            );
        }
    }
    s
}

/// The driver's figures for a scene: measured in this run with peers, else quoted (only on a GPU).
fn driver_target(r: &SceneResult, gpu: bool) -> Option<([f64; 3], f64, &'static str)> {
    match measured(r, "khr-rt") {
        Some(p) => Some((
            [0, 1, 2].map(|k| p.sets[k].mrays_per_s),
            p.fast_build.or(p.build).map(|b| b.median_ms).unwrap_or(0.0),
            "this run",
        )),
        None => QUOTED
            .iter()
            .find(|q| q.0 == r.scene)
            .filter(|_| gpu)
            .map(|q| (q.1, q.2, "quoted")),
    }
}

/// Embree's figures: measured in this run on the same cores with peers, else quoted.
fn embree_target(r: &SceneResult) -> Option<([f64; 3], &'static str)> {
    match measured(r, "embree") {
        Some(p) => Some(([0, 1, 2].map(|k| p.sets[k].mrays_per_s), "this run")),
        None => QUOTED
            .iter()
            .find(|q| q.0 == r.scene)
            .and_then(|q| {
                if rayon::current_num_threads() <= 2 {
                    q.4
                } else {
                    q.3
                }
            })
            .map(|e| (e, "quoted")),
    }
}

fn measured<'a>(r: &'a SceneResult, backend: &str) -> Option<&'a BackendResult> {
    r.peers
        .iter()
        .find(|p| p.backend == backend && p.unavailable.is_none() && p.sets.len() == 3)
}

fn target_rows(r: &SceneResult, gpu: bool) -> Vec<String> {
    let mut rows = Vec::new();
    let name = &r.scene;
    if gpu {
        for (n, t) in BUILD_TARGETS.iter().filter(|(n, _)| *n == r.scene) {
            let v = vs(r.build.median_ms, *t, false);
            rows.push(format!("| {n} | GPU build ms (target) | {v} |"));
        }
    }
    let driver = driver_target(r, gpu);
    if let Some((_, b, src)) = driver {
        let v = vs(r.build.median_ms, b, false);
        rows.push(format!(
            "| {name} | GPU build ms vs driver BVH build ({src}) | {v} |"
        ));
    }
    let embree = embree_target(r);
    for (k, set) in r.ray_sets.iter().enumerate() {
        if let Some((rt, _, src)) = driver {
            let (target, label) = if set.name == "random" {
                (rt[k] / 2.0, "half the driver RT")
            } else {
                (rt[k], "the driver RT")
            };
            let v = vs(set.gpu_mrays_per_s, target, true);
            rows.push(format!(
                "| {name} | {} Mrays/s vs {label} ({src}) | {v} |",
                set.name
            ));
        }
        if let (Some((e, src)), Some(c)) = (embree, set.cpu_mrays_per_s) {
            let v = vs(c, e[k] / 2.0, true);
            rows.push(format!(
                "| {name} | CPU {} Mrays/s vs half Embree ({src}) | {v} |",
                set.name
            ));
        }
    }
    rows
}

/// The bench's tables: header line, stages, ray sets, targets (when there are any), and peers.
pub fn bench_markdown(dev: &DeviceInfo, o: &BenchOptions, results: &[SceneResult]) -> String {
    let cpu = if o.cpu {
        format!("CPU mirror on {} threads", rayon::current_num_threads())
    } else {
        "no CPU mirror (--no-cpu)".into()
    };
    let mut s = format!(
        "Device: {} ({} {}); {}x{} rays per set; {} structure{}; {:?} traversal, workgroup {}x{}; medians of {} runs after a warm-up; {cpu}.\n\n",
        dev.name, dev.driver_name, dev.driver_info, o.size[0], o.size[1],
        o.structures.first().copied().unwrap_or_default().name(),
        if o.structures.len() > 1 { " (the others in the peers table)" } else { "" },
        o.mode, o.workgroup[0], o.workgroup[1], o.runs
    );
    s.push_str(&stages_table(results));
    s.push_str(&sets_table(results));
    // The GPU targets are the driver pipeline's figures (measured in this run with peers, else the
    // quoted H100/H200 ones, which only apply on such a GPU); the CPU mirror's is half Embree's.
    let gpu = dev.kind.is_gpu();
    let rows: Vec<String> = results.iter().flat_map(|r| target_rows(r, gpu)).collect();
    if !rows.is_empty() {
        let _ = write!(
            s,
            "\nTargets (figure vs target, and the ratio; above 1 is better; 'this run' = the peer measured beside gridray, 'quoted' = a figure from an earlier run on the GPU machine){}:\n\n| scene | figure | gridray vs target |\n|---|---|---|\n",
            if gpu { "" } else { "; quoted GPU targets are left out on this device" }
        );
        for row in rows {
            s.push_str(&row);
            s.push('\n');
        }
    }
    if o.peers {
        s.push_str(&peers_markdown(
            results
                .iter()
                .map(|r| (r.scene.as_str(), r.peers.as_slice())),
        ));
    }
    s
}

fn errors(a: &Option<Accuracy>) -> String {
    match a {
        Some(a) => format!("{}/{}", a.false_misses + a.false_hits + a.wrong_ids, a.rays),
        None => "-".into(),
    }
}

fn peer_row(scene: &str, r: &BackendResult, base: Option<&BackendResult>) -> String {
    if let Some(why) = &r.unavailable {
        return format!(
            "| {scene} | {} | unavailable: {why} |||||||||||||\n",
            r.backend
        );
    }
    let mrays: Vec<String> = r.sets.iter().map(|x| three_digits(x.mrays_per_s)).collect();
    let mut build = r
        .build
        .map(|b| format!("{:.3}", b.median_ms))
        .unwrap_or_else(|| "-".into());
    if let Some(f) = r.fast_build {
        let _ = write!(build, " (fast build {:.3})", f.median_ms);
    }
    let build_x = match (base.and_then(|b| b.build), r.build) {
        (Some(g), Some(p)) => ratio(p.median_ms / g.median_ms),
        _ => "-".into(),
    };
    let ratios: Vec<String> = r
        .sets
        .iter()
        .enumerate()
        .map(|(k, x)| {
            base.and_then(|b| b.sets.get(k))
                .map(|g| ratio(g.mrays_per_s / x.mrays_per_s))
                .unwrap_or_else(|| "-".into())
        })
        .collect();
    let errs: Vec<String> = r.sets.iter().map(|x| errors(&x.accuracy)).collect();
    let clock = r.clock.map(|c| c.to_string()).unwrap_or_default();
    format!(
        "| {scene} | {} | {} | {clock} | {build} | {} | {build_x} | {} | {} |\n",
        r.backend,
        r.device,
        mrays.join(" | "),
        ratios.join(" | "),
        errs.join(" | ")
    )
}

/// The side-by-side table: one row per backend per scene, gridray's own rows first; ratios are
/// gridray GPU over the row's backend (above 1: gridray is faster).
pub fn peers_markdown<'a>(scenes: impl Iterator<Item = (&'a str, &'a [BackendResult])>) -> String {
    let mut s = String::from(
        "\nPeers on the same rays (Mrays/s; build ms; errors = false misses + false hits + wrong triangles \
         of the sampled rays with a well-defined float64 answer; x = gridray GPU / backend, above 1 gridray is faster; \
         khr-rt traces its PREFER_FAST_TRACE structure, and its PREFER_FAST_BUILD build is timed beside it):\n\n\
         | scene | backend | device | clock | build ms | inside | outside | random | build x | inside x | outside x | random x | errors inside | errors outside | errors random |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (scene, rows) in scenes {
        for r in rows {
            s.push_str(&peer_row(scene, r, rows.first()));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::Clock;
    use crate::measure::bench::RaySetResult;
    use crate::measure::runner::SetResult;
    use crate::measure::stats::{StageStat, Stat};
    use crate::traverse::TraceMode;

    fn stat(m: f64) -> Stat {
        Stat {
            median_ms: m,
            min_ms: m,
            max_ms: m,
        }
    }

    fn peer_set(name: &'static str, mrays_per_s: f64) -> SetResult {
        SetResult {
            name,
            rays: 1,
            ms: stat(1.0),
            mrays_per_s,
            host_ms: 1.0,
            hits: 0,
            accuracy: Some(Default::default()),
        }
    }

    fn ray_set(name: &'static str, gpu: f64, cpu: f64) -> RaySetResult {
        RaySetResult {
            name,
            rays: 1,
            gpu: stat(1.0),
            gpu_mrays_per_s: gpu,
            host_ms: 1.0,
            hits: 1,
            agreement: Some(1.0),
            cpu_ms: Some(1.0),
            cpu_mrays_per_s: Some(cpu),
            work: None,
        }
    }

    fn peer(backend: &'static str, build: f64, v: [f64; 3]) -> BackendResult {
        BackendResult {
            backend,
            device: "d".into(),
            clock: Some(Clock::GpuTimestamps),
            build: Some(stat(build)),
            sets: vec![
                peer_set("inside", v[0]),
                peer_set("outside", v[1]),
                peer_set("random", v[2]),
            ],
            ..BackendResult::unavailable(backend, String::new())
        }
    }

    /// With peers the targets are the peers measured in the same run, never the quoted figures;
    /// ratios below 1 keep their digits.
    #[test]
    fn targets_use_the_peers_measured_in_the_same_run() {
        let ctx = crate::vk::Context::new(&crate::vk::ContextOptions::from_env())
            .expect("a Vulkan device");
        let mut driver = peer("khr-rt", 2.0, [1000.0, 2000.0, 400.0]);
        driver.unavailable = None;
        driver.fast_build = Some(stat(0.5));
        let mut embree = peer("embree", 9.0, [100.0, 200.0, 50.0]);
        embree.unavailable = None;
        let r = SceneResult {
            scene: "sponza".into(), // one of the scenes with quoted figures
            triangles: 1,
            structure: crate::backend::Structure::Uniform,
            grid: [1, 1, 1],
            references: 1,
            spanning: 0,
            structure_bytes: 1,
            stages: crate::grid::STAGE_NAMES
                .iter()
                .map(|n| StageStat {
                    name: n,
                    ms: stat(0.01),
                })
                .collect(),
            build: stat(0.25),
            build_host_ms: 1.0,
            cpu_build: Some(stat(5.0)),
            ray_sets: vec![
                ray_set("inside", 500.0, 10.0),
                ray_set("outside", 4000.0, 100.0),
                ray_set("random", 100.0, 233.0),
            ],
            peers: vec![driver, embree],
        };
        let o = BenchOptions {
            size: [1, 1],
            runs: 1,
            mode: TraceMode::Plain,
            workgroup: [16, 16],
            cpu: true,
            peers: true,
            reference_rays: 1,
            seed: 0,
            structures: vec![crate::backend::Structure::Uniform],
            structure_options: Default::default(),
        };
        let md = bench_markdown(&ctx.info, &o, &[r]);
        for row in [
            "| sponza | GPU build ms vs driver BVH build (this run) | 0.250 vs 0.500 (2.00x) |",
            "| sponza | inside Mrays/s vs the driver RT (this run) | 500 vs 1000 (0.50x) |",
            "| sponza | outside Mrays/s vs the driver RT (this run) | 4000 vs 2000 (2.00x) |",
            "| sponza | random Mrays/s vs half the driver RT (this run) | 100 vs 200 (0.50x) |",
            "| sponza | CPU inside Mrays/s vs half Embree (this run) | 10.0 vs 50.0 (0.20x) |",
            "| sponza | CPU random Mrays/s vs half Embree (this run) | 233 vs 25.0 (9.32x) |",
            // The GPU/CPU column: 100 / 233 = 0.43x, not 0x.
            "| 100% | 233 | 0.43x |",
        ] {
            assert!(md.contains(row), "missing {row} in\n{md}");
        }
        assert!(!md.contains("(quoted)"), "{md}");
    }

    #[test]
    fn numbers_keep_their_digits() {
        assert_eq!(ratio(0.4292), "0.43x");
        assert_eq!(ratio(0.004), "4.0e-3x");
        assert_eq!(ratio(150.4), "150x");
        assert_eq!(percent(1.0), "100%");
        assert_eq!(percent(0.99981), "99.98%");
        assert_eq!(three_digits(0.361), "0.361");
    }
}
