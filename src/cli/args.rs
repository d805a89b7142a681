//! Argument definitions. Defaults differ between commands on purpose, and each says so: `render`
//! and `trace` use the fastest launch (subgroup, 8x8); `bench`, `sweep` and `scaling` the paper's
//! plain 2D launch (16x16), so their figures compare with its tables.

use crate::backend::{BackendKind, Structure};
use crate::scene::procedural::Family;
use crate::traverse::{Intersector, TraceMode};
use anyhow::{bail, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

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
    /// Build the structure, path trace the scene on the GPU, write a PNG or EXR and print per-pass
    /// GPU timings (and the primary rays' traversal and accuracy).
    Render(RenderArgs),
    /// Image error against GPU time: a reference, then renders at 1, 2, 4, ... samples per pixel.
    Converge(ConvergeArgs),
    /// Build the grid only and print per-stage timings and grid statistics.
    Build(BuildArgs),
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

/// `--json [FILE]`: the report in the schema of the README; a bare `--json` or `-` is stdout.
#[derive(Args, Debug, Clone, Default)]
pub struct JsonArg {
    /// Write the JSON report to FILE (`-` or nothing: stdout).
    #[arg(long, value_name = "FILE", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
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
    /// Print, on stderr, the driver's statistics of every compute pipeline as it is created
    /// (registers, shared and local memory, ..., as the driver names them), where the device
    /// reports them (`gridray devices` says whether it does).
    #[arg(long)]
    pub kernel_stats: bool,
}

/// Which structure gridray builds, and its parameters.
#[derive(Args, Debug, Clone)]
pub struct StructureArgs {
    /// Acceleration structure of gridray's backends (bench: a comma-separated list, each
    /// measured; the first is the one the tables detail). Default: irregular for render, whose
    /// frames it traces 1.09-1.73x faster for a build of a few milliseconds more; two-level
    /// elsewhere, which builds 2.0-3.3x faster.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub structure: Vec<Structure>,
    /// Two-level grid: top-level cells per triangle.
    #[arg(long, default_value_t = crate::grid::two_level::DEFAULT_TOP_DENSITY)]
    pub top_density: f32,
    /// Two-level and irregular grids: leaf cells per reference of a top cell (default: the
    /// --prefer preset's, 6 for fast-trace and 2.4 for fast-build).
    #[arg(long)]
    pub leaf_density: Option<f32>,
    /// What the leaf density and the triangles' layout are chosen for where --leaf-density and
    /// --triangles are not given: fast-trace (denser leaves, builds 1.1-2.2x as long, renders a
    /// path tracer's frame up to 1.21x as fast on the H100; and a copy of the triangles, 1-2% more)
    /// or fast-build. Default: fast-trace for render, which traces its structure for every
    /// sample and bounce; fast-build elsewhere.
    #[arg(long, value_enum)]
    pub prefer: Option<crate::grid::two_level::Prefer>,
    /// Where traversal reads the triangles: indexed (the scene's indices and vertices), by-triangle
    /// (a 48-byte copy of each triangle, read at its reference) or by-reference (a 48-byte copy per
    /// reference, read instead of it). Default: the --prefer preset's, by-triangle for fast-trace
    /// and indexed for fast-build.
    #[arg(long, value_enum)]
    pub triangles: Option<crate::grid::TriLayout>,
    /// Two-level and irregular grids: the most spanning triangles (walls and floors whose box
    /// covers a quarter of the top grid's largest cross-section) kept out of the cells in a list
    /// that every ray tests before its walk; where more span, none is (0: none; default: the
    /// --prefer preset's, 16 for fast-trace and 0 for fast-build)
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=crate::grid::two_level::MAX_SPANNING as i64))]
    pub spanning: Option<u32>,
    /// Irregular grid: keep the two-level grid's leaf cells unmerged.
    #[arg(long)]
    pub no_merge: bool,
    /// Irregular grid: keep every cell's box as merged, unexpanded.
    #[arg(long)]
    pub no_expand: bool,
    /// Irregular grid: two cells merge only if their lists hold at most this many references
    /// together (it bounds the merge kernel's list walks)
    #[arg(long, default_value_t = crate::grid::irregular::rules::MERGE_LIST_CAP,
          value_parser = clap::value_parser!(u32).range(0..=crate::grid::irregular::rules::MAX_CAP as i64))]
    pub merge_cap: u32,
    /// Irregular grid: work one cell's expansion may spend (leaf cells looked at plus list entries
    /// compared)
    #[arg(long, default_value_t = crate::grid::irregular::rules::EXPAND_WORK,
          value_parser = clap::value_parser!(u32).range(0..=crate::grid::irregular::rules::MAX_CAP as i64))]
    pub expand_work: u32,
    /// Irregular grid: a cell of one leaf cell with at least this many references gets a
    /// sub-grid walked inside it (0: none)
    #[arg(long, default_value_t = crate::grid::irregular::rules::SUB_MIN)]
    pub sub_min: u32,
    /// Irregular grid: sub-cells per reference of a cell with a sub-grid (its resolution is the
    /// largest power of two up to 16 whose cube this allows)
    #[arg(long, default_value_t = crate::grid::irregular::rules::SUB_DENSITY)]
    pub sub_density: f32,
    /// Irregular grid: keep a copy of each leaf cell's cell (20 bytes per leaf cell), so that a
    /// walk's step reads it in one load instead of the cell's id, then the cell (true or false;
    /// default: the --prefer preset's, true for fast-trace)
    #[arg(long, value_name = "BOOL")]
    pub cell_copies: Option<bool>,
}

