//! `gridray trace`: rays from a file, hits to a file, through any backend of the one interface.

use super::args::TraceArgs;
use super::output::{backend_options, json, load_scene, open_gpu};
use crate::backend::{self, Backend, Gpu};
use crate::measure::report::Header;
use crate::measure::stats::mrays_per_s;
use crate::output::{refuse_inputs, OutputFile};
use crate::traverse::io::{encode_hits, RayReader};
use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::time::Instant;

#[derive(Serialize)]
struct TraceSummary {
    backend: backend::BackendKind,
    device: String,
    rays: u64,
    hits: u64,
    batches: u32,
    build_ms: f64,
    build_clock: backend::Clock,
    trace_ms: f64,
    wall_ms: f64,
    mrays_per_s: f64,
    /// Rays the device cut at its loop budget, answered by the CPU mirror (llvmpipe only).
    finished_on_cpu: u64,
}

/// Streams the file through `b` in batches; returns (hits, batches, traced ms, rays finished on
/// the CPU mirror).
fn stream(
    b: &mut dyn Backend,
    reader: &mut RayReader,
    writer: &mut OutputFile,
    batch: usize,
    any_hit: bool,
) -> Result<(u64, u32, f64, u64)> {
    let bar = ProgressBar::new(reader.total);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} rays {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let per_batch = batch.min(b.max_batch()).max(1);
    let (mut hits, mut batches, mut ms, mut on_cpu) = (0u64, 0u32, 0.0f64, 0u64);
    let mut bytes = Vec::new();
    loop {
        let rays = reader.next_batch(per_batch)?;
        if rays.is_empty() {
            break;
        }
        let t = b.trace(&rays, any_hit)?;
        ms += t.ms;
        on_cpu += t.finished_on_cpu as u64;
        hits += t.hits.iter().filter(|h| h.is_hit()).count() as u64;
        bytes.clear();
        encode_hits(&t.hits, &mut bytes);
        writer.write(&bytes)?;
        batches += 1;
        bar.inc(rays.len() as u64);
    }
    bar.finish_and_clear();
    Ok((hits, batches, ms, on_cpu))
}

pub fn run(a: &TraceArgs) -> Result<()> {
    if a.batch == 0 {
        bail!("--batch must be at least 1");
    }
    refuse_inputs(&a.hits, &[&a.rays, std::path::Path::new(&a.scene)])?;
    let hits_to_stdout = a.hits.as_os_str() == "-";
    if hits_to_stdout && a.json.json.as_deref().is_some_and(|j| j.as_os_str() == "-") {
        bail!("--hits - and --json - both ask for stdout; give one of them a file");
    }
    let scene = load_scene(Some(&a.scene))?;
    let mut reader = RayReader::open(&a.rays)?;
    let start = Instant::now();
    let gpu: Option<Gpu> = match a.backend.needs_gpu() {
        true => Some(open_gpu(
            &a.gpu,
            a.grid.build_workgroup,
            a.backend == backend::BackendKind::KhrRt,
        )?),
        false => None,
    };
    let mut b = backend::create(
        a.backend,
        &scene,
        gpu.as_ref(),
        &backend_options(
            &a.grid,
            &a.traversal,
            crate::backend::Structure::TwoLevel,
            crate::grid::two_level::Prefer::FastBuild,
        )?,
    )?;
    let mut writer = OutputFile::create(&a.hits)?;
    let (hits, batches, trace_ms, finished_on_cpu) =
        stream(b.as_mut(), &mut reader, &mut writer, a.batch, a.any_hit)?;
    b.finish()?;
    writer.finish()?;
    let s = TraceSummary {
        backend: a.backend,
        device: b.device(),
        rays: reader.total,
        hits,
        batches,
        build_ms: b.build_report().ms,
        build_clock: b.clock(),
        trace_ms,
        wall_ms: start.elapsed().as_secs_f64() * 1e3,
        mrays_per_s: mrays_per_s(reader.total as usize, trace_ms),
        finished_on_cpu,
    };
    if finished_on_cpu > 0 {
        eprintln!("gridray: {finished_on_cpu} rays needed more loop iterations than this device runs in one shader invocation; the CPU mirror of the kernel answered them");
    }
    let header = || Header::new(gpu.as_ref().map(|g| &g.ctx.info), vec![scene.name.clone()]);
    if !json(&a.json, header, &s)? {
        let line = format!(
            "{} rays, {} hits ({} backend on {}, {} batch{}): build {:.3} ms, trace {:.3} ms = {:.2} Mrays/s, wall {:.1} ms; hits in {}",
            s.rays, s.hits, b.label(), s.device, s.batches, if s.batches == 1 { "" } else { "es" }, s.build_ms, s.trace_ms, s.mrays_per_s, s.wall_ms, a.hits.display()
        );
        // With the hits on stdout, the summary goes to stderr.
        if hits_to_stdout {
            eprintln!("{line}");
        } else {
            println!("{line}");
        }
    }
    Ok(())
}
