//! One rendered frame (or, for `build`, the grid alone): the grid built and the primary rays
//! traced as often as asked, the image shaded, a sample of the hits judged against the float64
//! reference, and every figure gathered in one report.

use crate::backend::gpu_grid::{Built, GpuGridBackend};
use crate::backend::{Backend, BackendOptions, BuildReport, Gpu, Structure};
use crate::grid::GridStats;
use crate::measure::stats::{host_stats, median, stage_stats, total_stat, StageStat, Stat};
use crate::measure::{sample_accuracy, Accuracy};
use crate::scene::{cameras, Camera, Scene};
use crate::traverse::raygen::camera_rays;
use crate::traverse::{TraceMode, TraceOptions};
use anyhow::{bail, Result};
use serde::Serialize;

#[derive(Clone, Debug)]
pub struct FrameOptions {
    pub size: [u32; 2],
    /// Timed runs after one warm-up (1: a single run, no warm-up).
    pub runs: u32,
    /// The scene's own view (or one framing its box) when absent.
    pub camera: Option<Camera>,
    pub backend: BackendOptions,
    /// Primary rays judged against the float64 reference (0: none).
    pub check_rays: u32,
    /// How the image is rendered (its size is `size`).
    pub path: crate::render::path::PathOptions,
}

#[derive(Serialize, Clone, Debug)]
pub struct TraceReport {
    pub width: u32,
    pub height: u32,
    pub rays: u64,
    pub hits: usize,
    pub gpu_ms: f64,
    pub host_ms: f64,
    pub mrays_per_s: f64,
    pub workgroup: [u32; 2],
    pub mode: TraceMode,
    pub accuracy: Accuracy,
    /// Rays the device cut at its loop budget, answered by the CPU mirror (llvmpipe only).
    pub finished_on_cpu: usize,
}

#[derive(Serialize, Clone, Debug)]
pub struct FrameReport {
    pub scene: String,
    pub triangles: usize,
    pub vertices: usize,
    pub load_ms: f64,
    pub runs: usize,
    pub structure: Structure,
    /// The (top-level) grid's density.
    pub density: f32,
    /// The two-level grid's leaf density (0 for the uniform grid).
    pub leaf_density: f32,
    /// Where traversal read the triangles (--triangles).
    pub triangle_layout: crate::grid::TriLayout,
    /// Whether the irregular grid kept a copy of each leaf cell's cell (--cell-copies).
    pub cell_copies: bool,
    /// Resolution of the grid (of the top level of the two-level grid).
    pub grid_resolution: [u32; 3],
    /// Spanning triangles (walls and floors) every ray tests before its walk, and how many spanned
    /// (more than the list holds: none kept).
    pub spanning: u32,
    pub spanning_found: u32,
    pub spanning_capacity: u32,
    pub cells: u64,
    pub cells_capped: bool,
    /// Cell/triangle references of the grid (of its top level).
    pub references: u64,
    pub references_per_triangle: f64,
    /// Leaf cells and leaf references of the two-level grid (0 for the uniform grid).
    pub leaf_cells: u64,
    pub leaf_references: u64,
    /// The irregular grid: its cells after merging, their references, and the merge rounds run
    /// (0 for the other structures).
    pub merged_cells: u64,
    pub merged_references: u64,
    pub merge_rounds: u32,
    /// The slots the merge rounds ran, over all rounds: at most the rounds times the leaf cells,
    /// fewer where the rounds after the first run over work lists (glsl/grid/merge.comp).
    pub merge_runs: u64,
    /// Top cells' blocks merged in shared memory (glsl/grid/merge_blocks.comp), and those of more
    /// than one leaf cell left to the rounds over the grid (0 for the other structures).
    pub merge_blocks_shared: u32,
    pub merge_blocks_left: u32,
    /// Whether this build ran the block pass and the rounds over the grid (a rebuild runs one
    /// of them, as the first build's blocks say).
    pub merge_block_pass: bool,
    pub merge_grid_rounds: bool,
    /// The irregular grid's sub-grids: their sub-cells, the references of the cells that have
    /// them, the candidate pairs of those and the references kept in the sub-cells; and where
    /// the candidates at the density asked for passed their budget and the grid was built at a
    /// lower density or without sub-grids, how many they were (all 0 / null for the other
    /// structures).
    pub sub_cells: u64,
    pub sub_grid_references: u64,
    pub sub_pairs: u64,
    pub sub_references: u64,
    pub sub_pairs_dropped: Option<u64>,
    /// The sub-grid options the grid was built with: `sub_min` (0: none) and `sub_density`.
    pub sub_min: u32,
    pub sub_density: f32,
    /// Whether the two-level or irregular grid's leaf levels may walk in their top cell's frame
    /// (its share of such levels' references passed one half; false for the uniform grid).
    pub cell_frames: bool,
    /// Bytes traversal reads.
    pub structure_bytes: u64,
    pub structure_bytes_per_triangle: f64,
    pub build_scratch_bytes: u64,
    pub build_stages: Vec<StageStat>,
    pub build: Stat,
    pub build_host_ms: f64,
    /// Where the build's host wall time went (buffers, submissions, timestamps: `HostStats`).
    pub build_host: crate::vk::HostStats,
    /// The first build's host wall time and submissions: it reads its sizes back between
    /// submissions, where the timed rebuilds (`runs` > 1) reuse them in one submission.
    pub first_build_host_ms: f64,
    pub first_build_submissions: u64,
    pub stats: Option<GridStats>,
    pub trace: Option<TraceReport>,
    /// The path tracer's passes, rays and buffers.
    pub render: Option<crate::render::path::RenderReport>,
    pub output: Option<String>,
}

