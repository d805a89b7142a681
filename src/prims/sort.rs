//! GPU key-value LSD radix sort (stage 5), over only the key bits the cell count needs: one
//! histogram, one scan and one stable scatter per digit. Two kernels sets do the scatter:
//! - **ranked**: 8-bit digits, tiles of about 2,048 keys (1,024 from 2^20 keys); each subgroup ranks its keys
//!   by digit with one ballot per digit bit, and one workgroup scan over per-(digit, subgroup) counts
//!   places every key in its tile. Half the passes of 4-bit digits and few barriers per key. The
//!   histogram's scan, where one workgroup cannot do it in one dispatch, is one workgroup per digit
//!   over its column, and each tile adds the digit bases itself: three dispatches per pass
//!   whatever the key count.
//! - **one-sweep**: ranked tiles of about 2,048 keys, with every pass's digit totals counted in one read of the
//!   keys up front and each pass one dispatch, whose tiles find their offsets by decoupled
//!   look-back over the tiles before them (glsl/prims/radix_sweep_scatter.comp); a tile that waits
//!   too long counts its predecessor's digit itself, so no device needs forward progress between
//!   workgroups.
//! - **hybrid** (the default): one-sweep up to `SWEEP_MAX_TILES` one-sweep tiles (262,144 keys),
//!   ranked past that. On GPUs a one-sweep sort that fits `SWEEP_MAX_TILES` tiles of
//!   `RANKED_TILE_SMALL` keys takes those smaller tiles, with kernels of their own.
//! - **split**: 4- or 8-bit digits over tiles of one key per invocation, ordered by one-bit splits
//!   (a workgroup scan per bit): the earlier sort, kept to compare against and for devices whose
//!   shared memory cannot hold a ranked tile.

use super::scan::{ScanScratch, Scanner};
use crate::shaders;
use crate::vk::{Buffer, Context, DeviceKind, Kernel, KernelDesc, MemoryKind, Recorder};
use anyhow::{bail, Result};

/// Which scatter the sort uses, and its digit width.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SortMethod {
    /// Subgroup-ranked 8-bit digits.
    Ranked,
    /// Subgroup-ranked 8-bit digits, one dispatch per pass with decoupled look-back.
    Onesweep,
    /// One-sweep for sorts of at most `SWEEP_MAX_TILES` tiles, ranked past that (the default).
    Hybrid,
    /// One-bit splits per digit bit, with digits of 4 or 8 bits.
    Split { digit_bits: u32 },
}

impl SortMethod {
    /// This process's sort method: `GRIDRAY_SORT` = `ranked`, `onesweep`, `split4` or `split8` for
    /// experiments, else the hybrid (docs/results.md §12 and §15 have the comparisons).
    pub fn from_env() -> SortMethod {
        match std::env::var("GRIDRAY_SORT").as_deref() {
            Ok("split4") => SortMethod::Split { digit_bits: 4 },
            Ok("split8") => SortMethod::Split { digit_bits: 8 },
            Ok("onesweep") => SortMethod::Onesweep,
            Ok("ranked") => SortMethod::Ranked,
            _ => SortMethod::Hybrid,
        }
    }

    pub fn name(self) -> String {
        match self {
            SortMethod::Ranked => "ranked 8-bit".into(),
            SortMethod::Onesweep => "one-sweep 8-bit".into(),
            SortMethod::Hybrid => {
                format!("one-sweep 8-bit up to {SWEEP_MAX_TILES} tiles, ranked past")
            }
            SortMethod::Split { digit_bits } => format!("split {digit_bits}-bit"),
        }
    }
}

/// Keys one ranked workgroup sorts (rounded to whole rounds of its invocations); halved until the
/// tile fits the device's shared memory. The one-sweep sort's tiles are the same size.
const RANKED_TILE: u32 = 2048;