impl StructureArgs {
    /// The structures asked for, or the command's `default` where none was.
    pub fn list(&self, default: Structure) -> Vec<Structure> {
        if self.structure.is_empty() {
            vec![default]
        } else {
            self.structure.clone()
        }
    }

    /// The one structure a command other than bench builds (`default` where none was asked for).
    pub fn single(&self, default: Structure) -> Result<Structure> {
        match self.list(default).as_slice() {
            [s] => Ok(*s),
            _ => bail!("--structure takes one structure here (bench takes a list)"),
        }
    }

    /// These choices written into backend options (the first structure, or `default`; the leaf
    /// density given, or that of the preset, `prefer` where none was asked for).
    pub fn apply(
        &self,
        o: &mut crate::backend::BackendOptions,
        default: Structure,
        prefer: crate::grid::two_level::Prefer,
    ) {
        o.structure = self.list(default)[0];
        o.top_density = self.top_density;
        let preset = self.prefer.unwrap_or(prefer);
        o.spanning = self.spanning.unwrap_or_else(|| preset.spanning());
        o.leaf_density = self.leaf_density.unwrap_or_else(|| preset.leaf_density());
        o.triangles = self
            .triangles
            .unwrap_or_else(|| crate::grid::TriLayout::or_env(preset.triangles()));
        o.irregular = crate::grid::irregular::IrregularOptions {
            merge: !self.no_merge,
            expand: !self.no_expand,
            merge_cap: self.merge_cap,
            expand_work: self.expand_work,
            arena_slack: None,
            sub_min: self.sub_min,
            sub_density: self.sub_density,
            cell_copies: self.cell_copies.unwrap_or_else(|| preset.cell_copies()),
            merge_lists_from: None,
            merge_block_words: None,
            expand_layout: None,
        };
    }
}

/// How the grid is built.
#[derive(Args, Debug, Clone)]
pub struct GridArgs {
    /// Uniform grid density k of the paper's equation 1 (target cells per triangle).
    #[arg(long, default_value_t = 5.0)]
    pub density: f32,
    #[command(flatten)]
    pub structure: StructureArgs,
    /// Cap on the grid's total cell count (the device's binding limit may lower it).
    #[arg(long, default_value_t = crate::grid::DEFAULT_MAX_CELLS)]
    pub max_cells: u32,
    /// Workgroup size of the build stages.
    #[arg(long, default_value_t = 256)]
    pub build_workgroup: u32,
    /// How builds are timed: a timestamp pair per stage (their sum is the build), or one per
    /// whole submission with none between the stages, as the driver's build is timed.
    #[arg(long, value_enum, default_value_t = crate::grid::BuildTiming::Stages)]
    pub build_timing: crate::grid::BuildTiming,
}