/// The builds a frame asks for: the first build, and where `runs` > 1, `runs` rebuilds (the first
/// build is then the warm-up). Rebuilds know the first build's sizes: one submission each.
fn builds(b: &mut GpuGridBackend<'_>, runs: u32) -> Result<(BuildReport, Vec<BuildReport>)> {
    let first = b.build_report().clone();
    let mut v = vec![first.clone()];
    if runs > 1 {
        v = (0..runs).map(|_| b.rebuild()).collect::<Result<_>>()?;
    }
    Ok((first, v))
}

fn report(
    b: &GpuGridBackend<'_>,
    scene: &Scene,
    (first, builds): &(BuildReport, Vec<BuildReport>),
    o: &FrameOptions,
) -> FrameReport {
    let p = b.built().accel().params();
    let tris = scene.triangle_count();
    let (leaf_cells, leaf_references) = match b.built() {
        Built::Uniform(_) => (0, 0),
        Built::TwoLevel(g) => (g.level2.leaf_cells(), g.level2.leaf_refs()),
        Built::Irregular(g) => (g.leaf_cells, g.leaf_refs),
    };
    let (merged_cells, merged_references, merge_rounds, merge_runs) = match b.built() {
        Built::Irregular(g) => (g.cell_count, g.ref_count, g.rounds, g.merge_runs),
        _ => (0, 0, 0, 0),
    };
    let (merge_blocks_shared, merge_blocks_left, pass) = match b.built() {
        Built::Irregular(g) => (g.merge_blocks.merged, g.merge_blocks.left, g.merge_pass),
        _ => (0, 0, Default::default()),
    };
    let (sub_cells, sub_grid_references, sub_pairs, sub_references, sub_pairs_dropped, subs) =
        match b.built() {
            Built::Irregular(g) => (
                g.sub_cell_count,
                g.sub_grid_refs,
                g.sub_pair_count,
                g.ref_count - g.cell_ref_count,
                g.sub_pairs_dropped,
                g.sub_options,
            ),
            _ => (0, 0, 0, 0, None, (0, 0.0)),
        };
    let (sub_min, sub_density) = subs;
    let bytes = b.built().memory_bytes();
    FrameReport {
        scene: scene.name.clone(),
        triangles: tris,
        vertices: scene.positions.len(),
        load_ms: 0.0,
        runs: builds.len(),
        structure: b.structure(),
        density: b.structure().grid_density(&o.backend),
        leaf_density: if b.structure().has_leaves() {
            o.backend.leaf_density
        } else {
            0.0
        },
        triangle_layout: o.backend.triangles,
        cell_copies: matches!(b.built(), Built::Irregular(g) if g.slot_cells.is_some()),
        grid_resolution: [p.res[0], p.res[1], p.res[2]],
        spanning: p.spanning(),
        spanning_found: p.span[1],
        spanning_capacity: p.span[0],
        cells: p.cells(),
        cells_capped: p.clamped(),
        references: p.total_refs(),
        references_per_triangle: p.total_refs() as f64 / tris.max(1) as f64,
        leaf_cells,
        leaf_references,
        merged_cells,
        merged_references,
        merge_rounds,
        merge_runs,
        merge_blocks_shared,
        merge_blocks_left,
        merge_block_pass: pass.blocks,
        merge_grid_rounds: pass.grid,
        sub_cells,
        sub_grid_references,
        sub_pairs,
        sub_references,
        sub_pairs_dropped,
        sub_min,
        sub_density,
        cell_frames: b.built().accel().cell_frames(),
        structure_bytes: bytes,
        structure_bytes_per_triangle: bytes as f64 / tris.max(1) as f64,
        build_scratch_bytes: builds.iter().map(|r| r.scratch_bytes).max().unwrap_or(0),
        build_stages: stage_stats(builds),
        build: total_stat(builds),
        build_host_ms: median(builds.iter().map(|r| r.host_ms).collect()),
        build_host: host_stats(builds),
        first_build_host_ms: first.host_ms,
        first_build_submissions: first.host.submissions,
        stats: None,
        trace: None,
        render: None,
        output: None,
    }
}