/// From this many keys the ranked sort takes tiles of `RANKED_TILE_LARGE` keys on GPUs. On the
/// H100 (docs/results.md §18) tiles of 1,024 keys made every sort of 1.1-2.4M keys 3-9% faster
/// than tiles of 2,048 (a tile's rounds are a chain of barriers, and every tile of these sorts is
/// resident at once), and were up to 12% slower or 2-4% faster on sorts of 0.3-0.7M keys; tiles of
/// 512 were slower everywhere. On lavapipe, which runs one tile after another, Conference's leaf
/// sort took 15-19% longer with them, so CPU devices keep one tile size.
const LARGE_KEYS: u32 = 1 << 20;
const RANKED_TILE_LARGE: u32 = 1024;

/// One-sweep sorts that fit `SWEEP_MAX_TILES` tiles of `RANKED_TILE_SMALL` keys take those tiles
/// on GPUs. On the H100 (docs/results.md §42) the room's top and leaf sorts (3,579 and 10,530
/// keys) took 0.018 -> 0.012 and 0.030 -> 0.023 ms with tiles of 512 keys instead of 2,048, the
/// teapot's 0.029 -> 0.022 and 0.034 -> 0.029: a small sort's few tiles are each a long chain of
/// rounds, and more, shorter tiles run side by side. CPU devices, which run tiles in turn, keep
/// one size.
const RANKED_TILE_SMALL: u32 = 512;

/// The ranked tile of this process at every size: `GRIDRAY_SORT_TILE` (a power of two from 256
/// to 8192) for experiments, else None (`RANKED_TILE`, and `RANKED_TILE_LARGE` from `LARGE_KEYS`).
fn ranked_tile() -> Option<u32> {
    std::env::var("GRIDRAY_SORT_TILE")
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
        .filter(|t| t.is_power_of_two() && (256..=8192).contains(t))
}

/// Key bits needed to sort cell ids below `cells`.
pub fn sort_bits(cells: u64) -> u32 {
    if cells <= 1 {
        0
    } else {
        64 - (cells - 1).leading_zeros()
    }
}

/// Matches `Push` in glsl/prims/radix.glsl.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Push {
    keys_in: [u32; 2],
    vals_in: [u32; 2],
    keys_out: [u32; 2],
    vals_out: [u32; 2],
    hist: [u32; 2],
    keys: u32,
    shift: u32,
    blocks: u32,
    pass_bits: u32,
    column_scanned: u32,
    pass_index: u32,
}

/// One tile size's pass kernels: histogram, column scan (ranked) and scatter.
struct Tiles {
    /// The per-pass histogram (ranked, split).
    hist: Kernel,
    /// The ranked sort's per-digit column scan (the split sort scans with the `Scanner`).
    column_scan: Option<ColumnScan>,
    scatter: Kernel,
    /// Keys per tile (one workgroup's).
    tile: u32,
}

pub struct Sorter {
    tiles: Tiles,
    /// The ranked kernels for sorts of at least `large_from` keys, where their tile differs.
    large: Option<Tiles>,
    large_from: u32,
    /// The one-sweep kernels, for sorts of at most `max_blocks` tiles.
    sweep: Option<Sweep>,
    /// The one-sweep kernels of small tiles, for sorts of at most `small_upto` keys.
    small: Option<SmallSweep>,
    pub method: SortMethod,
    /// Key bits per pass.
    pub digit_bits: u32,
}

/// Entries each lane of the column scan takes per step (`PER` in radix_rank_scan.comp).
const COLUMN_PER_LANE: u32 = 4;
/// Most steps of the column scan's subgroup walk (640 tiles on 32-wide subgroups).
const COLUMN_STEPS: u32 = 5;

/// The ranked sort's column scan: one subgroup per digit, `digits_per_group` digits per
/// workgroup, for histograms of at most `max_blocks` tiles.
struct ColumnScan {
    kernel: Kernel,
    digits_per_group: u32,
    max_blocks: u32,
}

/// One-sweep kernels of a smaller tile.
struct SmallSweep {
    kernels: Sweep,
    tile: u32,
    upto: u32,
}