/// How rays are traversed (render and trace; default: the subgroup variant, 8x8).
#[derive(Args, Debug, Clone)]
pub struct TraversalArgs {
    /// Traversal workgroup shape XxY.
    #[arg(long, default_value = "8x8", value_parser = parse_pair)]
    pub workgroup: [u32; 2],
    /// Traversal variant.
    #[arg(long, value_enum, default_value_t = TraceMode::Subgroup)]
    pub mode: TraceMode,
    /// Ray-triangle test.
    #[arg(long, value_enum, default_value_t = Intersector::Watertight)]
    pub intersect: Intersector,
    /// Workgroups launched by the subgroup (persistent) variant (0: enough for 4,096 subgroups,
    /// whatever the workgroup shape).
    #[arg(long, default_value_t = 0)]
    pub persistent_groups: u32,
    /// Require this subgroup size for traversal (devices with subgroup size control).
    #[arg(long)]
    pub subgroup_size: Option<u32>,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// OBJ or OBJ.gz file; `builtin` or nothing for the built-in room.
    pub scene: Option<String>,
    /// Output image: .png (tone-mapped sRGB) or .exr (linear float RGB).
    #[arg(short, long, default_value = "render.png")]
    pub output: PathBuf,
    /// Samples per pixel (stratified within the pixel).
    #[arg(long, default_value_t = 16)]
    pub spp: u32,
    #[command(flatten)]
    pub path: PathArgs,
    /// Image size WxH.
    #[arg(long, default_value = "512x512", value_parser = parse_pair)]
    pub size: [u32; 2],
    /// Camera EYE:TARGET[:UP[:FOV]], each point x,y,z (default: the scene's own, or one framing its box).
    #[arg(long)]
    pub camera: Option<String>,
    /// Primary rays checked against a float64 brute-force reference (0: skip the check); any
    /// wrong answer fails the run.
    #[arg(long, default_value_t = 1024)]
    pub check_rays: u32,
    /// Repeat build and trace this many times after one warm-up run and report medians.
    #[arg(long, default_value_t = 1)]
    pub runs: u32,
    #[command(flatten)]
    pub grid: GridArgs,
    #[command(flatten)]
    pub traversal: TraversalArgs,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub json: JsonArg,
}

#[derive(Args, Debug, Clone)]
pub struct ConvergeArgs {
    /// OBJ or OBJ.gz file; `builtin` or nothing for the built-in room.
    pub scene: Option<String>,
    #[arg(long, default_value = "128x128", value_parser = parse_pair)]
    pub size: [u32; 2],
    /// Camera EYE:TARGET[:UP[:FOV]] (default: the scene's own, or one framing its box).
    #[arg(long)]
    pub camera: Option<String>,
    /// A linear EXR of the same size to measure against, instead of rendering a reference.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Samples per pixel of the rendered reference.
    #[arg(long, default_value_t = 1024)]
    pub reference_spp: u32,
    /// Largest samples per pixel (a power of two; every power of two up to it is measured).
    #[arg(long, default_value_t = 64)]
    pub max_spp: u32,
    #[command(flatten)]
    pub path: PathArgs,
    /// PNG plot of relative MSE against GPU time (log-log).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub grid: GridArgs,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub json: JsonArg,
}

/// How paths are traced (render and converge).
#[derive(Args, Debug, Clone)]
pub struct PathArgs {
    /// What each pixel shows: path tracing, direct light only, ambient occlusion, or normals.
    #[arg(long, value_enum, default_value_t = crate::render::path::ShadeMode::Path)]
    pub shade: crate::render::path::ShadeMode,
    /// Surface interactions a path may scatter at (Russian roulette from the third).
    #[arg(long, default_value_t = 8)]
    pub bounces: u32,
    /// Seed of the samples: the same seed on the same device gives the same image, bit for bit.
    #[arg(long, default_value_t = 1)]
    pub seed: u32,
}

impl PathArgs {
    /// The path tracer's options for a `size` image at `spp` samples per pixel.
    pub fn options(&self, size: [u32; 2], spp: u32) -> crate::render::path::PathOptions {
        crate::render::path::PathOptions {
            width: size[0],
            height: size[1],
            spp,
            bounces: self.bounces,
            seed: self.seed,
            mode: self.shade,
            ..Default::default()
        }
    }
}

