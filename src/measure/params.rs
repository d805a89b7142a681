//! The structure-parameter sweep: for every combination of the densities asked for (the uniform
//! grid's k, or the two-level and irregular grids' top and leaf densities, and the irregular grid's
//! merge and expansion on or off), the build (stages, GPU and host
//! time, memory) and the traversal of the bench's inside, outside and random ray sets, so that
//! traversal and build time can be charted against each parameter.

use super::plot::Series;
use super::raysets::bench_sets;
use super::runner::{measure, Plan};
use super::stats::{StageStat, Stat};
use super::tables::stage_cells;
use crate::backend::{self, BackendKind, BackendOptions, Gpu, Structure};
use crate::grid::irregular::IrregularOptions;
use crate::scene::Scene;
use anyhow::{bail, Result};
use serde::Serialize;
use std::fmt::Write as _;

#[derive(Clone, Debug)]
pub struct ParamSweep {
    pub structure: Structure,
    /// Uniform grid densities (its k).
    pub densities: Vec<f32>,
    pub top_densities: Vec<f32>,
    pub leaf_densities: Vec<f32>,
    /// The irregular grid's passes (merge and expansion on or off).
    pub passes: Vec<IrregularOptions>,
    /// Rays per set (a `w` x `h` image, and as many random rays).
    pub size: [u32; 2],
    pub seed: u64,
    /// The launch and everything else the backend takes.
    pub backend: BackendOptions,
}

#[derive(Serialize, Clone, Debug)]
pub struct SetTime {
    pub name: &'static str,
    #[serde(flatten)]
    pub ms: Stat,
    pub mrays_per_s: f64,
}

#[derive(Serialize, Clone, Debug)]
pub struct ParamRow {
    pub structure: Structure,
    /// The uniform grid's density, or the two-level grid's top density.
    pub density: f32,
    /// The two-level grid's leaf density (absent for the uniform grid).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leaf_density: Option<f32>,
    /// The irregular grid's passes (absent for the other structures).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub passes: Option<&'static str>,
    pub build: Stat,
    pub build_host_ms: f64,
    pub stages: Vec<StageStat>,
    pub memory_bytes: u64,
    pub bytes_per_triangle: f64,
    pub sets: Vec<SetTime>,
}

#[derive(Serialize, Clone, Debug)]
pub struct ParamSweepResult {
    pub scene: String,
    pub triangles: usize,
    pub structure: Structure,
    pub size: [u32; 2],
    pub runs: u32,
    pub rows: Vec<ParamRow>,
}

/// One point of the sweep: the (top) density, the leaf density and the irregular grid's passes
/// where the structure has them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Combo {
    pub density: f32,
    pub leaf: Option<f32>,
    pub passes: Option<IrregularOptions>,
}

/// The combinations the sweep runs.
pub fn combinations(o: &ParamSweep) -> Result<Vec<Combo>> {
    if !o.passes.is_empty() && o.structure != Structure::Irregular {
        bail!("--passes is the irregular grid's: add --structure irregular");
    }
    let passes: Vec<Option<IrregularOptions>> = match o.structure {
        Structure::Irregular if o.passes.is_empty() => vec![Some(o.backend.irregular)],
        Structure::Irregular => o.passes.iter().copied().map(Some).collect(),
        _ => vec![None],
    };
    let pairs = density_pairs(o)?;
    Ok(pairs
        .iter()
        .flat_map(|&(density, leaf)| {
            passes.iter().map(move |&passes| Combo {
                density,
                leaf,
                passes,
            })
        })
        .collect())
}

/// The (density, leaf density) pairs the sweep runs.
fn density_pairs(o: &ParamSweep) -> Result<Vec<(f32, Option<f32>)>> {
    let d = &o.backend;
    Ok(match o.structure {
        Structure::Uniform => {
            if !o.top_densities.is_empty() || !o.leaf_densities.is_empty() {
                bail!("--top-densities and --leaf-densities are the two-level and irregular grids': add --structure two-level or irregular");
            }
            let ks = if o.densities.is_empty() {
                vec![d.density]
            } else {
                o.densities.clone()
            };
            ks.into_iter().map(|k| (k, None)).collect()
        }
        Structure::TwoLevel | Structure::Irregular => {
            if !o.densities.is_empty() {
                bail!("--densities is the uniform grid's; the two-level and irregular grids take --top-densities and --leaf-densities");
            }
            let tops = if o.top_densities.is_empty() {
                vec![d.top_density]
            } else {
                o.top_densities.clone()
            };
            let leaves = if o.leaf_densities.is_empty() {
                vec![d.leaf_density]
            } else {
                o.leaf_densities.clone()
            };
            tops.iter()
                .flat_map(|&t| leaves.iter().map(move |&l| (t, Some(l))))
                .collect()
        }
    })
}