/// The one-sweep sort's kernels: the histogram of every pass, the look-back scatter.
struct Sweep {
    hist: Kernel,
    scatter: Kernel,
    max_blocks: u32,
}

/// Most tiles the hybrid sort sorts with one sweep. On the H100 (docs/results.md §15) one-sweep
/// sorts of up to 63 tiles were 3-20% faster than ranked ones (one dispatch per pass instead of
/// three), 116 tiles tied, and 165 tiles and more were slower: there the look-back over many
/// tiles in flight costs more than the two dispatches it saves.
const SWEEP_MAX_TILES: u32 = 128;

/// Histogram and scan buffers for one sort size (for the one-sweep sort: its state buffer,
/// glsl/prims/radix_sweep.glsl).
pub struct SortScratch {
    hist: Buffer,
    /// The scan over the whole histogram, where a pass uses it (not the one-sweep sort).
    scan: Option<ScanScratch>,
    blocks: u32,
    /// Whether this size takes the one-sweep kernels (`blocks` are then their tiles).
    sweep: bool,
    /// Whether it takes the small tiles' one-sweep kernels.
    small: bool,
    /// Whether it takes the large-sort tiles.
    large: bool,
}

/// Words of the one-sweep state before its tile status (`SWEEP_STATUS` in radix_sweep.glsl):
/// digit totals of up to four passes and one tile counter per pass.
const SWEEP_STATUS: u64 = 4 * 256 + 4;
/// Reads of a predecessor's status before a one-sweep tile counts that tile's digit itself
/// (`SPIN_LIMIT`): devices that run workgroups side by side wait long, CPU devices (which may run
/// them one after another and cut loops at 65,535 iterations) little.
const SPIN_LIMIT_GPU: u32 = 1 << 14;
const SPIN_LIMIT_CPU: u32 = 64;
/// Predecessor counts a one-sweep look-back step reads at once (`LOOK`). One: on the H100 reading
/// 8, 16 or 32 at once made every sort slower, by up to 30% at 1,160 tiles (docs/results.md §15).
const SWEEP_LOOK: u32 = 1;

/// This process's look-back width: `GRIDRAY_SORT_LOOK` (1 to 64) for experiments, else
/// `SWEEP_LOOK`.
fn sweep_look() -> u32 {
    std::env::var("GRIDRAY_SORT_LOOK")
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
        .filter(|l| (1..=64).contains(l))
        .unwrap_or(SWEEP_LOOK)
}

impl SortScratch {
    pub fn bytes(&self) -> u64 {
        self.hist.size
    }
}

impl Sorter {
    /// This process's sort method (`SortMethod::from_env`); split sorts use `workgroup`
    /// invocations, the ranked sort sizes its own workgroup from the device's subgroups.
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Sorter> {
        Self::with_method(ctx, workgroup, SortMethod::from_env())
    }

    /// A split sorter of `digit_bits` (4 or 8) key bits per pass.
    pub fn with_digit_bits(ctx: &Context, workgroup: u32, digit_bits: u32) -> Result<Sorter> {
        Self::with_method(ctx, workgroup, SortMethod::Split { digit_bits })
    }

    /// A sorter of the given method. The ranked sort falls back to the 4-bit split where the
    /// device's shared memory cannot hold its tile.
    pub fn with_method(ctx: &Context, workgroup: u32, method: SortMethod) -> Result<Sorter> {
        match method {
            SortMethod::Ranked | SortMethod::Onesweep | SortMethod::Hybrid => {
                match ranked_shapes(ctx) {
                    Some(shapes) => {
                        let small = default_small_upto(ctx, &shapes);
                        Self::ranked(ctx, shapes, method, default_large_from(ctx), small)
                    }
                    None => Self::split(ctx, workgroup, 4),
                }
            }
            SortMethod::Split { digit_bits } => Self::split(ctx, workgroup, digit_bits),
        }
    }

