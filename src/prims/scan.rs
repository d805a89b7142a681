//! GPU exclusive prefix sum over u32 (stage 3, and the histogram scan inside the radix sort):
//! reduce-then-scan over as many levels as the input needs, so any length works and no workgroup
//! waits for another. Up to 1,024 blocks (about a million elements) the block sums are not scanned
//! by a dispatch of their own: each workgroup of the last pass adds up those before it.

use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, MemoryKind, Recorder};
use anyhow::Result;

const ITEMS: u32 = 4;

/// Up to this many blocks, each workgroup of the last pass adds up the block sums before its own
/// instead of a dispatch scanning them (at most 1,024 reads per workgroup).
const DIRECT_SUM_BLOCKS: u32 = 1024;

/// Both kernels' push constants (`Push` in glsl/prims/scan_local.comp and add_offsets.comp): the
/// data's device address and its length.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Push {
    data: [u32; 2],
    n: u32,
    _pad: u32,
}

pub struct Scanner {
    local: Kernel,
    add: Kernel,
    /// `add` summing the unscanned block sums itself (inputs of at most DIRECT_SUM_BLOCKS blocks).
    add_sums: Kernel,
    /// Elements one workgroup scans.
    pub block: u32,
}

/// Per-level block-sum buffers for one input length.
pub struct ScanScratch {
    levels: Vec<(Buffer, u32)>,
}

impl Scanner {
    pub fn new(ctx: &Context, workgroup: u32) -> Result<Scanner> {
        let desc = |name, spirv| {
            KernelDesc::new(name, spirv, 1, size_of::<Push>() as u32)
                .local(workgroup, 1)
                .spec(2, ITEMS)
        };
        let local = ctx.kernel(&desc("scan_local", shaders::SCAN_LOCAL).full_subgroups())?;
        let add = ctx.kernel(&desc("add_offsets", shaders::ADD_OFFSETS))?;
        let add_sums = ctx.kernel(
            &desc("add_block_sums", shaders::ADD_OFFSETS)
                .spec(3, 1)
                .full_subgroups(),
        )?;
        Ok(Scanner {
            local,
            add,
            add_sums,
            block: workgroup * ITEMS,
        })
    }

    /// Block-sum buffers for scanning `n` elements.
    pub fn scratch(&self, ctx: &Context, n: u32) -> Result<ScanScratch> {
        let mut levels = Vec::new();
        let mut len = n;
        loop {
            let blocks = len.div_ceil(self.block).max(1);
            levels.push((
                ctx.buffer("scan block sums", blocks as u64 * 4, MemoryKind::Device)?,
                len,
            ));
            if blocks == 1 {
                break;
            }
            len = blocks;
        }
        Ok(ScanScratch { levels })
    }

    /// Records an in-place exclusive scan of the first `n` elements of `data`. `scratch` must come
    /// from `scratch(n)`. Leaves `data` and the scratch visible to later commands.
    pub fn record(
        &self,
        rec: &mut Recorder,
        data: &Buffer,
        n: u32,
        scratch: &ScanScratch,
    ) -> Result<()> {
        if n == 0 {
            return Ok(());
        }
        self.record_level(rec, data, n, &scratch.levels)
    }

    fn record_level(
        &self,
        rec: &mut Recorder,
        data: &Buffer,
        n: u32,
        levels: &[(Buffer, u32)],
    ) -> Result<()> {
        let (sums, len) = &levels[0];
        debug_assert_eq!(*len, n);
        let blocks = n.div_ceil(self.block);
        let push = Push {
            data: data.shader_address(),
            n,
            _pad: 0,
        };
        let push = bytemuck::bytes_of(&push);
        rec.dispatch_linear(&self.local, &[sums], push, blocks)?;
        rec.barrier(&[data, sums]);
        if blocks > 1 && blocks <= DIRECT_SUM_BLOCKS {
            rec.dispatch_linear(&self.add_sums, &[sums], push, blocks)?;
            rec.barrier(&[data]);
        } else if blocks > 1 {
            self.record_level(rec, sums, blocks, &levels[1..])?;
            rec.dispatch_linear(&self.add, &[sums], push, blocks)?;
            rec.barrier(&[data]);
        }
        Ok(())
    }

    /// Scans `values` on the GPU and returns the exclusive prefix sums (for tests and tools).
    pub fn scan(&self, ctx: &Context, values: &[u32]) -> Result<Vec<u32>> {
        let n = values.len() as u32;
        let data = ctx.upload("scan input", bytemuck::cast_slice(values))?;
        let scratch = self.scratch(ctx, n)?;
        let mut rec = ctx.recorder()?;
        self.record(&mut rec, &data, n, &scratch)?;
        rec.submit_and_wait()?;
        ctx.read_pod(&data)
    }
}
