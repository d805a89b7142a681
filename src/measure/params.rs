//! The structure-parameter sweep: for every combination of the densities asked for (the uniform
//! grid's k, or the two-level grid's top and leaf densities), the build (stages, GPU and host
//! time, memory) and the traversal of the bench's inside, outside and random ray sets, so that
//! traversal and build time can be charted against each parameter.

use super::raysets::bench_sets;
use super::runner::{measure, Plan};
use super::stats::{StageStat, Stat};
use crate::backend::{self, BackendKind, BackendOptions, Gpu, Structure};
use crate::scene::Scene;
use anyhow::{bail, Result};
use serde::Serialize;

#[derive(Clone, Debug)]
pub struct ParamSweep {
    pub structure: Structure,
    /// Uniform grid densities (its k).
    pub densities: Vec<f32>,
    pub top_densities: Vec<f32>,
    pub leaf_densities: Vec<f32>,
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

/// The (density, leaf density) pairs the sweep runs.
pub fn combinations(o: &ParamSweep) -> Result<Vec<(f32, Option<f32>)>> {
    let d = &o.backend;
    Ok(match o.structure {
        Structure::Uniform => {
            if !o.top_densities.is_empty() || !o.leaf_densities.is_empty() {
                bail!("--top-densities and --leaf-densities are the two-level grid's: add --structure two-level");
            }
            let ks = if o.densities.is_empty() {
                vec![d.density]
            } else {
                o.densities.clone()
            };
            ks.into_iter().map(|k| (k, None)).collect()
        }
        Structure::TwoLevel => {
            if !o.densities.is_empty() {
                bail!("--densities is the uniform grid's; the two-level grid takes --top-densities and --leaf-densities");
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
    for (density, leaf) in combos {
        bar.set_message(match leaf {
            None => format!("density {density}"),
            Some(l) => format!("top {density}, leaf {l}"),
        });
        let mut opts = BackendOptions {
            structure: o.structure,
            ..o.backend.clone()
        };
        match leaf {
            None => opts.density = density,
            Some(l) => (opts.top_density, opts.leaf_density) = (density, l),
        }
        let mut b = backend::create(BackendKind::Gpu, scene, Some(gpu), &opts)?;
        let m = measure(b.as_mut(), &sets, plan, None)?.result;
        let memory = m.memory_bytes.unwrap_or(0);
        rows.push(ParamRow {
            structure: o.structure,
            density,
            leaf_density: leaf,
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
