//! GPU key-value LSD radix sort (stage 5): 4-bit digits (8 optional), one histogram, one scan and one stable
//! scatter per digit, over only the key bits the cell count needs.

use super::scan::{ScanScratch, Scanner};
use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, MemoryKind, Recorder};
use anyhow::{bail, Result};

/// Default digit width. 8-bit digits halve the passes (and their dispatches and global traffic),
/// but each pass does twice the one-bit splits in shared memory: on the H100 they were 3-10% slower
/// on Conference and the Dragon and up to 25% faster on the small scenes (docs/results.md §10).
pub const RADIX_BITS: u32 = 4;

/// The digit width of this process's sorts: `GRIDRAY_SORT_DIGIT_BITS` (4 or 8) for experiments,
/// else `RADIX_BITS`.
pub fn digit_bits() -> u32 {
    match std::env::var("GRIDRAY_SORT_DIGIT_BITS").as_deref() {
        Ok("4") => 4,
        Ok("8") => 8,
        _ => RADIX_BITS,
    }
}

/// Key bits needed to sort cell ids below `cells`.
pub fn sort_bits(cells: u64) -> u32 {
    if cells <= 1 {
        0
    } else {
        64 - (cells - 1).leading_zeros()
    }
}

/// Matches `Push` in glsl/prims/radix_hist.comp and radix_scatter.comp.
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
    _pad: u32,
}

pub struct Sorter {
    hist: Kernel,
    scatter: Kernel,
    /// Key bits per pass.
    pub digit_bits: u32,
    /// Keys per tile (the workgroup size).
    pub tile: u32,
}

/// Histogram and scan buffers for one sort size.
pub struct SortScratch {
    hist: Buffer,
    scan: ScanScratch,
    blocks: u32,
}

impl SortScratch {
    pub fn bytes(&self) -> u64 {
        self.hist.size
    }
}

impl Sorter {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Sorter> {
        Self::with_digit_bits(ctx, workgroup, digit_bits())
    }

    /// A sorter of `digit_bits` (4 or 8) key bits per pass.
    pub fn with_digit_bits(ctx: &Context, workgroup: u32, digit_bits: u32) -> Result<Sorter> {
        if digit_bits != 4 && digit_bits != 8 {
            bail!("radix sort digits are 4 or 8 bits, not {digit_bits}");
        }
        let hist = ctx.kernel(
            &KernelDesc::new(
                "radix_hist",
                shaders::RADIX_HIST,
                0,
                size_of::<Push>() as u32,
            )
            .local(workgroup, 1)
            .spec(3, digit_bits),
        )?;
        let scatter = ctx.kernel(
            &KernelDesc::new(
                "radix_scatter",
                shaders::RADIX_SCATTER,
                0,
                size_of::<Push>() as u32,
            )
            .local(workgroup, 1)
            .spec(3, digit_bits)
            .full_subgroups(),
        )?;
        Ok(Sorter {
            hist,
            scatter,
            digit_bits,
            tile: workgroup,
        })
    }

    pub fn scratch(&self, ctx: &Context, scanner: &Scanner, n: u32) -> Result<SortScratch> {
        let blocks = n.div_ceil(self.tile).max(1);
        let entries = blocks as u64 * (1u64 << self.digit_bits);
        if entries > u32::MAX as u64 {
            bail!("radix sort of {n} keys needs too many histogram entries");
        }
        Ok(SortScratch {
            hist: ctx.buffer("radix histogram", entries * 4, MemoryKind::Device)?,
            scan: scanner.scratch(ctx, entries as u32)?,
            blocks,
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
        let mut in_primary = true;
        if n <= 1 {
            return Ok(true);
        }
        for p in 0..passes {
            let (ki, vi, ko, vo) = if in_primary {
                (keys, vals, alt_keys, alt_vals)
            } else {
                (alt_keys, alt_vals, keys, vals)
            };
            let push = Push {
                keys_in: ki.shader_address(),
                vals_in: vi.shader_address(),
                keys_out: ko.shader_address(),
                vals_out: vo.shader_address(),
                hist: scratch.hist.shader_address(),
                keys: n,
                shift: p * self.digit_bits,
                blocks: scratch.blocks,
                _pad: 0,
            };
            let push = bytemuck::bytes_of(&push);
            rec.dispatch_linear(&self.hist, &[], push, scratch.blocks)?;
            rec.barrier(&[&scratch.hist]);
            let entries = scratch.blocks << self.digit_bits;
            scanner.record(rec, &scratch.hist, entries, &scratch.scan)?;
            rec.dispatch_linear(&self.scatter, &[], push, scratch.blocks)?;
            rec.barrier(&[ko, vo]);
            in_primary = !in_primary;
        }
        Ok(in_primary)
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
