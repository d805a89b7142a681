//! Argument definitions.

use crate::traverse::{Intersector, TraceMode};
use anyhow::{bail, Result};
use clap::{Args, Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "gridray",
    version,
    about = "Vulkan ray tracer over a uniform grid built on the GPU"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Build the grid, trace one primary ray per pixel, write a PNG and print GPU timings.
    Render(RenderArgs),
    /// Build the grid only and print per-stage timings and grid statistics.
    Build(RenderArgs),
    /// List Vulkan devices with the properties and limits gridray uses.
    Devices(DeviceArgs),
    /// Trace rays from a RAYS file and write a HITS file (formats in the README).
    Trace(TraceArgs),
    /// Speed and error of every intersector, traversal variant and backend on the same rays.
    Accuracy(AccuracyArgs),
    /// Build and trace benchmark over scenes (the paper's Table 2), with the CPU version and targets.
    Bench(BenchArgs),
    /// Traversal time per workgroup shape and subgroup size (the paper's Table 3), build per workgroup size.
    Sweep(SweepArgs),
    /// Build and traversal time against triangle count for procedural scene families.
    Scaling(ScalingArgs),
}

#[derive(Args, Debug, Clone)]
pub struct ScalingArgs {
    /// Comma-separated triangle counts (1000, 10k, 2.5M, ...).
    #[arg(long, default_value = "1k,10k,100k,1M,10M")]
    pub sizes: String,
    /// Families to run (default: all).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = super::scaling::default_families())]
    pub families: Vec<crate::scene::procedural::Family>,
    #[arg(long, default_value = "1024x1024", value_parser = parse_pair)]
    pub size: [u32; 2],
    #[arg(long, default_value_t = 3)]
    pub runs: u32,
    #[arg(long)]
    pub markdown: Option<std::path::PathBuf>,
    /// PNG plot of build and traversal time against triangles (log-log).
    #[arg(long)]
    pub plot: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub gpu: GpuArgs,
}

#[derive(Args, Debug, Clone)]
pub struct SweepArgs {
    /// OBJ or OBJ.gz file, or `builtin`.
    pub scene: String,
    /// Comma-separated workgroup shapes XxY.
    #[arg(long, default_value = super::sweep::DEFAULT_SHAPES)]
    pub workgroups: String,
    /// Comma-separated subgroup sizes to require (default: every size the device can select).
    #[arg(long)]
    pub subgroup_sizes: Option<String>,
    #[arg(long, default_value = "1024x1024", value_parser = parse_pair)]
    pub size: [u32; 2],
    #[arg(long, default_value_t = 5)]
    pub runs: u32,
    #[arg(long, value_enum, default_value_t = TraceMode::Plain)]
    pub mode: TraceMode,
    #[arg(long)]
    pub csv: Option<std::path::PathBuf>,
    #[arg(long)]
    pub markdown: Option<std::path::PathBuf>,
    /// PNG plot of traversal time against invocations per workgroup.
    #[arg(long)]
    pub plot: Option<std::path::PathBuf>,
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gpu: GpuArgs,
}

#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    /// Scenes (OBJ files or `builtin`); default: the built-in scene and every shared scene found.
    pub scenes: Vec<String>,
    /// Where the shared scenes are looked for.
    #[arg(long, default_value = "../shared/scenes")]
    pub scene_dir: std::path::PathBuf,
    /// Rays per set: WxH (primary rays from inside and outside; as many random rays).
    #[arg(long, default_value = "1024x1024", value_parser = parse_pair)]
    pub size: [u32; 2],
    #[arg(long, default_value_t = 5)]
    pub runs: u32,
    #[arg(long, default_value = "16x16", value_parser = parse_pair)]
    pub workgroup: [u32; 2],
    #[arg(long, value_enum, default_value_t = TraceMode::Plain)]
    pub mode: TraceMode,
    /// Skip the CPU version.
    #[arg(long)]
    pub no_cpu: bool,
    /// Also run Embree and the driver's ray-tracing pipeline on the same rays (where available),
    /// with every backend's error against the float64 reference.
    #[arg(long)]
    pub peers: bool,
    /// With --peers: rays per set checked against the float64 brute-force reference.
    #[arg(long, default_value_t = 1000)]
    pub reference_rays: usize,
    #[arg(long)]
    pub json: Option<std::path::PathBuf>,
    #[arg(long)]
    pub markdown: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub gpu: GpuArgs,
}

#[derive(Args, Debug, Clone)]
pub struct AccuracyArgs {
    /// OBJ or OBJ.gz file, or `builtin`.
    pub scene: String,
    /// A RAYS file to use instead of the generated primary, random and vertex-aimed rays.
    #[arg(long)]
    pub rays: Option<std::path::PathBuf>,
    /// Rays checked against the float64 brute-force reference, split evenly over the ray kinds.
    #[arg(long, default_value_t = 3000)]
    pub reference_rays: usize,
    /// Primary rays: a SIDE x SIDE image.
    #[arg(long, default_value_t = 512)]
    pub side: u32,
    /// Random and vertex-aimed rays: this many of each.
    #[arg(long, default_value_t = 1 << 16)]
    pub per_kind: usize,
    /// Timed GPU runs after one warm-up (CPU: at most 3).
    #[arg(long, default_value_t = 3)]
    pub runs: u32,
    #[arg(long, default_value_t = 5.0)]
    pub density: f32,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[arg(long)]
    pub json: bool,
    /// Also write the table to this markdown file.
    #[arg(long)]
    pub markdown: Option<std::path::PathBuf>,
    /// Print each ray counted as an error, with the reference's answer.
    #[arg(long)]
    pub explain: bool,
}

