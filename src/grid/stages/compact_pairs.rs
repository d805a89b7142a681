//! The kept pairs moved ahead of their sort (glsl/grid/compact_pairs.comp). A pairs pass that
//! drops pairs by the triangle-box test (leaf pairs, sub pairs) gives a dropped pair the key ~0
//! and adds its kept pairs to per-tile counts; this stage scans the counts and copies each tile's
//! kept pairs, in order, into the pairs' second buffers. The sort then moves the kept pairs
//! alone (31-67% of the candidates on the shared scenes) and its result equals the stable sort of
//! all of them with the dropped ones cut off.

use super::ItemKernel;
use super::Pairs;
use crate::prims::{ScanScratch, Scanner};
use crate::shaders;
use crate::vk::{Buffer, Context, MemoryKind, Recorder};
use anyhow::Result;
use bytemuck::{Pod, Zeroable};

/// Workgroup-sized rounds per tile: `PAIR_TILE_ROUNDS` in glsl/grid/pair_tiles.glsl. The pairs
/// passes that count into the tiles are built with the same workgroup size as this stage.
const TILE_ROUNDS: u32 = 8;

/// From this many pair slots the kept pairs are compacted before their sort (the default of
/// `PairLayout::compact_from`). Below, the compaction's scan and copy cost more than the sort
/// saves: on the H100 the room's and the teapot's builds (17k-57k candidate leaf pairs) took 10 us
/// longer for it.
pub(super) const COMPACT_FROM: u32 = 1 << 18;

/// Matches `Push` in glsl/grid/compact_pairs.comp.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Push {
    keys: [u32; 2],
    vals: [u32; 2],
    out_keys: [u32; 2],
    out_vals: [u32; 2],
    tiles: [u32; 2],
    kept: [u32; 2],
    n: u32,
    cap: u32,
}

/// Per tile of a pair buffer: the kept pairs its pairs pass counted, scanned here into the
/// tile's first output slot.
pub struct Tiles {
    pub counts: Buffer,
    scan: ScanScratch,
    count: u32,
}

impl Tiles {
    pub fn bytes(&self) -> u64 {
        self.counts.size + self.scan.bytes()
    }
}

pub struct CompactPairs {
    kernel: ItemKernel,
    workgroup: u32,
    from: u32,
}

impl CompactPairs {
    /// Compacting pair buffers from `from` slots.
    pub fn new(ctx: &Context, workgroup: u32, from: u32) -> Result<Self> {
        Ok(CompactPairs {
            kernel: ItemKernel::unbound::<Push>(
                ctx,
                "compact_pairs",
                shaders::COMPACT_PAIRS,
                workgroup,
            )?,
            workgroup,
            from,
        })
    }

    /// Whether a pair buffer of `slots` slots is compacted before its sort. Where it is not, the
    /// sort takes every slot, the dropped pairs' key ~0 sorting after every real key.
    pub fn compacts(&self, slots: u32) -> bool {
        slots >= self.from
    }

    /// The slots the sort of a pair buffer of `slots` slots with `kept` kept pairs takes: the kept
    /// pairs where they are compacted, else every slot.
    pub fn sorted_slots(&self, slots: u32, kept: u32) -> u32 {
        match self.compacts(slots) {
            true => kept,
            false => slots,
        }
    }

    fn tile_slots(&self) -> u32 {
        self.workgroup * TILE_ROUNDS
    }

    /// The tile counts of a pair buffer of `slots` slots (zeroed by `clear` before its pass),
    /// where it is compacted; None where it is not (its pairs pass then counts no tiles).
    pub fn tiles(&self, ctx: &Context, scanner: &Scanner, slots: u32) -> Result<Option<Tiles>> {
        match self.compacts(slots) {
            true => self.tiles_of(ctx, scanner, slots).map(Some),
            false => Ok(None),
        }
    }