/// Builds the grid and reports it with its statistics (cells, occupancy), tracing nothing.
pub fn build_only(gpu: &Gpu, scene: &Scene, o: &FrameOptions) -> Result<FrameReport> {
    let mut b = GpuGridBackend::new(gpu, scene, &o.backend)?;
    let builds = builds(&mut b, o.runs)?;
    let mut r = report(&b, scene, &builds, o);
    let tris = scene.triangle_count();
    r.stats = Some(match b.built() {
        Built::Uniform(g) => g.download(&gpu.ctx)?.stats(tris),
        Built::TwoLevel(g) => g.download(&gpu.ctx)?.stats(tris),
        Built::Irregular(g) => g.download(&gpu.ctx)?.stats(tris),
    });
    b.finish()?;
    Ok(r)
}

/// Builds, traces the primary rays (timed, and judged against the float64 reference), and
/// renders one frame with the path tracer; `progress` is told each finished sample.
pub fn render(
    gpu: &Gpu,
    scene: &Scene,
    o: &FrameOptions,
    progress: impl FnMut(u32),
) -> Result<(FrameReport, crate::render::path::RenderedImage)> {
    let camera = o.camera.unwrap_or_else(|| cameras::default_view(scene));
    camera.check()?;
    let [w, h] = o.size;
    let mut b = GpuGridBackend::new(gpu, scene, &o.backend)?;
    let builds = builds(&mut b, o.runs)?;
    let repeats = if o.runs > 1 { o.runs + 1 } else { 1 };
    let mut times = Vec::new();
    let mut hits = Vec::new();
    let mut finished_on_cpu = 0;
    for _ in 0..repeats {
        let r = b.trace_camera(&camera, w, h)?;
        times.push((r.gpu_ms, r.host_ms));
        hits = r.hits;
        finished_on_cpu = r.cut_rays;
    }
    if o.runs > 1 {
        times.remove(0);
    }
    b.finish()?;
    let path = crate::render::path::PathOptions {
        width: w,
        height: h,
        ..o.path.clone()
    };
    let img = crate::render::path::render_path(&gpu.ctx, &mut b, scene, &camera, &path, progress)?;
    let accuracy = if o.check_rays > 0 {
        sample_accuracy(
            scene,
            &camera_rays(&camera, w, h),
            &hits,
            o.check_rays as usize,
        )
    } else {
        Accuracy::default()
    };
    let gpu_ms = median(times.iter().map(|t| t.0).collect());
    let rays = w as u64 * h as u64;
    let mut r = report(&b, scene, &builds, o);
    let t: &TraceOptions = &o.backend.trace;
    r.trace = Some(TraceReport {
        width: w,
        height: h,
        rays,
        hits: hits.iter().filter(|h| h.is_hit()).count(),
        gpu_ms,
        host_ms: median(times.iter().map(|t| t.1).collect()),
        mrays_per_s: crate::measure::stats::mrays_per_s(rays as usize, gpu_ms),
        workgroup: t.workgroup,
        mode: t.mode,
        accuracy,
        finished_on_cpu,
    });
    r.render = Some(img.report.clone());
    Ok((r, img))
}

