//! `gridray accuracy`: every variant on the same rays, speed beside error (the library runs it).

use super::args::{positive_runs, AccuracyArgs};
use super::output::{json, load_scene, open_gpu, settler, structure_options};
use crate::backend::BackendOptions;
use crate::measure::accuracy::{self, markdown, Rays};
use crate::measure::generate_rays;
use crate::measure::report::{write_text, Header};
use crate::measure::runner::Plan;
use crate::scene::Camera;
use crate::traverse::io::RayReader;
use anyhow::Result;

pub fn run(a: &AccuracyArgs) -> Result<()> {
    positive_runs(a.runs)?;
    let inputs: Vec<&std::path::Path> = [Some(std::path::Path::new(&a.scene)), a.rays.as_deref()]
        .into_iter()
        .flatten()
        .collect();
    for out in [a.markdown.as_deref(), a.json.json.as_deref()]
        .into_iter()
        .flatten()
    {
        crate::output::refuse_inputs(out, &inputs)?;
    }
    let scene = load_scene(Some(&a.scene))?;
    let r = match &a.rays {
        Some(path) => {
            let mut reader = RayReader::open(path)?;
            let rays = reader.next_batch(reader.total as usize)?;
            let n = rays.len();
            Rays {
                rays,
                kinds: [0..n, n..n, n..n],
            }
        }
        None => {
            let camera = scene.camera.unwrap_or_else(|| {
                let (lo, hi) = scene.bounds();
                Camera::framing(lo, hi)
            });
            let (rays, kinds) = generate_rays(&scene, &camera, a.side, a.per_kind, a.seed);
            Rays { rays, kinds }
        }
    };
    let reference = accuracy::reference(&scene, &r, a.reference_rays, a.explain);
    let gpu = open_gpu(&a.gpu, 256, true)?;
    let mut settle = settler(&gpu)?;
    let mut plan = Plan {
        runs: a.runs,
        settle: &mut settle,
    };
    let base = BackendOptions {
        density: a.density,
        ..structure_options(&a.structure)?
    };
    let report = accuracy::run(&gpu, &scene, &r, &reference, &mut plan, &base)?;
    let table = markdown(&report);
    if let Some(path) = &a.markdown {
        write_text(path, &table)?;
    }
    let header = || Header::new(Some(&gpu.ctx.info), vec![scene.name.clone()]);
    if !json(&a.json, header, &report)? {
        print!("{table}");
    }
    Ok(())
}