    fn tiles_of(&self, ctx: &Context, scanner: &Scanner, slots: u32) -> Result<Tiles> {
        let count = slots.div_ceil(self.tile_slots()).max(1);
        Ok(Tiles {
            counts: ctx.buffer("pair tile counts", count as u64 * 4, MemoryKind::Device)?,
            scan: scanner.scratch(ctx, count)?,
            count,
        })
    }

    /// Zeroes the tile counts ahead of the pairs pass, which adds to them (and waits for the fill,
    /// `Recorder::fill_early`).
    pub fn clear_early(rec: &mut Recorder, tiles: &Tiles) {
        rec.fill_early(&tiles.counts, 0);
    }

    /// Records the copy of the kept pairs of `pairs.keys`/`vals` into the first `cap` slots of
    /// `pairs.alt_keys`/`alt_vals`; `kept` is the device word holding their number (slots from
    /// it to `cap` get the key ~0).
    pub fn record(
        &self,
        rec: &mut Recorder,
        scanner: &Scanner,
        tiles: &Tiles,
        pairs: &Pairs,
        kept: [u32; 2],
        cap: u32,
    ) -> Result<()> {
        scanner.record(rec, &tiles.counts, tiles.count, &tiles.scan)?;
        let push = Push {
            keys: pairs.keys.shader_address(),
            vals: pairs.vals.shader_address(),
            out_keys: pairs.alt_keys.shader_address(),
            out_vals: pairs.alt_vals.shader_address(),
            tiles: tiles.counts.shader_address(),
            kept,
            n: pairs.count,
            cap,
        };
        self.kernel
            .dispatch_unbound(rec, &push, tiles.count * self.workgroup)?;
        rec.barrier(&[&pairs.alt_keys, &pairs.alt_vals]);
        Ok(())
    }

    /// Compacts `keys` and `vals` (dropped pairs: the key ~0) on the GPU into `cap` slots, the
    /// tile counts counted here as a pairs pass counts them; for tests and tools.
    pub fn compact(
        &self,
        ctx: &Context,
        scanner: &Scanner,
        keys: &[u32],
        vals: &[u32],
        cap: u32,
    ) -> Result<(Vec<u32>, Vec<u32>)> {
        anyhow::ensure!(keys.len() == vals.len(), "one value per key");
        let n = keys.len() as u32;
        let tiles = self.tiles_of(ctx, scanner, n)?;
        let size = self.tile_slots() as usize;
        let mut counts = vec![0u32; tiles.count as usize];
        for (i, &k) in keys.iter().enumerate() {
            counts[i / size] += (k != u32::MAX) as u32;
        }
        let kept: u32 = counts.iter().sum();
        let words = |name, v: &[u32]| match v.is_empty() {
            true => ctx.upload(name, bytemuck::cast_slice(&[u32::MAX])),
            false => ctx.upload(name, bytemuck::cast_slice(v)),
        };
        let out = |name| ctx.buffer(name, cap.max(1) as u64 * 4, MemoryKind::Device);
        let pairs = Pairs {
            keys: words("compact keys", keys)?,
            vals: words("compact values", vals)?,
            alt_keys: out("compacted keys")?,
            alt_vals: out("compacted values")?,
            count: n,
        };
        let tiles = Tiles {
            counts: ctx.upload("pair tile counts", bytemuck::cast_slice(&counts))?,
            ..tiles
        };
        let kept_word = ctx.upload("kept pairs", bytemuck::bytes_of(&kept))?;
        let mut rec = ctx.recorder()?;
        self.record(
            &mut rec,
            scanner,
            &tiles,
            &pairs,
            kept_word.shader_address(),
            cap,
        )?;
        rec.submit_and_wait()?;
        let read = |b: &Buffer| -> Result<Vec<u32>> {
            let mut v: Vec<u32> = ctx.read_pod(b)?;
            v.truncate(cap as usize);
            Ok(v)
        };
        Ok((read(&pairs.alt_keys)?, read(&pairs.alt_vals)?))
    }
}
