//! A frame report as the text `render` and `build` print: device and scene, the structure (the
//! uniform grid's resolution and references, or the top and leaf levels and the irregular grid's
//! merged cells), memory, build stages, the primary rays' traversal and accuracy, and the path
//! tracer's passes and rays.

use super::frame::FrameReport;
use crate::backend::Structure;
use crate::traverse::Intersector;
use crate::vk::DeviceInfo;
use std::fmt::Write as _;

impl FrameReport {
    /// The whole report as lines of text; `intersector` names the primary rays' test.
    pub fn text(&self, dev: &DeviceInfo, intersector: Option<Intersector>) -> String {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "device      {} ({} {})",
            dev.name,
            dev.driver_name,
            dev.driver_info.trim()
        );
        let _ = writeln!(
            o,
            "scene       {}: {} triangles, {} vertices (loaded in {:.1} ms)",
            self.scene, self.triangles, self.vertices, self.load_ms
        );
        let _ = writeln!(o, "structure   {} (--structure)", self.structure.name());
        for line in self.structure_lines() {
            let _ = writeln!(o, "{line}");
        }
        let _ = writeln!(
            o,
            "memory      {:.3} MiB structure ({} bytes, {:.1} per triangle; triangles read {}: --triangles{}), {:.3} MiB peak build scratch",
            self.structure_bytes as f64 / 1048576.0,
            self.structure_bytes,
            self.structure_bytes_per_triangle,
            self.triangle_layout.name(),
            if self.cell_copies {
                "; cells copied per leaf cell: --cell-copies"
            } else {
                ""
            },
            self.build_scratch_bytes as f64 / 1048576.0
        );
        if let Some(s) = &self.stats {
            let what = if self.structure == Structure::TwoLevel {
                "leaf cells"
            } else {
                "cells"
            };
            let _ = writeln!(
                o,
                "{what:<11} {} empty ({:.1}%), max {} and mean {:.2} triangles per non-empty cell",
                s.empty_cells,
                100.0 * s.empty_fraction,
                s.max_per_cell,
                s.mean_per_nonempty_cell
            );
        }
        self.stage_lines(&mut o);
        if let (Some(tr), Some(test)) = (&self.trace, intersector) {
            let _ = writeln!(
                o,
                "traversal   {:.4} ms GPU for {}x{} primary rays ({:?}, workgroup {}x{}, {test:?} test): {:.2} Mrays/s, {} hits (host wall {:.2} ms)",
                tr.gpu_ms, tr.width, tr.height, tr.mode, tr.workgroup[0], tr.workgroup[1], tr.mrays_per_s, tr.hits, tr.host_ms
            );
            if tr.finished_on_cpu > 0 {
                let _ = writeln!(
                    o,
                    "            {} rays needed more loop iterations than this device runs in one shader invocation; the CPU mirror of the kernel answered them",
                    tr.finished_on_cpu
                );
            }
            let a = &tr.accuracy;
            if a.rays > 0 {
                let _ = writeln!(
                    o,
                    "accuracy    {} rays vs float64 brute force: {} false misses, {} false hits, {} wrong ids; t rel. error median {:.2e}, p99 {:.2e}, max {:.2e}",
                    a.rays, a.false_misses, a.false_hits, a.wrong_ids, a.t_rel_err_median, a.t_rel_err_p99, a.t_rel_err_max
                );
            }
        }
        if let Some(r) = &self.render {
            r.lines(&mut o);
        }
        if let Some(out) = &self.output {
            let _ = writeln!(o, "image       {out}");
        }
        o
    }

    fn stage_lines(&self, o: &mut String) {
        let many = self.runs > 1;
        let runs = if many {
            format!(", median of {} runs", self.runs)
        } else {
            String::new()
        };
        let _ = writeln!(o, "build stage         GPU ms{runs}");
        for s in &self.build_stages {
            if many {
                let (m, lo, hi) = (s.ms.median_ms, s.ms.min_ms, s.ms.max_ms);
                let _ = writeln!(o, "  {:<16} {m:>10.4}   (min {lo:.4}, max {hi:.4})", s.name);
            } else {
                let _ = writeln!(o, "  {:<16} {:>10.4}", s.name, s.ms.median_ms);
            }
        }
        let (m, host) = (self.build.median_ms, self.build_host_ms);
        let h = &self.build_host;
        let _ = writeln!(
            o,
            "  {:<16} {m:>10.4}   (host wall {host:.3} ms: {:.3} waiting on {} submissions, {:.3} on buffers, {:.3} on timestamps)",
            "build total", h.wait_ms, h.submissions, h.alloc_ms, h.timer_ms
        );
        if many {
            let _ = writeln!(
                o,
                "  {:<16} host wall {:.3} ms, {} submissions (its sizes read back between them; the rebuilds above reuse them)",
                "first build", self.first_build_host_ms, self.first_build_submissions
            );
        }
    }

    /// One line per level of the structure, as `render` and `build` print them.
    pub fn structure_lines(&self) -> Vec<String> {
        let [x, y, z] = self.grid_resolution;
        let capped = if self.cells_capped {
            ", reduced to the cell cap"
        } else {
            ""
        };
        let per_tri = |n: u64| n as f64 / self.triangles.max(1) as f64;
        let (cells, k, refs) = (self.cells, self.density, self.references);
        let top = format!("{x} x {y} x {z} = {cells} cells (density {k}){capped}");
        if self.structure == Structure::Uniform {
            return vec![
                format!("grid        {top}"),
                format!("references  {refs} ({:.2} per triangle)", per_tri(refs)),
            ];
        }
        let frames = if self.cell_frames {
            "; levels with leaves small against the scene's coordinates walk in their top cell's frame"
        } else {
            ""
        };
        let mut lines = vec![
            format!("top level   {top}, {refs} references ({:.2} per triangle)", per_tri(refs)),
            format!(
                "leaf level  {} cells (density {} per top-cell reference: --leaf-density, --prefer), {} references ({:.2} per triangle){frames}",
                self.leaf_cells,
                self.leaf_density,
                self.leaf_references,
                per_tri(self.leaf_references)
            ),
        ];
        let (kept, found, cap) = (self.spanning, self.spanning_found, self.spanning_capacity);
        if cap == 0 {
            lines.push("spanning    none kept (--spanning 0)".into());
        } else if found > cap {
            lines.push(format!("spanning    none kept: {found} triangles span a quarter of the top grid's largest cross-section, more than --spanning {cap}"));
        } else {
            lines.push(format!("spanning    {kept} triangles (spanning a quarter of the top grid's largest cross-section) tested by every ray before its walk instead of in their cells (--spanning {cap})"));
        }
        if self.structure == Structure::Irregular {
            let (n, r, m) = (self.merged_cells, self.merge_rounds, self.merged_references);
            lines.push(format!(
                "cells       {n} after {r} merge rounds, {m} references ({:.2} per triangle)",
                per_tri(m)
            ));
            if r > 0 {
                let (shared, left) = (self.merge_blocks_shared, self.merge_blocks_left);
                if self.merge_block_pass {
                    lines.push(format!(
                        "merge       {shared} top cells' blocks merged in shared memory, {left} left to the rounds over the grid"
                    ));
                } else if shared > 0 {
                    lines.push(format!(
                        "merge       no block pass: the first build left {left} of {} blocks to the rounds over the grid, which take every block",
                        shared + left
                    ));
                }
                let every = r as u64 * self.leaf_cells;
                if self.merge_grid_rounds {
                    lines.push(format!(
                        "merge       {} slot runs over the {r} rounds over the grid ({:.1}% of running every leaf cell in every round)",
                        self.merge_runs,
                        100.0 * self.merge_runs as f64 / every.max(1) as f64
                    ));
                } else {
                    lines.push(
                        "merge       no rounds over the grid: the first build left them no block"
                            .to_string(),
                    );
                }
            }
            let budget = crate::grid::irregular::rules::SUB_PAIR_FACTOR;
            if let (Some(p), 0) = (self.sub_pairs_dropped, self.sub_min) {
                lines.push(format!(
                    "sub-grids   none: their {p} candidate pairs at the density asked for would pass the budget of {budget} per leaf reference, and so did those at lower densities"
                ));
            } else if self.sub_cells > 0 {
                let lowered = match self.sub_pairs_dropped {
                    Some(p) => format!(", lowered from the density asked for, whose {p} candidate pairs passed the budget of {budget} per leaf reference"),
                    None => String::new(),
                };
                lines.push(format!(
                    "sub-grids   {} sub-cells over the {} references of crowded cells (density {}{lowered}): {} candidate pairs, {} references kept",
                    self.sub_cells, self.sub_grid_references, self.sub_density, self.sub_pairs, self.sub_references
                ));
            }
        }
        lines
    }
}