#[derive(Args, Debug, Clone)]
pub struct BuildArgs {
    /// OBJ or OBJ.gz file; `builtin` or nothing for the built-in room.
    pub scene: Option<String>,
    /// Repeat the build this many times after one warm-up run and report medians.
    #[arg(long, default_value_t = 1)]
    pub runs: u32,
    #[command(flatten)]
    pub grid: GridArgs,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub json: JsonArg,
}

#[derive(Args, Debug, Clone)]
pub struct TraceArgs {
    /// OBJ or OBJ.gz file, or `builtin`.
    pub scene: String,
    /// Input rays: float32 ox oy oz tmin dx dy dz tmax per ray, little-endian, no header.
    #[arg(long)]
    pub rays: PathBuf,
    /// Output hits: float32 t, uint32 triangle, float32 u, v per ray.
    #[arg(long)]
    pub hits: PathBuf,
    #[arg(long, value_enum, default_value_t = BackendKind::Gpu)]
    pub backend: BackendKind,
    /// Occlusion queries: report any hit in [tmin, tmax] instead of the closest.
    #[arg(long)]
    pub any_hit: bool,
    /// Rays per batch (the backend's limit may lower it).
    #[arg(long, default_value_t = 1 << 20)]
    pub batch: usize,
    #[command(flatten)]
    pub grid: GridArgs,
    #[command(flatten)]
    pub traversal: TraversalArgs,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub json: JsonArg,
}

#[derive(Args, Debug, Clone)]
pub struct AccuracyArgs {
    /// OBJ or OBJ.gz file, or `builtin`.
    pub scene: String,
    /// A RAYS file to use instead of the generated primary, random and vertex-aimed rays.
    #[arg(long)]
    pub rays: Option<PathBuf>,
    /// Rays checked against the float64 brute-force reference, split evenly over the ray kinds.
    #[arg(long, default_value_t = 3000)]
    pub reference_rays: usize,
    /// Primary rays: a SIDE x SIDE image.
    #[arg(long, default_value_t = 512)]
    pub side: u32,
    /// Random and vertex-aimed rays: this many of each.
    #[arg(long, default_value_t = 1 << 16)]
    pub per_kind: usize,
    /// Seed of the random and aimed rays.
    #[arg(long, default_value_t = crate::measure::DEFAULT_SEED)]
    pub seed: u64,
    /// Timed GPU runs after one warm-up (the CPU mirror: one run).
    #[arg(long, default_value_t = 3)]
    pub runs: u32,
    #[arg(long, default_value_t = 5.0)]
    pub density: f32,
    /// Also write the table to this markdown file.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Print each ray counted as an error, with the reference's answer.
    #[arg(long)]
    pub explain: bool,
    #[command(flatten)]
    pub structure: StructureArgs,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub json: JsonArg,
}