#[derive(Args, Debug, Clone)]
pub struct TraceArgs {
    /// OBJ or OBJ.gz file, or `builtin`.
    pub scene: String,
    /// Input rays: float32 ox oy oz tmin dx dy dz tmax per ray, little-endian, no header.
    #[arg(long)]
    pub rays: std::path::PathBuf,
    /// Output hits: float32 t, uint32 triangle, float32 u, v per ray.
    #[arg(long)]
    pub hits: std::path::PathBuf,
    #[arg(long, value_enum, default_value_t = super::trace::Backend::Gpu)]
    pub backend: super::trace::Backend,
    #[arg(long, value_enum, default_value_t = Intersector::Watertight)]
    pub intersect: Intersector,
    /// Occlusion queries: report any hit in [tmin, tmax] instead of the closest.
    #[arg(long)]
    pub any_hit: bool,
    /// Rays per batch (the device's binding limit may lower it).
    #[arg(long, default_value_t = 1 << 20)]
    pub batch: usize,
    #[arg(long, default_value_t = 5.0)]
    pub density: f32,
    #[arg(long, default_value_t = crate::grid::DEFAULT_MAX_CELLS)]
    pub max_cells: u32,
    #[arg(long, value_enum, default_value_t = TraceMode::Subgroup)]
    pub mode: TraceMode,
    #[arg(long, default_value = "8x8", value_parser = parse_pair)]
    pub workgroup: [u32; 2],
    #[arg(long, default_value_t = 1024)]
    pub persistent_groups: u32,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[arg(long)]
    pub json: bool,
}

/// Device choice and validation, shared by every command that uses the GPU.
#[derive(Args, Debug, Clone, Default)]
pub struct GpuArgs {
    /// Vulkan device: index or name substring (see `gridray devices`).
    #[arg(long)]
    pub device: Option<String>,
    /// Enable the Khronos validation layer with synchronisation validation; any message fails the run.
    #[arg(long)]
    pub validate: bool,
}

#[derive(Args, Debug, Clone)]
pub struct DeviceArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// OBJ or OBJ.gz file; `builtin` or nothing for the built-in room.
    pub scene: Option<String>,
    /// Output PNG.
    #[arg(short, long, default_value = "render.png")]
    pub output: std::path::PathBuf,
    /// Image size WxH.
    #[arg(long, default_value = "512x512", value_parser = parse_pair)]
    pub size: [u32; 2],
    /// Grid density k of the paper's equation 1 (target cells per triangle).
    #[arg(long, default_value_t = 5.0)]
    pub density: f32,
    /// Cap on the grid's total cell count (the device's binding limit may lower it).
    #[arg(long, default_value_t = crate::grid::DEFAULT_MAX_CELLS)]
    pub max_cells: u32,
    /// Traversal workgroup shape XxY.
    #[arg(long, default_value = "8x8", value_parser = parse_pair)]
    pub workgroup: [u32; 2],
    /// Workgroup size of the build stages.
    #[arg(long, default_value_t = 256)]
    pub build_workgroup: u32,
    /// Traversal variant.
    #[arg(long, value_enum, default_value_t = TraceMode::Subgroup)]
    pub mode: TraceMode,
    /// Ray-triangle test.
    #[arg(long, value_enum, default_value_t = Intersector::Watertight)]
    pub intersect: Intersector,
    /// Workgroups launched by the subgroup (persistent) variant.
    #[arg(long, default_value_t = 1024)]
    pub persistent_groups: u32,
    /// Require this subgroup size for traversal (devices with subgroup size control).
    #[arg(long)]
    pub subgroup_size: Option<u32>,
    /// Camera EYE:TARGET[:UP[:FOV]], each point x,y,z (default: the scene's own, or one framing its box).
    #[arg(long)]
    pub camera: Option<String>,
    #[command(flatten)]
    pub gpu: GpuArgs,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Repeat build and trace this many times after one warm-up run and report medians.
    #[arg(long, default_value_t = 1)]
    pub runs: u32,
    /// Primary rays checked against a float64 brute-force reference (0: skip the check).
    #[arg(long, default_value_t = 1024)]
    pub check_rays: u32,
}

pub fn parse_pair(s: &str) -> Result<[u32; 2]> {
    let (a, b) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| anyhow::anyhow!("'{s}' is not of the form AxB"))?;
    let a: u32 = a
        .trim()
        .parse()
        .map_err(|_| anyhow::anyhow!("'{s}': '{a}' is not a positive integer"))?;
    let b: u32 = b
        .trim()
        .parse()
        .map_err(|_| anyhow::anyhow!("'{s}': '{b}' is not a positive integer"))?;
    if a == 0 || b == 0 {
        bail!("'{s}': both numbers must be at least 1");
    }
    Ok([a, b])
}