    /// A sorter of `method` whose ranked sorts take the large sorts' tiles from `large_from` keys
    /// (`u32::MAX`: never) and whose one-sweep sorts take the small tiles up to `small_upto` keys
    /// (0: never), on any device (for tests of those tiles on CPU devices, which otherwise never
    /// take them). A split sort has neither.
    pub fn with_tile_bounds(
        ctx: &Context,
        workgroup: u32,
        method: SortMethod,
        large_from: u32,
        small_upto: u32,
    ) -> Result<Sorter> {
        match (method, ranked_shapes(ctx)) {
            (SortMethod::Split { .. }, _) | (_, None) => Self::with_method(ctx, workgroup, method),
            (_, Some(shapes)) => Self::ranked(ctx, shapes, method, large_from, small_upto),
        }
    }

    /// Keys per tile of the small one-sweep sorts, where this sorter has them.
    pub fn small_tile(&self) -> Option<u32> {
        self.small.as_ref().map(|s| s.tile)
    }

    /// Keys per tile (one workgroup's) of sorts below the large sorts' sizes.
    pub fn tile(&self) -> u32 {
        self.tiles.tile
    }

    /// Keys per tile of sorts of `n` keys past the one-sweep sort's sizes.
    pub fn ranked_tile_of(&self, n: u32) -> u32 {
        self.tiles_for(n).0.tile
    }

    /// A one-sweep sorter whose tiles read a predecessor's status at most `spin_limit` times
    /// before counting its digits themselves (0: always count; for tests of that path).
    pub fn onesweep_with_spin_limit(ctx: &Context, spin_limit: u32) -> Result<Sorter> {
        let Some(shapes) = ranked_shapes(ctx) else {
            bail!("the one-sweep sort's tile does not fit this device");
        };
        Self::ranked_with(ctx, shapes, SortMethod::Onesweep, spin_limit, u32::MAX, 0)
    }

    fn split(ctx: &Context, workgroup: u32, digit_bits: u32) -> Result<Sorter> {
        if digit_bits != 4 && digit_bits != 8 {
            bail!("radix sort digits are 4 or 8 bits, not {digit_bits}");
        }
        let desc = |name, spirv| {
            KernelDesc::new(name, spirv, 0, size_of::<Push>() as u32)
                .local(workgroup, 1)
                .spec(3, digit_bits)
        };
        Ok(Sorter {
            tiles: Tiles {
                hist: ctx.kernel(&desc("radix_hist", shaders::RADIX_HIST))?,
                column_scan: None,
                scatter: ctx
                    .kernel(&desc("radix_scatter", shaders::RADIX_SCATTER).full_subgroups())?,
                tile: workgroup,
            },
            large: None,
            large_from: u32::MAX,
            sweep: None,
            small: None,
            method: SortMethod::Split { digit_bits },
            digit_bits,
        })
    }

    /// The ranked sorter, with the large sorts' tiles from `large_from` keys (`u32::MAX`: none,
    /// and their kernels are not made) and the small one-sweep tiles up to `small_upto` keys (0:
    /// none).
    fn ranked(
        ctx: &Context,
        shapes: RankedShapes,
        method: SortMethod,
        large_from: u32,
        small_upto: u32,
    ) -> Result<Sorter> {
        let spin = if ctx.info.kind == DeviceKind::Cpu {
            SPIN_LIMIT_CPU
        } else {
            SPIN_LIMIT_GPU
        };
        Self::ranked_with(ctx, shapes, method, spin, large_from, small_upto)
    }

