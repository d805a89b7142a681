//! `gridray sweep --densities / --top-densities / --leaf-densities / --passes / --merge-caps /
//! --expand-works / --sub-mins`: the library measures every combination and formats it (measure::params); this
//! prints the table and plots traversal and build time against the parameter swept.

use super::args::SweepArgs;
use super::output::{json, load_scene, open_gpu, settler, structure_options};
use crate::measure::params::{markdown, run as measure, series, x_axis, ParamSweep};
use crate::measure::plot::line_plot;
use crate::measure::report::{write_text, Header};
use crate::measure::runner::Plan;
use crate::traverse::TraceOptions;
use anyhow::Result;

/// Whether the command line asks for a density sweep rather than a launch sweep.
pub fn wanted(a: &SweepArgs) -> bool {
    !(a.densities.is_empty()
        && a.top_densities.is_empty()
        && a.leaf_densities.is_empty()
        && a.passes.is_empty()
        && a.merge_caps.is_empty()
        && a.expand_works.is_empty()
        && a.sub_mins.is_empty())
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
        passes: a.passes.clone(),
        merge_caps: a.merge_caps.clone(),
        expand_works: a.expand_works.clone(),
        sub_mins: a.sub_mins.clone(),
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
        let x = x_axis(&r);
        let title = format!(
            "{}: {} grid, GPU ms against {} ({})",
            r.scene,
            r.structure.name(),
            x.name(),
            gpu.ctx.info.name
        );
        line_plot(p, &title, x.name(), "GPU ms", &series(&r), true, true)?;
    }
    let header = || Header::new(Some(&gpu.ctx.info), vec![scene.name.clone()]);
    if !json(&a.json, header, &r)? {
        print!("{md}");
    }
    Ok(())
}
