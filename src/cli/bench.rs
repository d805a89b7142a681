//! `gridray bench`: the library measures each scene (measure::bench); this finds the scenes,
//! shows progress and prints the tables.

use super::args::{positive_runs, BenchArgs};
use super::output::{json, load_scene, open_gpu, settler};
use crate::measure::bench::{run_scene, BenchOptions};
use crate::measure::report::{write_text, Header};
use crate::measure::runner::Plan;
use crate::measure::tables::bench_markdown;
use anyhow::Result;
use std::path::Path;

/// Shared scenes looked for when none are named, relative to the scene directory.
const SHARED: [&str; 6] = [
    "bunny/bunny.obj",
    "sponza/sponza.obj.gz",
    "sibenik/sibenik.obj.gz",
    "conference/conference.obj.gz",
    "dragon/dragon.obj.gz",
    "teapot/teapot.obj",
];

/// The scenes to run: those named, else the built-in one and every shared scene found (the
/// missing ones named once).
pub fn scene_list(a: &BenchArgs) -> Vec<String> {
    if !a.scenes.is_empty() {
        return a.scenes.clone();
    }
    let mut v = vec!["builtin".to_string()];
    let Some(dir) = crate::scene::shared_scene_dir(a.scene_dir.as_deref()) else {
        eprintln!("gridray: no shared scene directory found (give --scene-dir or set GRIDRAY_SCENES); running the built-in scene only");
        return v;
    };
    let (found, missing): (Vec<&str>, Vec<&str>) =
        SHARED.iter().partition(|s| dir.join(s).exists());
    v.extend(found.iter().map(|s| dir.join(s).display().to_string()));
    if !missing.is_empty() {
        eprintln!(
            "gridray: skipping {} (not found under {})",
            missing.join(", "),
            dir.display()
        );
    }
    v
}

/// The structures to measure: one, or with --peers several (each a row of the peers table).
fn structures(a: &BenchArgs) -> Result<Vec<crate::backend::Structure>> {
    let s = a.structure.list(crate::backend::Structure::TwoLevel);
    if s.len() > 1 && !a.peers {
        anyhow::bail!("several structures are compared in the peers table: add --peers");
    }
    Ok(s)
}

pub fn run(a: &BenchArgs) -> Result<()> {
    positive_runs(a.runs)?;
    let gpu = open_gpu(&a.gpu, 256, a.peers)?;
    let o = BenchOptions {
        size: a.size,
        runs: a.runs,
        mode: a.mode,
        workgroup: a.workgroup,
        cpu: !a.no_cpu,
        peers: a.peers,
        reference_rays: a.reference_rays,
        seed: a.seed,
        structures: structures(a)?,
        structure_options: {
            let mut s = crate::backend::BackendOptions::default();
            a.structure.apply(
                &mut s,
                crate::backend::Structure::TwoLevel,
                crate::grid::two_level::Prefer::FastBuild,
            );
            s.build_timing = a.build_timing;
            s
        },
    };
    let mut settle = settler(&gpu)?;
    let mut plan = Plan {
        runs: a.runs,
        settle: &mut settle,
    };
    let scenes = scene_list(a);
    let inputs: Vec<&Path> = scenes.iter().map(Path::new).collect();
    for out in [a.markdown.as_deref(), a.json.json.as_deref()]
        .into_iter()
        .flatten()
    {
        crate::output::refuse_inputs(out, &inputs)?;
    }
    let bar = indicatif::ProgressBar::new(scenes.len() as u64);
    let mut results = Vec::new();
    for spec in &scenes {
        bar.set_message(spec.clone());
        let scene = load_scene(Some(spec))?;
        results.push(run_scene(&gpu, &scene, &o, &mut plan)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    gpu.ctx.check_validation()?;
    let mut md = bench_markdown(&gpu.ctx.info, &o, &results);
    if gpu.ctx.info.kind.is_gpu() {
        md.push_str("\nThe GPU was kept busy until its clocks settled before each timed GPU block (src/measure/clock.rs).\n");
    }
    if let Some(p) = &a.markdown {
        write_text(p, &md)?;
    }
    let names = results.iter().map(|r| r.scene.clone()).collect();
    if !json(
        &a.json,
        || Header::new(Some(&gpu.ctx.info), names),
        &results,
    )? {
        print!("{md}");
    }
    Ok(())
}