    fn ranked_with(
        ctx: &Context,
        shapes: RankedShapes,
        method: SortMethod,
        spin: u32,
        large_from: u32,
        small_upto: u32,
    ) -> Result<Sorter> {
        let desc_of = |shape: RankedShape, name, spirv| {
            KernelDesc::new(name, spirv, 0, size_of::<Push>() as u32)
                .local(shape.workgroup, 1)
                .spec(3, 8)
                .spec(4, shape.items)
                .spec(5, shape.max_subgroups)
                .full_subgroups()
        };
        let shape = shapes.normal;
        let tiles_of = |shape: RankedShape| -> Result<Tiles> {
            let desc = |name, spirv| desc_of(shape, name, spirv);
            Ok(Tiles {
                hist: ctx.kernel(&desc("radix_rank_hist", shaders::RADIX_RANK_HIST))?,
                column_scan: Some(ColumnScan {
                    kernel: ctx.kernel(&desc("radix_rank_scan", shaders::RADIX_RANK_SCAN))?,
                    digits_per_group: shape.workgroup / ctx.info.max_subgroup_size.max(1),
                    max_blocks: COLUMN_STEPS * COLUMN_PER_LANE * ctx.info.max_subgroup_size.max(1),
                }),
                scatter: ctx.kernel(&desc("radix_rank_scatter", shaders::RADIX_RANK_SCATTER))?,
                tile: shape.tile(),
            })
        };
        let sweep_of = |shape: RankedShape| -> Result<Sweep> {
            let desc = |name, spirv| desc_of(shape, name, spirv);
            Ok(Sweep {
                hist: ctx.kernel(&desc("radix_sweep_hist", shaders::RADIX_SWEEP_HIST))?,
                scatter: ctx.kernel(
                    &desc("radix_sweep_scatter", shaders::RADIX_SWEEP_SCATTER)
                        .spec(6, spin)
                        .spec(7, sweep_look()),
                )?,
                max_blocks: if method == SortMethod::Onesweep {
                    u32::MAX
                } else {
                    SWEEP_MAX_TILES
                },
            })
        };
        let one_sweep = matches!(method, SortMethod::Onesweep | SortMethod::Hybrid);
        let sweep = match one_sweep {
            true => Some(sweep_of(shape)?),
            false => None,
        };
        let small = match shapes.small {
            Some(s) if one_sweep && small_upto > 0 => Some(SmallSweep {
                kernels: sweep_of(s)?,
                tile: s.tile(),
                upto: small_upto,
            }),
            _ => None,
        };
        let large = match (method, shapes.large) {
            (SortMethod::Ranked | SortMethod::Hybrid, Some(l)) if large_from != u32::MAX => {
                Some(tiles_of(l)?)
            }
            _ => None,
        };
        Ok(Sorter {
            tiles: tiles_of(shape)?,
            large,
            large_from,
            sweep,
            small,
            method,
            digit_bits: 8,
        })
    }

    /// The pass kernels a sort of `n` keys takes (not the one-sweep ones), and whether they are
    /// the large-sort ones.
    fn tiles_for(&self, n: u32) -> (&Tiles, bool) {
        match &self.large {
            Some(l) if n >= self.large_from => (l, true),
            _ => (&self.tiles, false),
        }
    }

    /// The one-sweep tiles of a sort of `n` keys, where it takes the one-sweep kernels, and
    /// whether they are the small ones.
    fn sweep_blocks(&self, n: u32) -> Option<(u32, bool)> {
        if let Some(s) = self.small.as_ref().filter(|s| n <= s.upto) {
            return Some((n.div_ceil(s.tile).max(1), true));
        }
        let s = self.sweep.as_ref()?;
        // The one-sweep kernels share the ranked tiles of sorts below the large sorts' sizes.
        let blocks = n.div_ceil(self.tiles.tile).max(1);
        (blocks <= s.max_blocks).then_some((blocks, false))
    }

    pub fn scratch(&self, ctx: &Context, scanner: &Scanner, n: u32) -> Result<SortScratch> {
        let radix = 1u64 << self.digit_bits;
        if let Some((blocks, small)) = self.sweep_blocks(n) {
            // Two parities of tile status (a pass reads one and clears the other for the next);
            // counts share a word with a two-bit flag.
            if n >= 1 << 30 {
                bail!("one-sweep radix sort of {n} keys: at most 2^30 - 1");
            }
            let words = SWEEP_STATUS + 2 * blocks as u64 * radix;
            return Ok(SortScratch {
                hist: ctx.buffer("radix sort state", words * 4, MemoryKind::Device)?,
                scan: None,
                blocks,
                sweep: true,
                small,
                large: false,
            });
        }
        let (tiles, large) = self.tiles_for(n);
        let blocks = n.div_ceil(tiles.tile).max(1);
        let entries = blocks as u64 * radix;
        if entries + radix > u32::MAX as u64 {
            bail!("radix sort of {n} keys needs too many histogram entries");
        }
        // The ranked sort's column scan keeps the digit totals after the histogram.
        let hist_entries = entries
            + if tiles.column_scan.is_some() {
                radix
            } else {
                0
            };
        Ok(SortScratch {
            hist: ctx.buffer("radix histogram", hist_entries * 4, MemoryKind::Device)?,
            scan: Some(scanner.scratch(ctx, entries as u32)?),
            blocks,
            sweep: false,
            small: false,
            large,
        })
    }

