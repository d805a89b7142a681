//! `gridray sweep`: the library measures every workgroup shape and subgroup size
//! (measure::sweep); this prints the table, the CSV and the plot.

use super::args::{parse_pair, positive_runs, SweepArgs};
use super::output::{json, load_scene, open_gpu, structure_options};
use crate::measure::plot::{line_plot, Series};
use crate::measure::report::{write_text, Header};
use crate::measure::sweep::{run as measure, selectable_subgroups, SweepOptions, SweepResult};
use crate::measure::tables::stage_cells;
use anyhow::{Context as _, Result};
use std::fmt::Write as _;

/// The paper's 13 squares, then 1D and non-square shapes.
pub const DEFAULT_SHAPES: &str = "4x4,5x5,6x6,7x7,8x8,9x9,10x10,11x11,12x12,13x13,14x14,15x15,16x16,32x1,64x1,128x1,256x1,8x4,16x4,16x8,32x4,32x8,8x16,32x16";

fn subgroup_list(s: &str) -> Result<Vec<Option<u32>>> {
    s.split(',')
        .map(|t| {
            t.trim()
                .parse::<u32>()
                .map(Some)
                .with_context(|| format!("--subgroup-sizes: '{t}' is not a number"))
        })
        .collect()
}

pub fn run(a: &SweepArgs) -> Result<()> {
    positive_runs(a.runs)?;
    if super::sweep_params::wanted(a) {
        return super::sweep_params::run(a);
    }
    let shapes = a
        .workgroups
        .split(',')
        .map(|s| parse_pair(s.trim()))
        .collect::<Result<_>>()?;
    let scene = load_scene(Some(&a.scene))?;
    let gpu = open_gpu(&a.gpu, 256, false)?;
    let subgroups = match &a.subgroup_sizes {
        Some(list) => subgroup_list(list)?,
        None => selectable_subgroups(&gpu),
    };
    let o = SweepOptions {
        shapes,
        subgroups,
        size: a.size,
        runs: a.runs,
        mode: a.mode,
        backend: structure_options(&a.structure)?,
    };
    let bar = indicatif::ProgressBar::new(0);
    let r = measure(&gpu, &scene, &o, &bar)?;
    bar.finish_and_clear();
    let md = markdown(&r, &gpu.ctx.info.name);
    if let Some(p) = &a.csv {
        write_text(p, &csv(&r))?;
    }
    if let Some(p) = &a.markdown {
        write_text(p, &md)?;
    }
    if let Some(p) = &a.plot {
        let title = format!(
            "{}: traversal time against threads per workgroup ({})",
            r.scene, gpu.ctx.info.name
        );
        line_plot(
            p,
            &title,
            "invocations per workgroup",
            "traversal ms",
            &series(&r, &o.subgroups),
            true,
            false,
        )?;
    }
    let header = || Header::new(Some(&gpu.ctx.info), vec![scene.name.clone()]);
    if !json(&a.json, header, &r)? {
        print!("{md}");
    }
    Ok(())
}

fn markdown(r: &SweepResult, device: &str) -> String {
    let mut md = format!(
        "{} ({} triangles) on {device}: {}x{} primary rays ({:?} traversal), median of {} runs after a warm-up\n\n\
         | workgroup | subgroup size | invocations | multiple of subgroup | median ms | min ms | Mrays/s |\n|---|---|---|---|---|---|---|\n",
        r.scene, r.triangles, r.size[0], r.size[1], r.mode, r.runs
    );
    for row in &r.traversal {
        let sg = row
            .subgroup_size
            .map(|s| s.to_string())
            .unwrap_or_else(|| format!("default ({})", r.default_subgroup_size));
        let _ = writeln!(
            md,
            "| {}x{} | {sg} | {} | {} | {:.4} | {:.4} | {:.1} |",
            row.workgroup[0],
            row.workgroup[1],
            row.invocations,
            row.multiple_of_subgroup,
            row.ms.median_ms,
            row.ms.min_ms,
            row.mrays_per_s
        );
    }
    let names: Vec<&str> = r
        .build
        .first()
        .map(|b| b.stages.iter().map(|s| s.name).collect())
        .unwrap_or_default();
    let _ = writeln!(
        md,
        "\nBuild stages per workgroup size (GPU ms):\n\n| workgroup | {} | total |\n|---|{}---|",
        names.join(" | "),
        "---|".repeat(names.len())
    );
    for b in &r.build {
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} |",
            b.workgroup,
            stage_cells(&b.stages),
            b.total.median_ms
        );
    }
    md
}

fn csv(r: &SweepResult) -> String {
    let mut csv = String::from("workgroup_x,workgroup_y,subgroup_size,invocations,multiple_of_subgroup,median_ms,min_ms,mrays_per_s\n");
    for row in &r.traversal {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{:.6},{:.6},{:.3}",
            row.workgroup[0],
            row.workgroup[1],
            row.subgroup_size.unwrap_or(r.default_subgroup_size),
            row.invocations,
            row.multiple_of_subgroup,
            row.ms.median_ms,
            row.ms.min_ms,
            row.mrays_per_s
        );
    }
    csv
}

/// Per subgroup size: square workgroups as one line, 1D and non-square shapes as another.
fn series(r: &SweepResult, subgroups: &[Option<u32>]) -> Vec<Series> {
    let mut out = Vec::new();
    for sg in subgroups {
        let (mut square, mut other) = (Vec::new(), Vec::new());
        for row in r.traversal.iter().filter(|row| row.subgroup_size == *sg) {
            let pt = (row.invocations as f64, row.ms.median_ms);
            if row.workgroup[0] == row.workgroup[1] {
                square.push(pt)
            } else {
                other.push(pt)
            }
        }
        other.sort_by(|a, b| a.0.total_cmp(&b.0));
        let tag = sg.map(|s| format!(", subgroup {s}")).unwrap_or_default();
        out.push(Series {
            name: format!("square workgroups{tag}"),
            points: square,
        });
        if !other.is_empty() {
            out.push(Series {
                name: format!("1D and non-square{tag}"),
                points: other,
            });
        }
    }
    out
}
