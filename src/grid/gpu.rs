//! GPU grid construction: the paper's six stages, each its own pipeline and timestamp pair.
//!
//! Submission 1: bounds and resolution -> count -> prefix sum; the host then reads the parameter
//! block (resolution, exact 64-bit reference total) and allocates the pair and cell buffers at
//! their exact sizes. Submission 2: write pairs -> radix sort -> cell ranges.

use super::cpu::Grid;
use super::params::{initial_params, GridParams};
use super::scan::Scanner;
use super::sort::{sort_bits, Sorter};
use crate::scene::Scene;
use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, MemoryKind};
use anyhow::{bail, Result};
use serde::Serialize;
use std::time::Instant;

pub const STAGE_NAMES: [&str; 6] = [
    "bounds",
    "count",
    "scan",
    "write pairs",
    "sort",
    "cell ranges",
];

#[derive(Clone, Debug)]
pub struct BuildOptions {
    /// The paper's k: target cells per triangle.
    pub density: f32,
    /// Cap on the total cell count; the device's binding limit lowers it further.
    pub max_cells: u32,
    /// Workgroup size of every build stage.
    pub workgroup: u32,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            density: 5.0,
            max_cells: super::DEFAULT_MAX_CELLS,
            workgroup: 256,
        }
    }
}

/// The scene as the GPU sees it.
pub struct GpuScene {
    pub verts: Buffer,
    pub indices: Buffer,
    pub triangles: u32,
    pub vertices: u32,
}

impl GpuScene {
    pub fn upload(ctx: &Context, scene: &Scene) -> Result<GpuScene> {
        let limit = ctx.max_binding_bytes();
        let vb = scene.positions.len() as u64 * 12;
        let ib = scene.indices.len() as u64 * 12;
        if vb > limit || ib > limit {
            bail!(
                "scene '{}' needs {vb} bytes of vertices and {ib} bytes of indices; this device binds at most {limit} bytes per buffer",
                scene.name
            );
        }
        Ok(GpuScene {
            verts: ctx.upload("vertices", bytemuck::cast_slice(&scene.positions))?,
            indices: ctx.upload("indices", bytemuck::cast_slice(&scene.indices))?,
            triangles: scene.indices.len() as u32,
            vertices: scene.positions.len() as u32,
        })
    }
}

/// The structure traversal reads.
pub struct GpuGrid {
    pub params: GridParams,
    pub params_buf: Buffer,
    pub cells: Buffer,
    pub refs: Buffer,
}

impl GpuGrid {
    pub fn memory_bytes(&self) -> u64 {
        self.params_buf.size + self.cells.size + self.refs.size
    }