/// Fails, with the counts, when the frame's accuracy check found wrong answers.
pub fn check(r: &FrameReport) -> Result<()> {
    if let Some(t) = &r.trace {
        let a = &t.accuracy;
        if a.false_misses + a.false_hits + a.wrong_ids > 0 {
            bail!(
                "accuracy check failed: of {} primary rays checked against the float64 reference, {} false misses, {} false hits, {} wrong triangles",
                a.rays, a.false_misses, a.false_hits, a.wrong_ids
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame whose accuracy check found wrong answers fails with the counts.
    #[test]
    fn a_failed_check_is_an_error_with_the_counts() {
        let mut r = FrameReport {
            scene: "s".into(),
            triangles: 1,
            vertices: 3,
            load_ms: 0.0,
            runs: 1,
            structure: Structure::Uniform,
            density: 5.0,
            leaf_density: 0.0,
            triangle_layout: crate::grid::TriLayout::Indexed,
            cell_copies: false,
            grid_resolution: [1, 1, 1],
            spanning: 0,
            spanning_found: 0,
            spanning_capacity: 0,
            cells: 1,
            cells_capped: false,
            references: 1,
            references_per_triangle: 1.0,
            leaf_cells: 0,
            leaf_references: 0,
            merged_cells: 0,
            cell_frames: false,
            merged_references: 0,
            merge_rounds: 0,
            merge_runs: 0,
            merge_blocks_shared: 0,
            merge_blocks_left: 0,
            merge_block_pass: false,
            merge_grid_rounds: false,
            sub_cells: 0,
            sub_grid_references: 0,
            sub_pairs: 0,
            sub_references: 0,
            sub_pairs_dropped: None,
            sub_min: 0,
            sub_density: 0.0,
            structure_bytes: 1,
            structure_bytes_per_triangle: 1.0,
            build_scratch_bytes: 0,
            build_stages: Vec::new(),
            build: Stat::default(),
            build_host_ms: 0.0,
            build_host: Default::default(),
            first_build_host_ms: 0.0,
            first_build_submissions: 0,
            stats: None,
            render: None,
            trace: None,
            output: None,
        };
        assert!(check(&r).is_ok());
        let accuracy = Accuracy {
            rays: 100,
            must_hit: 90,
            false_misses: 90,
            false_hits: 2,
            ..Default::default()
        };
        r.trace = Some(TraceReport {
            width: 1,
            height: 1,
            rays: 1,
            hits: 0,
            gpu_ms: 1.0,
            host_ms: 1.0,
            mrays_per_s: 0.0,
            workgroup: [8, 8],
            mode: TraceMode::Plain,
            accuracy,
            finished_on_cpu: 0,
        });
        let e = check(&r).unwrap_err().to_string();
        assert!(
            e.contains("90 false misses") && e.contains("2 false hits"),
            "{e}"
        );
    }
}
