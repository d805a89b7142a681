//! The structure-parameter sweep: for every combination of the densities asked for (the uniform
//! grid's k, or the two-level and irregular grids' top and leaf densities, and the irregular grid's
//! merge and expansion on or off, merge cap, expansion work and sub-grid threshold), the build (stages, GPU and host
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
    /// The irregular grid's merge caps and expansion work per cell.
    pub merge_caps: Vec<u32>,
    pub expand_works: Vec<u32>,
    /// The irregular grid's sub-grid thresholds (`--sub-min`, 0: none).
    pub sub_mins: Vec<u32>,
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
    /// The irregular grid's merge cap and expansion work (absent for the other structures).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub merge_cap: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expand_work: Option<u32>,
    /// The irregular grid's sub-grid threshold (absent for the other structures).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sub_min: Option<u32>,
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

/// One point of the sweep: the (top) density, the leaf density and the irregular grid's options
/// (passes, merge cap, expansion work) where the structure has them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Combo {
    pub density: f32,
    pub leaf: Option<f32>,
    pub passes: Option<IrregularOptions>,
}

/// The combinations the sweep runs.
pub fn combinations(o: &ParamSweep) -> Result<Vec<Combo>> {
    let irregular = o.structure == Structure::Irregular;
    let irregular_axes = !(o.passes.is_empty()
        && o.merge_caps.is_empty()
        && o.expand_works.is_empty()
        && o.sub_mins.is_empty());
    if irregular_axes && !irregular {
        bail!("--passes, --merge-caps, --expand-works and --sub-mins are the irregular grid's: add --structure irregular");
    }
    // Each list swept, or the one value the backend options hold (--merge-cap, ...).
    let or_one = |v: &[u32], one: u32| if v.is_empty() { vec![one] } else { v.to_vec() };
    let base = o.backend.irregular;
    let switches: Vec<(bool, bool)> = match (irregular, o.passes.is_empty()) {
        (false, _) => Vec::new(),
        (true, true) => vec![(base.merge, base.expand)],
        (true, false) => o.passes.iter().map(|p| (p.merge, p.expand)).collect(),
    };
    let mut passes: Vec<Option<IrregularOptions>> = Vec::new();
    for &(merge, expand) in &switches {
        for merge_cap in or_one(&o.merge_caps, base.merge_cap) {
            for expand_work in or_one(&o.expand_works, base.expand_work) {
                for sub_min in or_one(&o.sub_mins, base.sub_min) {
                    passes.push(Some(IrregularOptions {
                        merge,
                        expand,
                        merge_cap,
                        expand_work,
                        sub_min,
                        ..base
                    }));
                }
            }
        }
    }
    if !irregular {
        passes.push(None);
    }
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
            .map(|p| {
                format!(
                    ", {}, merge cap {}, expand work {}, sub-min {}",
                    p.name(),
                    p.merge_cap,
                    p.expand_work,
                    p.sub_min
                )
            })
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
            merge_cap: passes.map(|p| p.merge_cap),
            expand_work: passes.map(|p| p.expand_work),
            sub_min: passes.map(|p| p.sub_min),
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
         | density | leaf density | passes | merge cap | expand work | sub-min | memory MiB | bytes/triangle | build ms | host ms | {} | {} |\n|---|---|---|---|---|---|---|---|---|---|{}{}\n",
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
            "| {} | {} | {} | {} | {} | {} | {:.2} | {:.1} | {:.4} | {:.2} | {} | {} |",
            row.density,
            or_dash(row.leaf_density),
            row.passes.unwrap_or("-"),
            or_dash(row.merge_cap),
            or_dash(row.expand_work),
            or_dash(row.sub_min),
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

fn or_dash<T: ToString>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_else(|| "-".into())
}

/// The parameter a sweep's chart runs along: the first of leaf density, merge cap, expansion work
/// and sub-grid threshold that takes more than one value, else the (top) density.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    Density,
    LeafDensity,
    MergeCap,
    ExpandWork,
    SubMin,
}