    /// Records a stable sort of `n` (key, value) pairs by the low `bits` key bits, ping-ponging
    /// between the given buffer pairs. Returns true when the result ends in `keys`/`vals`, false
    /// when it ends in `alt_keys`/`alt_vals`.
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        rec: &mut Recorder,
        scanner: &Scanner,
        scratch: &SortScratch,
        keys: &Buffer,
        vals: &Buffer,
        alt_keys: &Buffer,
        alt_vals: &Buffer,
        n: u32,
        bits: u32,
    ) -> Result<bool> {
        let passes = bits.div_ceil(self.digit_bits);
        if n <= 1 || passes == 0 {
            return Ok(true);
        }
        let pairs = [keys, vals, alt_keys, alt_vals];
        if scratch.sweep {
            self.record_onesweep(rec, scratch, pairs, n, bits)?;
            return Ok(passes & 1 == 0);
        }
        let tiles = if scratch.large {
            self.large.as_ref().expect("a sorter with large-sort tiles")
        } else {
            &self.tiles
        };
        for p in 0..passes {
            let (pass_bits, io) = self.pass_io(p, bits, pairs);
            // The split kernels write every digit's counts; the ranked ones only this pass's.
            let digits_written = match self.method {
                SortMethod::Ranked | SortMethod::Onesweep | SortMethod::Hybrid => pass_bits,
                SortMethod::Split { .. } => self.digit_bits,
            };
            let entries = scratch.blocks << digits_written;
            // A histogram one workgroup scans takes one dispatch either way; past that the
            // ranked sort scans per digit column (one dispatch instead of three or more) while a
            // subgroup walks a column in at most COLUMN_STEPS steps. On the H100 that made sorts
            // of up to 565 tiles 5-25% faster, and sorts of 1,160 tiles and more slower than the
            // whole-histogram scan (docs/results.md §14), which they keep.
            let column_scan = tiles
                .column_scan
                .as_ref()
                .filter(|_| entries > scanner.block)
                .filter(|c| scratch.blocks <= c.max_blocks);
            let push = self.push(scratch, io, n, p, pass_bits, column_scan.is_some());
            let push = bytemuck::bytes_of(&push);
            rec.dispatch_linear(&tiles.hist, &[], push, scratch.blocks)?;
            rec.barrier(&[&scratch.hist]);
            match column_scan {
                Some(c) => {
                    let groups = (1u32 << pass_bits).div_ceil(c.digits_per_group);
                    rec.dispatch_linear(&c.kernel, &[], push, groups)?;
                    rec.barrier(&[&scratch.hist]);
                }
                None => {
                    let scan = scratch
                        .scan
                        .as_ref()
                        .expect("a split or ranked sort's scratch");
                    scanner.record(rec, &scratch.hist, entries, scan)?
                }
            }
            rec.dispatch_linear(&tiles.scatter, &[], push, scratch.blocks)?;
            rec.barrier(&[io[2], io[3]]);
        }
        // Each pass swaps the pairs: an even count ends where it began.
        Ok(passes & 1 == 0)
    }

    /// Pass `p` of a sort of `bits`-bit keys: its key bits, and its keys in, values in, keys out
    /// and values out (the passes alternate between the two pairs, starting from the first).
    fn pass_io<'b>(
        &self,
        p: u32,
        bits: u32,
        [keys, vals, alt_keys, alt_vals]: [&'b Buffer; 4],
    ) -> (u32, [&'b Buffer; 4]) {
        let pass_bits = self.digit_bits.min(bits - p * self.digit_bits);
        let io = if p & 1 == 0 {
            [keys, vals, alt_keys, alt_vals]
        } else {
            [alt_keys, alt_vals, keys, vals]
        };
        (pass_bits, io)
    }

    /// The push constants of pass `p` over `[keys in, values in, keys out, values out]`.
    fn push(
        &self,
        scratch: &SortScratch,
        [ki, vi, ko, vo]: [&Buffer; 4],
        n: u32,
        p: u32,
        pass_bits: u32,
        column_scanned: bool,
    ) -> Push {
        Push {
            keys_in: ki.shader_address(),
            vals_in: vi.shader_address(),
            keys_out: ko.shader_address(),
            vals_out: vo.shader_address(),
            hist: scratch.hist.shader_address(),
            keys: n,
            shift: p * self.digit_bits,
            blocks: scratch.blocks,
            pass_bits,
            column_scanned: column_scanned as u32,
            pass_index: p,
        }
    }

    /// The one-sweep sort: the state cleared, one histogram of every pass's digits, then one
    /// scatter dispatch per pass.
    fn record_onesweep(
        &self,
        rec: &mut Recorder,
        scratch: &SortScratch,
        pairs: [&Buffer; 4],
        n: u32,
        bits: u32,
    ) -> Result<()> {
        if bits > 32 {
            bail!("one-sweep radix sort of {bits}-bit keys: at most 32");
        }
        rec.fill_ready(&scratch.hist, 0);
        // The histogram reads the input keys only; its `pass_bits` is the key's width.
        let all = self.push(scratch, pairs, n, 0, bits, false);
        let sweep = match (scratch.small, &self.small) {
            (true, Some(s)) => &s.kernels,
            _ => self.sweep.as_ref().expect("a one-sweep sorter"),
        };
        rec.dispatch_linear(&sweep.hist, &[], bytemuck::bytes_of(&all), scratch.blocks)?;
        rec.barrier(&[&scratch.hist]);
        for p in 0..bits.div_ceil(self.digit_bits) {
            let (pass_bits, io) = self.pass_io(p, bits, pairs);
            let pass = self.push(scratch, io, n, p, pass_bits, false);
            rec.dispatch_linear(
                &sweep.scatter,
                &[],
                bytemuck::bytes_of(&pass),
                scratch.blocks,
            )?;
            rec.barrier(&[io[2], io[3], &scratch.hist]);
        }
        Ok(())
    }

    /// Clears what `record` would clear first in `scratch` (the one-sweep sort's state) ahead of
    /// it, with no barrier of its own (`Recorder::fill_early`): `record` then only waits for it.
    pub fn clear_early(&self, rec: &mut Recorder, scratch: &SortScratch) {
        if scratch.sweep {
            rec.fill_early(&scratch.hist, 0);
        }
    }

    /// Sorts pairs on the GPU (for tests and tools).
    pub fn sort(
        &self,
        ctx: &Context,
        scanner: &Scanner,
        keys: &[u32],
        vals: &[u32],
        bits: u32,
    ) -> Result<(Vec<u32>, Vec<u32>)> {
        let n = keys.len() as u32;
        let k = ctx.upload("sort keys", bytemuck::cast_slice(keys))?;
        let v = ctx.upload("sort values", bytemuck::cast_slice(vals))?;
        let k2 = ctx.buffer("sort keys (alt)", n as u64 * 4, MemoryKind::Device)?;
        let v2 = ctx.buffer("sort values (alt)", n as u64 * 4, MemoryKind::Device)?;
        let scratch = self.scratch(ctx, scanner, n)?;
        let mut rec = ctx.recorder()?;
        let primary = self.record(&mut rec, scanner, &scratch, &k, &v, &k2, &v2, n, bits)?;
        rec.submit_and_wait()?;
        let (rk, rv) = if primary { (&k, &v) } else { (&k2, &v2) };
        Ok((ctx.read_pod(rk)?, ctx.read_pod(rv)?))
    }
}