pub fn run(
    gpu: &Gpu,
    scene: &Scene,
    o: &ParamSweep,
    plan: &mut Plan<'_>,
    bar: &indicatif::ProgressBar,
) -> Result<ParamSweepResult> {
    let combos = combinations(o)?;
    let sets = bench_sets(scene, o.size[0], o.size[1], o.seed);
    bar.set_length(combos.len() as u64);
    let mut rows = Vec::new();
    for Combo {
        density,
        leaf,
        passes,
    } in combos
    {
        let tag = passes
            .map(|p| format!(", {}", p.name()))
            .unwrap_or_default();
        bar.set_message(match leaf {
            None => format!("density {density}"),
            Some(l) => format!("top {density}, leaf {l}{tag}"),
        });
        let mut opts = BackendOptions {
            structure: o.structure,
            ..o.backend.clone()
        };
        match leaf {
            None => opts.density = density,
            Some(l) => (opts.top_density, opts.leaf_density) = (density, l),
        }
        if let Some(p) = passes {
            opts.irregular = p;
        }
        let mut b = backend::create(BackendKind::Gpu, scene, Some(gpu), &opts)?;
        let m = measure(b.as_mut(), &sets, plan, None)?.result;
        let memory = m.memory_bytes.unwrap_or(0);
        rows.push(ParamRow {
            structure: o.structure,
            density,
            leaf_density: leaf,
            passes: passes.map(|p| p.name()),
            build: m.build.unwrap_or_default(),
            build_host_ms: m.build_host_ms.unwrap_or(0.0),
            stages: m.stages,
            memory_bytes: memory,
            bytes_per_triangle: memory as f64 / scene.triangle_count().max(1) as f64,
            sets: m
                .sets
                .iter()
                .map(|s| SetTime {
                    name: s.name,
                    ms: s.ms,
                    mrays_per_s: s.mrays_per_s,
                })
                .collect(),
        });
        bar.inc(1);
    }
    Ok(ParamSweepResult {
        scene: scene.name.clone(),
        triangles: scene.triangle_count(),
        structure: o.structure,
        size: o.size,
        runs: plan.runs,
        rows,
    })
}

/// The sweep as a markdown table: one row per combination, its memory, build, ray sets and stages.
pub fn markdown(r: &ParamSweepResult, device: &str) -> String {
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
         | density | leaf density | passes | memory MiB | bytes/triangle | build ms | host ms | {} | {} |\n|---|---|---|---|---|---|---|{}{}\n",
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
            "| {} | {} | {} | {:.2} | {:.1} | {:.4} | {:.2} | {} | {} |",
            row.density,
            row.leaf_density
                .map(|l| l.to_string())
                .unwrap_or_else(|| "-".into()),
            row.passes.unwrap_or("-"),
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
/// two-level or irregular grid's is swept, one line per top density and irregular passes).
pub fn series(r: &ParamSweepResult) -> Vec<Series> {
    let two_level = r.rows.iter().any(|row| row.leaf_density.is_some());
    let group_of = |row: &ParamRow| (if two_level { row.density } else { 0.0 }, row.passes);
    let mut groups: Vec<(f32, Option<&str>)> = Vec::new();
    for row in &r.rows {
        if !groups.contains(&group_of(row)) {
            groups.push(group_of(row));
        }
    }
    let mut out = Vec::new();
    for g in groups {
        let rows: Vec<_> = r.rows.iter().filter(|row| group_of(row) == g).collect();
        let x = |row: &ParamRow| row.leaf_density.unwrap_or(row.density) as f64;
        let passes = g.1.map(|p| format!(", {p}")).unwrap_or_default();
        let tag = if two_level {
            format!(" (top {}{passes})", g.0)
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