#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    /// Scenes (OBJ files or `builtin`); default: the built-in scene and every shared scene found.
    pub scenes: Vec<String>,
    /// Where the shared scenes are looked for (default: $GRIDRAY_SCENES, else ../shared/scenes
    /// beside the working directory or beside the checkout the binary was built in).
    #[arg(long)]
    pub scene_dir: Option<PathBuf>,
    /// Rays per set: WxH (primary rays from inside and outside; as many random rays).
    #[arg(long, default_value = "1024x1024", value_parser = parse_pair)]
    pub size: [u32; 2],
    #[arg(long, default_value_t = 5)]
    pub runs: u32,
    /// Traversal workgroup (default: the paper's plain 16x16 launch).
    #[arg(long, default_value = "16x16", value_parser = parse_pair)]
    pub workgroup: [u32; 2],
    #[arg(long, value_enum, default_value_t = TraceMode::Plain)]
    pub mode: TraceMode,
    /// Seed of the random ray set.
    #[arg(long, default_value_t = crate::measure::DEFAULT_SEED)]
    pub seed: u64,
    /// Skip the CPU mirror.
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
    pub markdown: Option<PathBuf>,
    /// How gridray's builds are timed: a timestamp pair per stage, or one per whole submission
    /// with none between the stages, as the driver's build is timed.
    #[arg(long, value_enum, default_value_t = crate::grid::BuildTiming::Stages)]
    pub build_timing: crate::grid::BuildTiming,
    #[command(flatten)]
    pub structure: StructureArgs,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub json: JsonArg,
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
    /// Traversal variant (default: the paper's plain launch).
    #[arg(long, value_enum, default_value_t = TraceMode::Plain)]
    pub mode: TraceMode,
    #[arg(long)]
    pub csv: Option<PathBuf>,
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// PNG plot of traversal time against invocations per workgroup (with densities: traversal
    /// and build time against the density swept).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Sweep the uniform grid's density instead of launch shapes: comma-separated values.
    #[arg(long, value_delimiter = ',')]
    pub densities: Vec<f32>,
    /// Sweep the two-level grid's top density (with --structure two-level).
    #[arg(long, value_delimiter = ',')]
    pub top_densities: Vec<f32>,
    /// Sweep the two-level grid's leaf density (with --structure two-level).
    #[arg(long, value_delimiter = ',')]
    pub leaf_densities: Vec<f32>,
    /// Sweep the irregular grid's passes (with --structure irregular): any of merge+expand,
    /// merge, expand, none.
    #[arg(long, value_delimiter = ',', value_parser = crate::grid::irregular::IrregularOptions::parse)]
    pub passes: Vec<crate::grid::irregular::IrregularOptions>,
    /// Sweep the irregular grid's merge cap (with --structure irregular): comma-separated values.
    #[arg(long, value_delimiter = ',',
          value_parser = clap::value_parser!(u32).range(0..=crate::grid::irregular::rules::MAX_CAP as i64))]
    pub merge_caps: Vec<u32>,
    /// Sweep the irregular grid's expansion work per cell (with --structure irregular).
    #[arg(long, value_delimiter = ',',
          value_parser = clap::value_parser!(u32).range(0..=crate::grid::irregular::rules::MAX_CAP as i64))]
    pub expand_works: Vec<u32>,
    /// Sweep the irregular grid's sub-grid threshold (with --structure irregular; 0: none).
    #[arg(long, value_delimiter = ',')]
    pub sub_mins: Vec<u32>,
    /// Seed of the random ray set of a density sweep.
    #[arg(long, default_value_t = crate::measure::DEFAULT_SEED)]
    pub seed: u64,
    #[command(flatten)]
    pub structure: StructureArgs,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub json: JsonArg,
}

#[derive(Args, Debug, Clone)]
pub struct ScalingArgs {
    /// Comma-separated triangle counts (1000, 10k, 2.5M, ...).
    #[arg(long, default_value = "1k,10k,100k,1M,10M")]
    pub sizes: String,
    /// Families to run (default: all).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Family::Sphere, Family::Terrain, Family::Soup, Family::Stadium])]
    pub families: Vec<Family>,
    #[arg(long, default_value = "1024x1024", value_parser = parse_pair)]
    pub size: [u32; 2],
    #[arg(long, default_value_t = 3)]
    pub runs: u32,
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// PNG plot of build and traversal time against triangles (log-log).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub structure: StructureArgs,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub json: JsonArg,
}

#[derive(Args, Debug, Clone)]
pub struct DeviceArgs {
    #[command(flatten)]
    pub json: JsonArg,
}

pub fn parse_pair(s: &str) -> Result<[u32; 2]> {
    let (a, b) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| anyhow::anyhow!("'{s}' is not of the form AxB"))?;
    let num = |t: &str| {
        t.trim()
            .parse::<u32>()
            .map_err(|_| anyhow::anyhow!("'{s}': '{t}' is not a positive integer"))
    };
    let (a, b) = (num(a)?, num(b)?);
    if a == 0 || b == 0 {
        bail!("'{s}': both numbers must be at least 1");
    }
    Ok([a, b])
}

pub use crate::scene::procedural::parse_count;

/// Checks that every repetition count is at least 1.
pub fn positive_runs(runs: u32) -> Result<()> {
    if runs == 0 {
        bail!("--runs must be at least 1");
    }
    Ok(())
}