/// The ranked kernels' workgroup: eight subgroups of the largest subgroup size, tiles of about
/// `tile()` keys, fewer where shared memory is short.
#[derive(Clone, Copy, Debug)]
struct RankedShape {
    workgroup: u32,
    items: u32,
    max_subgroups: u32,
}

impl RankedShape {
    fn tile(&self) -> u32 {
        self.workgroup * self.items
    }
}

/// Keys from which this device's ranked sorts take the large sorts' tiles: `LARGE_KEYS` on GPUs,
/// never (`u32::MAX`) on CPU devices.
fn default_large_from(ctx: &Context) -> u32 {
    if ctx.info.kind == DeviceKind::Cpu {
        u32::MAX
    } else {
        LARGE_KEYS
    }
}

/// Keys up to which this device's one-sweep sorts take the small tiles: as many as
/// `SWEEP_MAX_TILES` of them hold on GPUs, none (0) on CPU devices or where the shapes have no
/// small tile.
fn default_small_upto(ctx: &Context, shapes: &RankedShapes) -> u32 {
    match (ctx.info.kind, shapes.small) {
        (DeviceKind::Cpu, _) | (_, None) => 0,
        (_, Some(s)) => s.tile() * SWEEP_MAX_TILES,
    }
}

/// The ranked and one-sweep tiles' shape, the ranked tiles' of large sorts and the one-sweep
/// tiles' of small sorts where they differ.
#[derive(Clone, Copy, Debug)]
struct RankedShapes {
    normal: RankedShape,
    large: Option<RankedShape>,
    small: Option<RankedShape>,
}

