//! `gridray scaling`: the library measures each family and size (measure::scaling); this checks
//! the sizes, shows progress and prints the table and the plot.

use super::args::{parse_count, positive_runs, ScalingArgs};
use super::output::{json, open_gpu, structure_options};
use crate::measure::plot::{line_plot, Series};
use crate::measure::report::{write_text, Header};
use crate::measure::scaling::{run as measure, Point, ScalingOptions};
use crate::measure::tables::stage_cells;
use anyhow::Result;
use std::fmt::Write as _;

/// The largest procedural scene `scaling` generates: its vertices, indices and grid already take
/// several GiB of host memory at this size.
const MAX_TRIANGLES: usize = 200_000_000;

/// Host bytes a procedural scene of `n` triangles takes while it is generated, uploaded and
/// checked: positions (up to three vertices of 12 bytes per triangle), 12 bytes of indices, and the
/// same again for the staging copies.
fn host_bytes(n: usize) -> u64 {
    n as u64 * 2 * (36 + 12)
}

/// Refuses sizes whose scenes would not fit the memory available now (from /proc/meminfo).
fn check_memory(sizes: &[usize]) -> Result<()> {
    let available = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        m.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
            .map(|kib| kib * 1024)
    });
    let Some(available) = available else {
        return Ok(());
    };
    for &n in sizes {
        let need = host_bytes(n);
        if need > available {
            anyhow::bail!(
                "--sizes: a scene of {n} triangles needs about {:.1} GiB of host memory, {:.1} GiB are available",
                need as f64 / (1u64 << 30) as f64,
                available as f64 / (1u64 << 30) as f64
            );
        }
    }
    Ok(())
}

pub fn run(a: &ScalingArgs) -> Result<()> {
    positive_runs(a.runs)?;
    let sizes = a
        .sizes
        .split(',')
        .map(|s| parse_count(s, MAX_TRIANGLES).map_err(|e| e.context("--sizes")))
        .collect::<Result<Vec<_>>>()?;
    check_memory(&sizes)?;
    let gpu = open_gpu(&a.gpu, 256, false)?;
    let o = ScalingOptions {
        families: a.families.clone(),
        sizes,
        size: a.size,
        runs: a.runs,
        backend: structure_options(&a.structure)?,
    };
    let bar = indicatif::ProgressBar::new(0).with_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let points = measure(&gpu, &o, &bar)?;
    bar.finish_and_clear();
    let md = markdown(&points, &o, &gpu.ctx.info.name);
    if let Some(p) = &a.markdown {
        write_text(p, &md)?;
    }
    if let Some(p) = &a.plot {
        let title = format!("GPU time against triangles ({})", gpu.ctx.info.name);
        line_plot(
            p,
            &title,
            "triangles",
            "GPU ms",
            &series(&points, &o),
            true,
            true,
        )?;
    }
    if !json(
        &a.json,
        || Header::new(Some(&gpu.ctx.info), Vec::new()),
        &points,
    )? {
        print!("{md}");
    }
    Ok(())
}

/// A family as the command line spells it.
fn family(f: crate::scene::procedural::Family) -> String {
    format!("{f:?}").to_lowercase()
}

fn markdown(points: &[Point], o: &ScalingOptions, device: &str) -> String {
    let [w, h] = o.size;
    let names: Vec<&str> = points
        .iter()
        .find(|p| p.refused.is_none())
        .map(|p| p.stages.iter().map(|s| s.name).collect())
        .unwrap_or_default();
    let mut md = format!(
        "Scaling on {device}: build stages (GPU ms) and {w}x{h} primary rays (from outside; the stadium from inside, at its sphere), median of {} runs after a warm-up\n\n\
         | family | triangles | grid | references | memory MiB | {} | build ms | traversal ms | Mrays/s |\n|---|---|---|---|---|{}---|---|---|\n",
        o.runs, names.join(" | "), "---|".repeat(names.len())
    );
    for p in points {
        let f = family(p.family);
        if let Some(why) = &p.refused {
            let _ = writeln!(md, "| {f} | {} | refused: {why} |", p.triangles);
            continue;
        }
        let _ = writeln!(
            md,
            "| {f} | {} | {}x{}x{} | {} | {:.1} | {} | {:.4} | {:.4} | {:.1} |",
            p.triangles,
            p.grid[0],
            p.grid[1],
            p.grid[2],
            p.references,
            p.structure_bytes as f64 / 1048576.0,
            stage_cells(&p.stages),
            p.build.median_ms,
            p.trace.median_ms,
            p.mrays_per_s
        );
    }
    md
}

fn series(points: &[Point], o: &ScalingOptions) -> Vec<Series> {
    let pick = |f, what: fn(&Point) -> f64| -> Vec<(f64, f64)> {
        points
            .iter()
            .filter(|p| p.family == f && p.refused.is_none())
            .map(|p| (p.triangles as f64, what(p)))
            .collect()
    };
    let builds = o.families.iter().map(|&f| Series {
        name: format!("{} build", family(f)),
        points: pick(f, |p| p.build.median_ms),
    });
    let traces = o.families.iter().map(|&f| Series {
        name: format!("{} traversal", family(f)),
        points: pick(f, |p| p.trace.median_ms),
    });
    builds.chain(traces).collect()
}