    /// Copies the structure back (for tests and statistics).
    pub fn download(&self, ctx: &Context) -> Result<Grid> {
        let cells: Vec<u32> = ctx.read_pod(&self.cells)?;
        Ok(Grid {
            params: self.params,
            cells: cells.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
            refs: ctx.read_pod(&self.refs)?,
        })
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct BuildTimings {
    /// GPU milliseconds of each stage, in STAGE_NAMES order.
    pub stages_ms: [f64; 6],
    /// Sum of the stages (GPU time; excludes the host round trip between submissions).
    pub gpu_total_ms: f64,
    /// Host wall time of the whole build, allocation and the mid-build readback included.
    pub host_ms: f64,
    /// Peak bytes of temporary buffers during the build.
    pub scratch_bytes: u64,
}

/// Every build pipeline, created once per device and workgroup size.
pub struct BuildKernels {
    bounds: Kernel,
    count: Kernel,
    write: Kernel,
    ranges: Kernel,
    pub scanner: Scanner,
    pub sorter: Sorter,
    pub workgroup: u32,
}

impl BuildKernels {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<BuildKernels> {
        let wg = workgroup;
        Ok(BuildKernels {
            bounds: ctx.kernel(&KernelDesc::new("bounds", shaders::BOUNDS, 3, 16).local(wg, 1))?,
            count: ctx.kernel(&KernelDesc::new("count", shaders::COUNT, 4, 4).local(wg, 1))?,
            write: ctx
                .kernel(&KernelDesc::new("write_pairs", shaders::WRITE_PAIRS, 6, 8).local(wg, 1))?,
            ranges: ctx
                .kernel(&KernelDesc::new("cell_ranges", shaders::CELL_RANGES, 2, 4).local(wg, 1))?,
            scanner: Scanner::new(ctx, wg)?,
            sorter: Sorter::new(ctx, wg)?,
            workgroup: wg,
        })
    }

    pub fn build(
        &self,
        ctx: &Context,
        scene: &GpuScene,
        opts: &BuildOptions,
    ) -> Result<(GpuGrid, BuildTimings)> {
        let start = Instant::now();
        let tris = scene.triangles;
        let wg = self.workgroup;
        let limit = ctx.max_binding_bytes();
        let max_cells = opts
            .max_cells
            .min((limit / 8).min(u32::MAX as u64) as u32)
            .max(1);
        if !(opts.density.is_finite() && opts.density > 0.0) {
            bail!("density must be a positive number, got {}", opts.density);
        }
        let timer = ctx.timer(12)?;
        let params_buf = ctx.buffer(
            "grid parameters",
            std::mem::size_of::<GridParams>() as u64,
            MemoryKind::Device,
        )?;
        let counts = ctx.buffer("per-triangle counts", tris as u64 * 4, MemoryKind::Device)?;
        let scan_scratch = self.scanner.scratch(ctx, tris)?;
        let readback = ctx.buffer("parameter readback", params_buf.size, MemoryKind::Readback)?;

        // Submission 1: bounds and resolution, count, prefix sum.
        let mut rec = ctx.recorder()?;
        rec.reset_timer(&timer);
        rec.update(&params_buf, 0, bytemuck::bytes_of(&initial_params()));
        rec.barrier(&[&params_buf]);
        let bounds_groups = tris.div_ceil(wg).min(4096);
        let push: Vec<u8> = [tris, opts.density.to_bits(), max_cells, bounds_groups]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        rec.timestamp(&timer, 0);
        rec.dispatch(
            &self.bounds,
            &[&scene.verts, &scene.indices, &params_buf],
            &push,
            [bounds_groups, 1, 1],
        )?;
        rec.barrier(&[&params_buf]);
        rec.timestamp(&timer, 1);
        rec.timestamp(&timer, 2);
        let tri_push = tris.to_le_bytes();
        let tri_groups = tris.div_ceil(wg);
        rec.dispatch_linear(
            &self.count,
            &[&scene.verts, &scene.indices, &params_buf, &counts],
            &tri_push,
            tri_groups,
        )?;
        rec.barrier(&[&params_buf, &counts]);
        rec.timestamp(&timer, 3);
        rec.timestamp(&timer, 4);
        self.scanner
            .record(&mut rec, &counts, tris, &scan_scratch)?;
        rec.timestamp(&timer, 5);
        rec.copy(&params_buf, &readback, 0, 0, params_buf.size);
        rec.host_barrier(&[&readback]);
        rec.submit_and_wait()?;
        let params: GridParams = bytemuck::pod_read_unaligned(readback.mapped()?);
        drop(scan_scratch);

        let total = params.total_refs();
        let cells = params.cells();
        if total > u32::MAX as u64 || total * 4 > limit {
            bail!(
                "the grid needs {total} cell/triangle references ({} MiB per buffer), more than this device binds ({} MiB); lower --density",
                total * 4 >> 20,
                limit >> 20
            );
        }
        let n = total as u32;
        // Stage buffers, sized exactly to the reference total and the cell count.
        let keys = ctx.buffer("pair cell ids", total * 4, MemoryKind::Device)?;
        let vals = ctx.buffer("pair triangle ids", total * 4, MemoryKind::Device)?;
        let alt_keys = ctx.buffer("pair cell ids (sort)", total * 4, MemoryKind::Device)?;
        let alt_vals = ctx.buffer("pair triangle ids (sort)", total * 4, MemoryKind::Device)?;
        let cell_buf = ctx.buffer("cell ranges", cells * 8, MemoryKind::Device)?;
        let sort_scratch = self.sorter.scratch(ctx, &self.scanner, n)?;
        let scratch_bytes = counts.size + 4 * total * 4 + sort_scratch.bytes();

        // Submission 2: write pairs, sort, cell ranges.
        let mut rec = ctx.recorder()?;
        rec.timestamp(&timer, 6);
        rec.dispatch_linear(
            &self.write,
            &[
                &scene.verts,
                &scene.indices,
                &params_buf,
                &counts,
                &keys,
                &vals,
            ],
            &[tris.to_le_bytes(), n.to_le_bytes()].concat(),
            n.div_ceil(wg),
        )?;
        rec.barrier(&[&keys, &vals]);
        rec.timestamp(&timer, 7);
        rec.timestamp(&timer, 8);
        let bits = sort_bits(cells);
        let primary = self.sorter.record(
            &mut rec,
            &self.scanner,
            &sort_scratch,
            &keys,
            &vals,
            &alt_keys,
            &alt_vals,
            n,
            bits,
        )?;
        rec.timestamp(&timer, 9);
        rec.timestamp(&timer, 10);
        let sorted_keys = if primary { &keys } else { &alt_keys };
        rec.fill(&cell_buf, 0);
        rec.barrier(&[&cell_buf]);
        rec.dispatch_linear(
            &self.ranges,
            &[sorted_keys, &cell_buf],
            &n.to_le_bytes(),
            n.div_ceil(wg),
        )?;
        rec.barrier(&[&cell_buf]);
        rec.timestamp(&timer, 11);
        rec.submit_and_wait()?;

        let ms = timer.elapsed_ms(&[(0, 1), (2, 3), (4, 5), (6, 7), (8, 9), (10, 11)])?;
        let stages_ms = [ms[0], ms[1], ms[2], ms[3], ms[4], ms[5]];
        // Keep the sorted triangle ids; everything else of the build is released here.
        let (refs, _unused) = if primary {
            (vals, alt_vals)
        } else {
            (alt_vals, vals)
        };
        let grid = GpuGrid {
            params,
            params_buf,
            cells: cell_buf,
            refs,
        };
        let timings = BuildTimings {
            stages_ms,
            gpu_total_ms: stages_ms.iter().sum(),
            host_ms: start.elapsed().as_secs_f64() * 1e3,
            scratch_bytes,
        };
        Ok((grid, timings))
    }
}
