//! GPU exclusive prefix sum over u32 (stage 3, and the histogram scan inside the radix sort):
//! reduce-then-scan over as many levels as the input needs, so any length works and no workgroup
//! waits for another. Up to 1,024 blocks (about a million elements) the block sums are not scanned
//! by a dispatch of their own: each workgroup of the last pass adds up those before it. Inputs of
//! a few blocks (up to `ONE_GROUP_ITEMS` per invocation) take one workgroup and one dispatch.

use crate::shaders;
use crate::vk::{Buffer, Context, Kernel, KernelDesc, MemoryKind, Recorder};
use anyhow::Result;

const ITEMS: u32 = 4;

/// Up to this many blocks, each workgroup of the last pass adds up the block sums before its own
/// instead of a dispatch scanning them (at most 1,024 reads per workgroup).
const DIRECT_SUM_BLOCKS: u32 = 1024;

/// Elements per invocation of the one-workgroup scan (`ITEMS` in glsl/prims/scan_one_group.comp):
/// inputs of up to this many per invocation of a workgroup (4,096 at 256) take its one dispatch
/// instead of two with a barrier between them. On the H200 the one workgroup scanned 2,244 and
/// 3,579 elements in 5.8 and 7.1 us against 8.3 and 8.5 in two dispatches, but 6,320 in 10.3
/// against 8.4 (at 32 per invocation).
const ONE_GROUP_ITEMS: u32 = 16;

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
    /// The whole scan in one workgroup (inputs of at most `one_group` elements).
    one: Kernel,
    /// Elements the one-workgroup scan takes.
    pub one_group: u32,
    /// Elements one workgroup scans.
    pub block: u32,
}

/// Per-level block-sum buffers for one input length.
pub struct ScanScratch {
    levels: Vec<(Buffer, u32)>,
}

impl ScanScratch {
    pub fn bytes(&self) -> u64 {
        self.levels.iter().map(|(b, _)| b.size).sum()
    }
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
        let one = ctx.kernel(
            &KernelDesc::new(
                "scan_one_group",
                shaders::SCAN_ONE_GROUP,
                0,
                size_of::<Push>() as u32,
            )
            .local(workgroup, 1)
            .spec(2, ONE_GROUP_ITEMS)
            .full_subgroups(),
        )?;
        Ok(Scanner {
            local,
            add,
            add_sums,
            one,
            one_group: workgroup * ONE_GROUP_ITEMS,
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
        self.record_many(rec, &[(data, scratch)], n)
    }

    /// Records in-place exclusive scans of the first `n` elements of several buffers, each with
    /// its scratch from `scratch(n)`: every level's dispatches of all of them run between the same
    /// two barriers, so that independent scans of one length wait on the barriers of one (a
    /// barrier drains the device, which for short scans costs more than their work).
    pub fn record_many(
        &self,
        rec: &mut Recorder,
        scans: &[(&Buffer, &ScanScratch)],
        n: u32,
    ) -> Result<()> {
        if n == 0 || scans.is_empty() {
            return Ok(());
        }
        let level: Vec<(&Buffer, &[(Buffer, u32)])> = scans
            .iter()
            .map(|(data, scratch)| (*data, &scratch.levels[..]))
            .collect();
        self.record_level(rec, &level, n)
    }

    fn record_level(
        &self,
        rec: &mut Recorder,
        scans: &[(&Buffer, &[(Buffer, u32)])],
        n: u32,
    ) -> Result<()> {
        let blocks = n.div_ceil(self.block);
        let push = |data: &Buffer| Push {
            data: data.shader_address(),
            n,
            _pad: 0,
        };
        if blocks > 1 && n <= self.one_group {
            for (data, _) in scans {
                rec.dispatch_linear(&self.one, &[], bytemuck::bytes_of(&push(data)), 1)?;
            }
            let data: Vec<&Buffer> = scans.iter().map(|(data, _)| *data).collect();
            rec.barrier(&data);
            return Ok(());
        }
        let mut touched: Vec<&Buffer> = Vec::with_capacity(2 * scans.len());
        for (data, levels) in scans {
            let (sums, len) = &levels[0];
            debug_assert_eq!(*len, n);
            rec.dispatch_linear(
                &self.local,
                &[sums],
                bytemuck::bytes_of(&push(data)),
                blocks,
            )?;
            touched.extend([*data, sums]);
        }
        rec.barrier(&touched);
        if blocks == 1 {
            return Ok(());
        }
        let direct = blocks <= DIRECT_SUM_BLOCKS;
        if !direct {
            let sums: Vec<(&Buffer, &[(Buffer, u32)])> = scans
                .iter()
                .map(|(_, levels)| (&levels[0].0, &levels[1..]))
                .collect();
            self.record_level(rec, &sums, blocks)?;
        }
        let kernel = if direct { &self.add_sums } else { &self.add };
        for (data, levels) in scans {
            rec.dispatch_linear(
                kernel,
                &[&levels[0].0],
                bytemuck::bytes_of(&push(data)),
                blocks,
            )?;
        }
        let data: Vec<&Buffer> = scans.iter().map(|(data, _)| *data).collect();
        rec.barrier(&data);
        Ok(())
    }

    /// Scans `values` on the GPU and returns the exclusive prefix sums (for tests and tools).
    pub fn scan(&self, ctx: &Context, values: &[u32]) -> Result<Vec<u32>> {
        Ok(self.scan_many(ctx, &[values])?.remove(0))
    }

    /// Scans several inputs of one length together (`record_many`) and returns their exclusive
    /// prefix sums (for tests and tools).
    pub fn scan_many(&self, ctx: &Context, inputs: &[&[u32]]) -> Result<Vec<Vec<u32>>> {
        let n = inputs.first().map_or(0, |v| v.len());
        anyhow::ensure!(
            inputs.iter().all(|v| v.len() == n),
            "scans recorded together need inputs of one length"
        );
        let data = inputs
            .iter()
            .map(|v| ctx.upload("scan input", bytemuck::cast_slice(v)))
            .collect::<Result<Vec<_>>>()?;
        let scratch = data
            .iter()
            .map(|_| self.scratch(ctx, n as u32))
            .collect::<Result<Vec<_>>>()?;
        let scans: Vec<(&Buffer, &ScanScratch)> = data.iter().zip(&scratch).collect();
        let mut rec = ctx.recorder()?;
        self.record_many(&mut rec, &scans, n as u32)?;
        rec.submit_and_wait()?;
        data.iter().map(|d| ctx.read_pod(d)).collect()
    }
}