/// The shapes on this device (`GRIDRAY_SORT_TILE` sets one tile for every size), or None where
/// the ranked tile does not fit.
fn ranked_shapes(ctx: &Context) -> Option<RankedShapes> {
    let (normal, large, small) = match ranked_tile() {
        Some(t) => (t, t, t),
        None => (RANKED_TILE, RANKED_TILE_LARGE, RANKED_TILE_SMALL),
    };
    let normal = ranked_shape(ctx, normal)?;
    let large = ranked_shape(ctx, large).filter(|l| l.tile() != normal.tile());
    let small = ranked_shape(ctx, small).filter(|s| s.tile() < normal.tile());
    Some(RankedShapes {
        normal,
        large,
        small,
    })
}

/// The ranked tile's shape for tiles of about `tile` keys on this device, or None where it does
/// not fit (shared memory, or a subgroup size that full subgroups cannot guarantee).
fn ranked_shape(ctx: &Context, tile: u32) -> Option<RankedShape> {
    let info = &ctx.info;
    let (min_sg, max_sg) = (info.min_subgroup_size.max(1), info.max_subgroup_size.max(1));
    // Varying subgroup sizes need the full-subgroups guarantee to keep the ranking's lanes whole.
    if min_sg != max_sg && !info.subgroup_size_control {
        return None;
    }
    let workgroup = (8 * max_sg).min(info.max_workgroup_invocations).min(1024);
    if workgroup % max_sg != 0 || 256 % max_sg != 0 {
        return None;
    }
    let max_subgroups = workgroup / min_sg;
    // Tile keys and values, the run counts, the digit bases, and the workgroup scan's partials
    // (MAX_SUBGROUPS); the one-sweep scatter's earlier-tile counts and tile id too.
    let shared = |items: u32| 8 * workgroup * items + 4 * 256 * max_subgroups + 3 * 4 * 256 + 4;
    let mut items = (tile / workgroup).max(1);
    while items > 1 && shared(items) > info.max_shared_memory {
        items /= 2;
    }
    (shared(items) <= info.max_shared_memory).then_some(RankedShape {
        workgroup,
        items,
        max_subgroups,
    })
}