impl crate::render::path::RenderReport {
    /// The path tracer's part of the report: the frame, rays per second of each kind, every pass
    /// (per bounce where it runs per bounce), the buffers.
    pub fn lines(&self, o: &mut String) {
        let _ = writeln!(
            o,
            "render      {:?}, {}x{}, {} samples per pixel, {} bounces, seed {}: {:.3} ms GPU for the frame (host wall {:.1} ms)",
            self.mode, self.width, self.height, self.spp, self.bounces, self.seed, self.frame_ms, self.host_ms
        );
        let _ = writeln!(
            o,
            "rays        camera {} ({:.1} Mrays/s), extension {} ({:.1} Mrays/s), shadow {} ({:.1} Mrays/s)",
            self.camera_rays, self.camera_mrays_per_s, self.extension_rays, self.extension_mrays_per_s, self.shadow_rays, self.shadow_mrays_per_s
        );
        if self.cut_rays > 0 {
            let _ = writeln!(o, "            {} rays ran past this device's loop budget and count as misses (shadow rays: as occluded)", self.cut_rays);
        }
        let _ = writeln!(o, "render pass         GPU ms (all samples)");
        for p in &self.passes {
            let name = match p.bounce {
                Some(b) => format!("{} {b}", p.name),
                None => p.name.to_string(),
            };
            let _ = writeln!(o, "  {name:<16} {:>10.4}", p.ms);
        }
        let total: u64 = self.buffers.iter().map(|b| b.1).sum();
        let list: Vec<String> = self
            .buffers
            .iter()
            .map(|(n, b)| format!("{n} {:.2}", *b as f64 / 1048576.0))
            .collect();
        let _ = writeln!(
            o,
            "buffers     {:.2} MiB: {}",
            total as f64 / 1048576.0,
            list.join(", ")
        );
    }
}
