//! The numbers `render` and `build` print, as a table or as JSON.

use super::accuracy::Accuracy;
use super::args::RenderArgs;
use crate::grid::{BuildTimings, GpuGrid, GridStats, STAGE_NAMES};
use crate::scene::Scene;
use crate::vk::Context;
use serde::Serialize;

/// Runs `f` once as a warm-up, then `runs` more times, and returns the timed runs' results.
pub fn after_warmup<T>(
    runs: u32,
    mut f: impl FnMut() -> anyhow::Result<T>,
) -> anyhow::Result<Vec<T>> {
    f()?;
    (0..runs).map(|_| f()).collect()
}

pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[derive(Serialize)]
pub struct StageTime {
    pub stage: &'static str,
    pub median_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
}

#[derive(Serialize)]
pub struct TraceReport {
    pub width: u32,
    pub height: u32,
    pub rays: u64,
    pub hits: usize,
    pub gpu_ms: f64,
    pub host_ms: f64,
    pub mrays_per_s: f64,
    pub workgroup: [u32; 2],
    pub mode: crate::traverse::TraceMode,
    pub accuracy: Accuracy,
}

#[derive(Serialize)]
pub struct Report {
    pub device: String,
    pub driver: String,
    pub scene: String,
    pub triangles: usize,
    pub vertices: usize,
    pub load_ms: f64,
    pub runs: usize,
    pub density: f32,
    pub grid_resolution: [u32; 3],
    pub cells: u64,
    pub cells_capped: bool,
    pub references: u64,
    pub references_per_triangle: f64,
    pub structure_bytes: u64,
    pub build_scratch_bytes: u64,
    pub build_stages: Vec<StageTime>,
    pub build_gpu_ms: f64,
    pub build_host_ms: f64,
    pub stats: Option<GridStats>,
    pub trace: Option<TraceReport>,
    pub output: Option<String>,
    #[serde(skip)]
    args: RenderArgs,
}

impl Report {
    pub fn new(
        ctx: &Context,
        scene: &Scene,
        grid: &GpuGrid,
        builds: &[BuildTimings],
        load_ms: f64,
        a: &RenderArgs,
    ) -> Report {
        let p = &grid.params;
        let stages = (0..6)
            .map(|i| {
                let v: Vec<f64> = builds.iter().map(|b| b.stages_ms[i]).collect();
                StageTime {
                    stage: STAGE_NAMES[i],
                    median_ms: median(v.clone()),
                    min_ms: v.iter().copied().fold(f64::INFINITY, f64::min),
                    max_ms: v.iter().copied().fold(0.0, f64::max),
                }
            })
            .collect();
        Report {
            device: ctx.info.name.clone(),
            driver: format!("{} {}", ctx.info.driver_name, ctx.info.driver_info),
            scene: scene.name.clone(),
            triangles: scene.triangle_count(),
            vertices: scene.positions.len(),
            load_ms,
            runs: builds.len(),
            density: a.density,
            grid_resolution: [p.res[0], p.res[1], p.res[2]],
            cells: p.cells(),
            cells_capped: p.clamped(),
            references: p.total_refs(),
            references_per_triangle: p.total_refs() as f64 / scene.triangle_count().max(1) as f64,
            structure_bytes: grid.memory_bytes(),
            build_scratch_bytes: builds.iter().map(|b| b.scratch_bytes).max().unwrap_or(0),
            build_stages: stages,
            build_gpu_ms: median(builds.iter().map(|b| b.gpu_total_ms).collect()),
            build_host_ms: median(builds.iter().map(|b| b.host_ms).collect()),
            stats: None,
            trace: None,
            output: None,
            args: a.clone(),
        }
    }

    pub fn set_trace(
        &mut self,
        width: u32,
        height: u32,
        gpu_ms: f64,
        host_ms: f64,
        hits: usize,
        accuracy: Accuracy,
    ) {
        let rays = width as u64 * height as u64;
        self.trace = Some(TraceReport {
            width,
            height,
            rays,
            hits,
            gpu_ms,
            host_ms,
            mrays_per_s: if gpu_ms > 0.0 {
                rays as f64 / (gpu_ms * 1e3)
            } else {
                0.0
            },
            workgroup: self.args.workgroup,
            mode: self.args.mode,
            accuracy,
        });
    }

    pub fn print(&self) {
        println!("device      {} ({})", self.device, self.driver.trim());
        println!(
            "scene       {}: {} triangles, {} vertices (loaded in {:.1} ms)",
            self.scene, self.triangles, self.vertices, self.load_ms
        );
        let [x, y, z] = self.grid_resolution;
        println!(
            "grid        {x} x {y} x {z} = {} cells (density {}){}",
            self.cells,
            self.density,
            if self.cells_capped {
                ", reduced to the cell cap"
            } else {
                ""
            }
        );
        println!(
            "references  {} ({:.2} per triangle)",
            self.references, self.references_per_triangle
        );
        println!(
            "memory      {:.3} MiB structure, {:.3} MiB peak build scratch",
            self.structure_bytes as f64 / 1048576.0,
            self.build_scratch_bytes as f64 / 1048576.0
        );
        if let Some(s) = &self.stats {
            println!(
                "cells       {} empty ({:.1}%), max {} and mean {:.2} triangles per non-empty cell",
                s.empty_cells,
                100.0 * s.empty_fraction,
                s.max_per_cell,
                s.mean_per_nonempty_cell
            );
        }
        let runs = if self.runs > 1 {
            format!(", median of {} runs", self.runs)
        } else {
            String::new()
        };
        println!("build stage       GPU ms{runs}");
        for s in &self.build_stages {
            if self.runs > 1 {
                println!(
                    "  {:<14} {:>10.4}   (min {:.4}, max {:.4})",
                    s.stage, s.median_ms, s.min_ms, s.max_ms
                );
            } else {
                println!("  {:<14} {:>10.4}", s.stage, s.median_ms);
            }
        }
        println!(
            "  {:<14} {:>10.4}   (host wall {:.3} ms)",
            "build total", self.build_gpu_ms, self.build_host_ms
        );
        if let Some(t) = &self.trace {
            println!(
                "traversal   {:.4} ms GPU for {}x{} rays ({:?}, workgroup {}x{}): {:.2} Mrays/s, {} hits (host wall {:.2} ms)",
                t.gpu_ms, t.width, t.height, t.mode, t.workgroup[0], t.workgroup[1], t.mrays_per_s, t.hits, t.host_ms
            );
            let acc = &t.accuracy;
            if acc.rays > 0 {
                println!(
                    "accuracy    {} rays vs float64 brute force: {} false misses, {} false hits, {} wrong ids; t rel. error median {:.2e}, p99 {:.2e}, max {:.2e}",
                    acc.rays, acc.false_misses, acc.false_hits, acc.wrong_ids, acc.t_rel_err_median, acc.t_rel_err_p99, acc.t_rel_err_max
                );
            }
        }
        if let Some(o) = &self.output {
            println!("image       {o}");
        }
    }
}