impl Axis {
    pub fn name(self) -> &'static str {
        match self {
            Axis::Density => "density",
            Axis::LeafDensity => "leaf density",
            Axis::MergeCap => "merge cap",
            Axis::ExpandWork => "expand work",
            Axis::SubMin => "sub-min",
        }
    }

    fn of(self, row: &ParamRow) -> f64 {
        match self {
            Axis::Density => row.density as f64,
            Axis::LeafDensity => row.leaf_density.unwrap_or(row.density) as f64,
            Axis::MergeCap => row.merge_cap.unwrap_or(0) as f64,
            Axis::ExpandWork => row.expand_work.unwrap_or(0) as f64,
            Axis::SubMin => row.sub_min.unwrap_or(0) as f64,
        }
    }
}

pub fn x_axis(r: &ParamSweepResult) -> Axis {
    let varies = |a: Axis| {
        r.rows
            .iter()
            .any(|row| a.of(row) != r.rows.first().map_or(0.0, |f| a.of(f)))
    };
    let two_level = r.rows.iter().any(|row| row.leaf_density.is_some());
    [
        Axis::LeafDensity,
        Axis::MergeCap,
        Axis::ExpandWork,
        Axis::SubMin,
    ]
    .into_iter()
    .find(|&a| two_level && varies(a))
    .unwrap_or(if two_level {
        Axis::LeafDensity
    } else {
        Axis::Density
    })
}

/// Per ray set and for the build, one line over the chart's axis (`x_axis`), one line per value
/// of every other parameter that varies.
pub fn series(r: &ParamSweepResult) -> Vec<Series> {
    let x = x_axis(r);
    // What tells a row's line apart: every parameter but the axis, as its label reads.
    let label = |row: &ParamRow| {
        let mut parts = Vec::new();
        if let Some(leaf) = row.leaf_density {
            parts.push(format!("top {}", row.density));
            if x != Axis::LeafDensity {
                parts.push(format!("leaf {leaf}"));
            }
        }
        if let Some(p) = row.passes {
            parts.push(p.to_string());
        }
        if let (Some(c), true) = (row.merge_cap, x != Axis::MergeCap) {
            parts.push(format!("cap {c}"));
        }
        if let (Some(w), true) = (row.expand_work, x != Axis::ExpandWork) {
            parts.push(format!("work {w}"));
        }
        if let (Some(m), true) = (row.sub_min, x != Axis::SubMin) {
            parts.push(format!("sub-min {m}"));
        }
        parts
    };
    // Only the parameters that vary go into the legend.
    let all: Vec<Vec<String>> = r.rows.iter().map(label).collect();
    let keep: Vec<bool> = (0..all.first().map_or(0, |l| l.len()))
        .map(|k| all.iter().any(|l| l.get(k) != all[0].get(k)))
        .collect();
    let keys: Vec<String> = all
        .iter()
        .map(|l| {
            let parts: Vec<&str> = l
                .iter()
                .zip(&keep)
                .filter(|(_, &k)| k)
                .map(|(p, _)| p.as_str())
                .collect();
            match parts.is_empty() {
                true => String::new(),
                false => format!(" ({})", parts.join(", ")),
            }
        })
        .collect();
    let mut groups: Vec<&String> = Vec::new();
    for k in &keys {
        if !groups.contains(&k) {
            groups.push(k);
        }
    }
    let mut out = Vec::new();
    for tag in groups {
        let rows: Vec<&ParamRow> = r
            .rows
            .iter()
            .zip(&keys)
            .filter(|(_, k)| *k == tag)
            .map(|(row, _)| row)
            .collect();
        out.push(Series {
            name: format!("build{tag}"),
            points: rows
                .iter()
                .map(|row| (x.of(row), row.build.median_ms))
                .collect(),
        });
        for (k, set) in rows[0].sets.iter().enumerate() {
            out.push(Series {
                name: format!("{} rays{tag}", set.name),
                points: rows
                    .iter()
                    .map(|row| (x.of(row), row.sets[k].ms.median_ms))
                    .collect(),
            });
        }
    }
    out
}
