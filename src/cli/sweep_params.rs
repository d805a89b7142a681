//! `gridray sweep --densities / --top-densities / --leaf-densities`: the library measures every
//! combination (measure::params); this prints the table and plots traversal and build time
//! against the density swept.

use super::args::SweepArgs;
use super::output::{json, load_scene, open_gpu, settler, structure_options};
use crate::measure::params::{run as measure, ParamSweep, ParamSweepResult};
use crate::measure::plot::{line_plot, Series};
use crate::measure::report::{write_text, Header};
use crate::measure::runner::Plan;
use crate::measure::tables::stage_cells;
use crate::traverse::TraceOptions;
use anyhow::Result;
use std::fmt::Write as _;

/// Whether the command line asks for a density sweep rather than a launch sweep.
pub fn wanted(a: &SweepArgs) -> bool {
    !(a.densities.is_empty() && a.top_densities.is_empty() && a.leaf_densities.is_empty())
}

pub fn run(a: &SweepArgs) -> Result<()> {
    let mut backend = structure_options(&a.structure)?;
    backend.trace = TraceOptions {
        mode: a.mode,
        ..Default::default()
    };
    let o = ParamSweep {
        structure: backend.structure,
        densities: a.densities.clone(),
        top_densities: a.top_densities.clone(),
        leaf_densities: a.leaf_densities.clone(),
        size: a.size,
        seed: a.seed,
        backend,
    };
    crate::measure::params::combinations(&o)?;
    let scene = load_scene(Some(&a.scene))?;
    let gpu = open_gpu(&a.gpu, 256, false)?;
    let mut settle = settler(&gpu)?;
    let mut plan = Plan {
        runs: a.runs,
        settle: &mut settle,
    };
    let bar = indicatif::ProgressBar::new(0);
    let r = measure(&gpu, &scene, &o, &mut plan, &bar)?;
    bar.finish_and_clear();
    let md = markdown(&r, &gpu.ctx.info.name);
    if let Some(p) = &a.markdown {
        write_text(p, &md)?;
    }
    if let Some(p) = &a.plot {
        let title = format!(
            "{}: {} grid, GPU ms against density ({})",
            r.scene,
            r.structure.name(),
            gpu.ctx.info.name
        );
        let x = if r.rows.iter().any(|row| row.leaf_density.is_some()) {
            "leaf density"
        } else {
            "density"
        };
        line_plot(p, &title, x, "GPU ms", &series(&r), true, true)?;
    }
    let header = || Header::new(Some(&gpu.ctx.info), vec![scene.name.clone()]);
    if !json(&a.json, header, &r)? {
        print!("{md}");
    }
    Ok(())
}

fn markdown(r: &ParamSweepResult, device: &str) -> String {
    let names: Vec<&str> = r
        .rows
        .first()
        .map(|row| row.stages.iter().map(|s| s.name).collect())
        .unwrap_or_default();
    let sets: Vec<&str> = r
        .rows
        .first()
        .map(|row| row.sets.iter().map(|s| s.name).collect())
        .unwrap_or_default();
    let mut md = format!(
        "{} ({} triangles), {} grid, on {device}: {}x{} rays per set, medians of {} runs after a warm-up\n\n\
         | density | leaf density | memory MiB | bytes/triangle | build ms | host ms | {} | {} |\n|---|---|---|---|---|---|{}{}\n",
        r.scene,
        r.triangles,
        r.structure.name(),
        r.size[0],
        r.size[1],
        r.runs,
        sets.iter().map(|s| format!("{s} ms")).collect::<Vec<_>>().join(" | "),
        names.iter().map(|s| format!("{s} ms")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(sets.len()),
        "---|".repeat(names.len()),
    );
    for row in &r.rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {:.1} | {:.4} | {:.2} | {} | {} |",
            row.density,
            row.leaf_density
                .map(|l| l.to_string())
                .unwrap_or_else(|| "-".into()),
            row.memory_bytes as f64 / 1048576.0,
            row.bytes_per_triangle,
            row.build.median_ms,
            row.build_host_ms,
            row.sets
                .iter()
                .map(|s| format!("{:.4}", s.ms.median_ms))
                .collect::<Vec<_>>()
                .join(" | "),
            stage_cells(&row.stages)
        );
    }
    md
}

/// Per ray set and for the build, one line over the swept density (the leaf density where the
/// two-level grid's is swept, one line per top density).
fn series(r: &ParamSweepResult) -> Vec<Series> {
    let two_level = r.rows.iter().any(|row| row.leaf_density.is_some());
    let mut groups: Vec<f32> = Vec::new();
    for row in &r.rows {
        let g = if two_level { row.density } else { 0.0 };
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let mut out = Vec::new();
    for g in groups {
        let rows: Vec<_> = r
            .rows
            .iter()
            .filter(|row| !two_level || row.density == g)
            .collect();
        let x =
            |row: &crate::measure::params::ParamRow| row.leaf_density.unwrap_or(row.density) as f64;
        let tag = if two_level {
            format!(" (top {g})")
        } else {
            String::new()
        };
        out.push(Series {
            name: format!("build{tag}"),
            points: rows
                .iter()
                .map(|row| (x(row), row.build.median_ms))
                .collect(),
        });
        for (k, set) in rows[0].sets.iter().enumerate() {
            out.push(Series {
                name: format!("{} rays{tag}", set.name),
                points: rows
                    .iter()
                    .map(|row| (x(row), row.sets[k].ms.median_ms))
                    .collect(),
            });
        }
    }
    out
}
