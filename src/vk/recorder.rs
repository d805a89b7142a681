//! Recording and submitting one command buffer: dispatches, explicit buffer barriers, transfers and
//! timestamps. `submit_and_wait` blocks on a fence.

use super::{Buffer, Context, Kernel, PassTimer, Timer};
use anyhow::{bail, Context as _, Result};
use ash::vk;

pub struct Recorder<'a> {
    pub(super) ctx: &'a Context,
    pub(super) cb: vk::CommandBuffer,
    submitted: bool,
    /// Resources the recorded commands use, released once the submission has completed (or the
    /// recording is dropped unsubmitted).
    kept: Vec<Box<dyn std::any::Any>>,
    /// With a timer that times whole submissions: the query the submission's end writes.
    span_end: Option<(vk::QueryPool, u32)>,
    /// Buffers filled by `fill_early` and not yet waited for by `fill_ready`: each with its value
    /// and whether a barrier has made the fill visible since.
    early: Vec<EarlyFill>,
    /// Inside `beside`: the barriers recorded since its last command, not yet recorded (recorded
    /// before the next command, or held where the body ends).
    deferred: Option<PendingBarrier>,
    deferring: bool,
    /// The trailing barrier of a `beside` body: it joins the next barrier towards device commands
    /// (or the submission's end).
    held: Option<PendingBarrier>,
}

/// A buffer barrier not recorded yet: its buffers and destination stages and accesses (the
/// source is always `SRC_STAGES` and `SRC_ACCESS`).
struct PendingBarrier {
    buffers: Vec<vk::Buffer>,
    stage: vk::PipelineStageFlags,
    access: vk::AccessFlags,
}

impl PendingBarrier {
    fn join(&mut self, other: PendingBarrier) {
        self.buffers.extend(other.buffers);
        self.stage |= other.stage;
        self.access |= other.access;
    }
}

/// A fill recorded ahead of its use (`Recorder::fill_early`).
struct EarlyFill {
    buffer: vk::Buffer,
    value: u32,
    visible: bool,
}

impl Drop for Recorder<'_> {
    fn drop(&mut self) {
        if !self.submitted {
            // SAFETY: the command buffer was never submitted, so nothing uses it; it came from this pool.
            unsafe {
                self.ctx
                    .shared
                    .device
                    .free_command_buffers(self.ctx.shared.cmd_pool, &[self.cb])
            };
        }
    }
}

impl Context {
    pub fn recorder(&self) -> Result<Recorder<'_>> {
        let dev = &self.shared.device;
        // SAFETY: allocation from the context's pool, used from one thread at a time (the Context is not shared across threads while recording).
        let cb = unsafe {
            dev.allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(self.shared.cmd_pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(1),
            )
        }
        .context("allocating a command buffer")?[0];
        let rec = Recorder {
            ctx: self,
            cb,
            submitted: false,
            kept: Vec::new(),
            span_end: None,
            early: Vec::new(),
            deferred: None,
            deferring: false,
            held: None,
        };
        // SAFETY: `cb` was just allocated and is in the initial state.
        unsafe {
            dev.begin_command_buffer(
                cb,
                &vk::CommandBufferBeginInfo::default()
                    .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )
        }
        .context("vkBeginCommandBuffer")?;
        Ok(rec)
    }
}

/// Every stage in which a compute or transfer command of gridray writes a buffer.
const SRC_STAGES: vk::PipelineStageFlags = vk::PipelineStageFlags::from_raw(
    vk::PipelineStageFlags::COMPUTE_SHADER.as_raw() | vk::PipelineStageFlags::TRANSFER.as_raw(),
);
/// Those, and the read of an indirect dispatch's arguments: only the barriers before an indirect
/// dispatch wait for it, as on the H200 a build whose every barrier named it ran 10-25% longer.
const INDIRECT_STAGES: vk::PipelineStageFlags = vk::PipelineStageFlags::from_raw(
    SRC_STAGES.as_raw() | vk::PipelineStageFlags::DRAW_INDIRECT.as_raw(),
);
const SRC_ACCESS: vk::AccessFlags = vk::AccessFlags::from_raw(
    vk::AccessFlags::SHADER_WRITE.as_raw() | vk::AccessFlags::TRANSFER_WRITE.as_raw(),
);
const DST_ACCESS: vk::AccessFlags = vk::AccessFlags::from_raw(
    vk::AccessFlags::SHADER_READ.as_raw()
        | vk::AccessFlags::UNIFORM_READ.as_raw()
        | vk::AccessFlags::SHADER_WRITE.as_raw()
        | vk::AccessFlags::TRANSFER_READ.as_raw()
        | vk::AccessFlags::TRANSFER_WRITE.as_raw(),
);
const INDIRECT_ACCESS: vk::AccessFlags = vk::AccessFlags::from_raw(
    DST_ACCESS.as_raw() | vk::AccessFlags::INDIRECT_COMMAND_READ.as_raw(),
);

impl Recorder<'_> {
    fn dev(&self) -> &ash::Device {
        &self.ctx.shared.device
    }

    /// Dispatches `groups` workgroups with `buffers` bound in order and `push` as push constants.
    pub fn dispatch(
        &mut self,
        k: &Kernel,
        buffers: &[&Buffer],
        push: &[u8],
        groups: [u32; 3],
    ) -> Result<()> {
        let max = self.ctx.info.max_workgroup_count;
        if groups.iter().zip(max.iter()).any(|(g, m)| g > m) {
            bail!(
                "{}: {:?} workgroups exceed the device's {:?}",
                k.name,
                groups,
                max
            );
        }
        if groups.contains(&0) {
            return Ok(());
        }
        self.bind(k, buffers, push)?;
        // SAFETY: the kernel is bound with its bindings and push constants (bind above).
        unsafe {
            self.dev()
                .cmd_dispatch(self.cb, groups[0], groups[1], groups[2])
        };
        Ok(())
    }

    /// Dispatches the workgroups named by the `VkDispatchIndirectCommand` (three u32: x, y, z) at
    /// byte `offset` of `args`, which earlier device work writes. The writer keeps each count
    /// within the device's limits (`max_workgroup_count`); `barrier_indirect` between the write and
    /// this dispatch makes it visible to the indirect read.
    pub fn dispatch_indirect(
        &mut self,
        k: &Kernel,
        buffers: &[&Buffer],
        push: &[u8],
        args: &Buffer,
        offset: u64,
    ) -> Result<()> {
        if !offset.is_multiple_of(4) || offset + 12 > args.size {
            bail!(
                "{}: indirect arguments at byte {offset} of '{}' ({} bytes)",
                k.name,
                args.name,
                args.size
            );
        }
        self.bind(k, buffers, push)?;
        // SAFETY: the kernel is bound (above); `args` was created with indirect usage (every
        // buffer is) and holds the 12 bytes at the 4-aligned `offset` (checked above).
        unsafe { self.dev().cmd_dispatch_indirect(self.cb, args.raw, offset) };
        Ok(())
    }

    /// Binds `k` with `buffers` in order and `push` as push constants, after checking both
    /// against its layout and the device's binding limits.
    fn bind(&mut self, k: &Kernel, buffers: &[&Buffer], push: &[u8]) -> Result<()> {
        self.flush_deferred();
        if buffers.len() != k.bindings as usize {
            bail!(
                "{}: {} buffers given for {} bindings",
                k.name,
                buffers.len(),
                k.bindings
            );
        }
        if push.len() as u32 > k.push_bytes.max(4) {
            bail!(
                "{}: {} bytes of push constants for a {}-byte range",
                k.name,
                push.len(),
                k.push_bytes
            );
        }
        let limit = self.ctx.max_binding_bytes();
        let ubo = self.ctx.info.max_uniform_buffer_range;
        for (i, b) in buffers.iter().enumerate() {
            if b.size > limit {
                bail!("{}: buffer '{}' of {} bytes exceeds the device's {limit}-byte storage binding limit", k.name, b.name, b.size);
            }
            if k.uniform & (1 << i) != 0 && b.size > ubo {
                bail!("{}: buffer '{}' of {} bytes exceeds the device's {ubo}-byte uniform binding limit", k.name, b.name, b.size);
            }
        }
        let infos: Vec<[vk::DescriptorBufferInfo; 1]> = buffers
            .iter()
            .map(|b| {
                [vk::DescriptorBufferInfo::default()
                    .buffer(b.raw)
                    .offset(0)
                    .range(vk::WHOLE_SIZE)]
            })
            .collect();
        let writes: Vec<_> = infos
            .iter()
            .enumerate()
            .map(|(i, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_binding(i as u32)
                    .descriptor_type(super::kernel::binding_type(k.uniform, i as u32))
                    .buffer_info(info)
            })
            .collect();
        // SAFETY: the kernel's layout has exactly these bindings and push range (checked above), and every buffer outlives the submission.
        unsafe {
            let dev = self.dev();
            dev.cmd_bind_pipeline(self.cb, vk::PipelineBindPoint::COMPUTE, k.objects.pipeline);
            // A kernel that reaches all its buffers by address binds none.
            if !writes.is_empty() {
                self.ctx.shared.push_descriptor.cmd_push_descriptor_set(
                    self.cb,
                    vk::PipelineBindPoint::COMPUTE,
                    k.objects.layout,
                    0,
                    &writes,
                );
            }
            if !push.is_empty() {
                dev.cmd_push_constants(
                    self.cb,
                    k.objects.layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    push,
                );
            }
        }
        Ok(())
    }

    /// `groups` workgroups of a 1D kernel, spread over x and y when there are more than the
    /// device allows in x (the shader linearises them with `linear_group_id()`). Returns the
    /// grid it used; the shader must ignore the surplus groups of the last row.
    pub fn dispatch_linear(
        &mut self,
        k: &Kernel,
        buffers: &[&Buffer],
        push: &[u8],
        groups: u32,
    ) -> Result<()> {
        let grid = self.linear_grid(groups);
        self.dispatch(k, buffers, push, grid)
    }

    pub fn linear_grid(&self, groups: u32) -> [u32; 3] {
        let max_x = self.ctx.info.max_workgroup_count[0].max(1);
        if groups <= max_x {
            [groups, 1, 1]
        } else {
            [max_x, groups.div_ceil(max_x), 1]
        }
    }

    /// Makes earlier compute and transfer writes to `buffers` visible to later compute and transfer
    /// commands, and orders all earlier commands before all later ones.
    pub fn barrier(&mut self, buffers: &[&Buffer]) {
        self.buffer_barrier(buffers, SRC_STAGES, DST_ACCESS);
    }

    /// `barrier`, and makes the writes visible to the next indirect dispatch's read of its
    /// arguments too (`dispatch_indirect`).
    pub fn barrier_indirect(&mut self, buffers: &[&Buffer]) {
        self.buffer_barrier(buffers, INDIRECT_STAGES, INDIRECT_ACCESS);
    }

    /// Makes every earlier compute and transfer write visible to later compute and transfer
    /// commands, whichever buffers they went to (kernels that reach their buffers through device
    /// addresses name none).
    pub fn global_barrier(&mut self) {
        self.memory_barrier((SRC_STAGES, SRC_ACCESS), (SRC_STAGES, DST_ACCESS));
    }

    /// Makes device writes to `buffers` visible to the host after the submission's fence.
    pub fn host_barrier(&mut self, buffers: &[&Buffer]) {
        self.buffer_barrier(
            buffers,
            vk::PipelineStageFlags::HOST,
            vk::AccessFlags::HOST_READ,
        );
    }

    fn buffer_barrier(
        &mut self,
        buffers: &[&Buffer],
        dst_stage: vk::PipelineStageFlags,
        dst_access: vk::AccessFlags,
    ) {
        let b = PendingBarrier {
            buffers: buffers.iter().map(|b| b.raw).collect(),
            stage: dst_stage,
            access: dst_access,
        };
        if self.deferring {
            match &mut self.deferred {
                Some(d) => d.join(b),
                None => self.deferred = Some(b),
            }
            return;
        }
        self.record_barrier(b);
    }

    /// Records `b`, with what waits for the next barrier towards device commands: a `beside`
    /// body's held barrier and the early fills not yet made visible (see `fill_early`). A barrier
    /// towards the host leaves both pending.
    fn record_barrier(&mut self, mut b: PendingBarrier) {
        if b.stage.contains(SRC_STAGES) {
            if let Some(h) = self.held.take() {
                b.join(h);
            }
            for f in self.early.iter_mut().filter(|f| !f.visible) {
                f.visible = true;
                b.buffers.push(f.buffer);
            }
        }
        let barriers: Vec<_> = b
            .buffers
            .iter()
            .map(|&raw| {
                vk::BufferMemoryBarrier::default()
                    .src_access_mask(SRC_ACCESS)
                    .dst_access_mask(b.access)
                    .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                    .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                    .buffer(raw)
                    .offset(0)
                    .size(vk::WHOLE_SIZE)
            })
            .collect();
        // SAFETY: recording state; every barrier names a live buffer of this device.
        unsafe {
            self.dev().cmd_pipeline_barrier(
                self.cb,
                SRC_STAGES,
                b.stage,
                vk::DependencyFlags::empty(),
                &[],
                &barriers,
                &[],
            )
        };
    }

    /// Records the barriers a `beside` body left deferred, before a command of its own.
    fn flush_deferred(&mut self) {
        if let Some(d) = self.deferred.take() {
            self.record_barrier(d);
        }
    }

    /// Records `body` to run beside the commands recorded after it: the barriers that end it
    /// (those after its last command) are not recorded there but join the next barrier towards
    /// device commands, so the commands between run while it does. Those commands must neither
    /// touch what `body` writes nor write what it reads (a build's chain waits at every barrier
    /// for all earlier work; a short stage beside a long one costs no wait of its own). Barriers
    /// within `body` are recorded as usual. The submission's end records a barrier still held.
    pub fn beside<R>(&mut self, body: impl FnOnce(&mut Self) -> Result<R>) -> Result<R> {
        let outer = std::mem::replace(&mut self.deferring, true);
        let out = body(self);
        self.deferring = outer;
        if !outer {
            if let Some(d) = self.deferred.take() {
                match &mut self.held {
                    Some(h) => h.join(d),
                    None => self.held = Some(d),
                }
            }
        }
        out
    }

    /// A global memory barrier between the given stages and accesses (the acceleration-structure
    /// builds and ray-tracing stages, which buffer barriers on compute and transfer do not cover).
    pub(super) fn memory_barrier(
        &mut self,
        src: (vk::PipelineStageFlags, vk::AccessFlags),
        dst: (vk::PipelineStageFlags, vk::AccessFlags),
    ) {
        self.flush_deferred();
        if let Some(h) = self.held.take() {
            self.record_barrier(h);
        }
        let b = [vk::MemoryBarrier::default()
            .src_access_mask(src.1)
            .dst_access_mask(dst.1)];
        // SAFETY: a global barrier between valid stage and access masks, in recording state.
        unsafe {
            self.dev().cmd_pipeline_barrier(
                self.cb,
                src.0,
                dst.0,
                vk::DependencyFlags::empty(),
                &b,
                &[],
                &[],
            )
        };
    }

    /// Fills the whole buffer with a repeated 32-bit value.
    pub fn fill(&mut self, b: &Buffer, value: u32) {
        self.flush_deferred();
        // SAFETY: the buffer is live and was created with TRANSFER_DST usage (every buffer is).
        unsafe {
            self.dev()
                .cmd_fill_buffer(self.cb, b.raw, 0, vk::WHOLE_SIZE, value)
        };
    }

    /// Fills the whole buffer with `value` ahead of its use, with no barrier of its own: the next
    /// barrier recorded makes it visible, so the fill runs beside the commands recorded between
    /// (on the H100 a fill with a barrier of its own is another wait in the build's chain). Those
    /// commands must not touch `b`: fill early only a buffer this recording has not used yet. Its
    /// user calls `fill_ready` first.
    pub fn fill_early(&mut self, b: &Buffer, value: u32) {
        // A fill of `b` still pending would race this one.
        if self.take_early(b).is_some_and(|f| !f.visible) {
            self.barrier(&[b]);
        }
        self.fill(b, value);
        self.early.push(EarlyFill {
            buffer: b.raw,
            value,
            visible: false,
        });
    }

    /// Makes `b` hold `value` in every word for the commands recorded next: where `fill_early`
    /// filled it with that value, waits for the fill only if no barrier has since; else fills it
    /// now, with a barrier. The early fill is used up (a second use fills again).
    pub fn fill_ready(&mut self, b: &Buffer, value: u32) {
        match self.take_early(b) {
            Some(f) if f.value == value => {
                if !f.visible {
                    self.barrier(&[b]);
                }
            }
            other => {
                // An early fill of another value still pending would race this one.
                if other.is_some_and(|f| !f.visible) {
                    self.barrier(&[b]);
                }
                self.fill(b, value);
                self.barrier(&[b]);
            }
        }
    }

    /// Removes and returns `b`'s early fill, if any.
    fn take_early(&mut self, b: &Buffer) -> Option<EarlyFill> {
        let i = self.early.iter().position(|f| f.buffer == b.raw)?;
        Some(self.early.remove(i))
    }

    /// Writes a small amount of data (at most 64 KiB) inline.
    pub fn update(&mut self, b: &Buffer, offset: u64, data: &[u8]) {
        self.flush_deferred();
        // SAFETY: at most 64 KiB, 4-byte aligned, within the buffer: the callers write small parameter blocks.
        unsafe { self.dev().cmd_update_buffer(self.cb, b.raw, offset, data) };
    }

    pub fn copy(
        &mut self,
        src: &Buffer,
        dst: &Buffer,
        src_offset: u64,
        dst_offset: u64,
        size: u64,
    ) {
        if size == 0 {
            return;
        }
        self.flush_deferred();
        let region = vk::BufferCopy {
            src_offset,
            dst_offset,
            size,
        };
        // SAFETY: source and destination regions lie within both buffers (the callers copy whole small buffers).
        unsafe {
            self.dev()
                .cmd_copy_buffer(self.cb, src.raw, dst.raw, &[region])
        };
    }

    pub fn reset_timer(&mut self, t: &Timer) {
        // SAFETY: the pool belongs to this device and the reset covers exactly its queries.
        unsafe { self.dev().cmd_reset_query_pool(self.cb, t.pool, 0, t.count) };
    }

    /// A timestamp taken when every earlier command of the queue has completed.
    pub fn timestamp(&mut self, t: &Timer, index: u32) {
        // SAFETY: `index` is below the pool's count (claimed through `PassTimer` or given by the timer's owner).
        unsafe {
            self.dev().cmd_write_timestamp(
                self.cb,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                t.pool,
                index,
            )
        };
    }

    /// Records `body` as the pass `name`: a timestamp before and after it, and a debug label around
    /// it where debug utils are on. The first pass of a timer also resets its queries.
    pub fn pass<R>(
        &mut self,
        timer: &mut PassTimer,
        name: &'static str,
        body: impl FnOnce(&mut Self) -> Result<R>,
    ) -> Result<R> {
        // A timer of whole submissions opens one span at the submission's first pass, which
        // `submit_and_wait` closes; its passes write no timestamps of their own.
        let whole = timer.whole_submissions();
        let span = match (whole, self.span_end) {
            (false, _) => Some(timer.claim(name)?),
            (true, None) => Some(timer.claim(super::WHOLE_SUBMISSION)?),
            (true, Some(_)) => None,
        };
        if let Some((begin, end, first)) = span {
            if first {
                self.reset_timer(timer.timer());
            }
            self.timestamp(timer.timer(), begin);
            if whole {
                self.span_end = Some((timer.timer().pool, end));
            }
        }
        let label = std::ffi::CString::new(name).unwrap_or_default();
        if let Some(l) = &self.ctx.shared.labels {
            // SAFETY: the label string outlives the call; the command buffer is recording.
            unsafe {
                l.cmd_begin_debug_utils_label(
                    self.cb,
                    &vk::DebugUtilsLabelEXT::default().label_name(&label),
                )
            };
        }
        let out = body(self)?;
        if let (Some((_, end, _)), false) = (span, whole) {
            self.timestamp(timer.timer(), end);
        }
        if let Some(l) = &self.ctx.shared.labels {
            // SAFETY: closes the label begun above in this command buffer.
            unsafe { l.cmd_end_debug_utils_label(self.cb) };
        }
        Ok(out)
    }

    /// Keeps `resource` (buffers the recorded commands read or write) alive until the submission
    /// has completed.
    pub fn keep<T: 'static>(&mut self, resource: T) {
        self.kept.push(Box::new(resource));
    }

    pub fn submit_and_wait(mut self) -> Result<()> {
        if let Some(h) = self.held.take() {
            self.record_barrier(h);
        }
        let dev = self.dev().clone();
        let shared = &self.ctx.shared;
        if let Some((pool, end)) = self.span_end.take() {
            // SAFETY: the query was claimed from this pool for this span and reset before its
            // begin was written, in this command buffer.
            unsafe {
                dev.cmd_write_timestamp(self.cb, vk::PipelineStageFlags::BOTTOM_OF_PIPE, pool, end)
            };
        }
        // SAFETY: recording state; ends it once.
        unsafe { dev.end_command_buffer(self.cb) }.context("vkEndCommandBuffer")?;
        let mut slot = shared
            .fence
            .lock()
            .map_err(|_| anyhow::anyhow!("submission fence lock poisoned"))?;
        let fence = match *slot {
            Some(f) => f,
            // SAFETY: a plain fence on a live device.
            None => *slot.insert(
                unsafe { dev.create_fence(&vk::FenceCreateInfo::default(), None) }
                    .context("vkCreateFence")?,
            ),
        };
        let cbs = [self.cb];
        let submit = vk::SubmitInfo::default().command_buffers(&cbs);
        let started = std::time::Instant::now();
        // SAFETY: the command buffer is executable and the queue is used from this thread only.
        let result = unsafe { dev.queue_submit(shared.queue, &[submit], fence) }
            .context("vkQueueSubmit")
            .and_then(|_| {
                // SAFETY: the fence was submitted with the work just above.
                unsafe { dev.wait_for_fences(&[fence], true, u64::MAX) }
                    .context("waiting for the GPU (device lost?)")
            });
        super::context::HostCounters::add(&shared.host.wait_ns, started);
        shared
            .host
            .submits
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        // SAFETY: on success the fence is signalled and nothing waits on it, so it can be reset
        // for the next submission, and the command buffer has completed, so it can be freed.
        let result = result.and_then(|_| unsafe {
            dev.free_command_buffers(shared.cmd_pool, &cbs);
            dev.reset_fences(&[fence]).context("vkResetFences")
        });
        if result.is_err() {
            // The fence may never signal (device lost): the next submission makes a new one.
            *slot = None;
        }
        drop(slot);
        // On failure the command buffer may still be in use; leak it (and what it uses) rather than
        // free it in flight.
        if result.is_err() {
            std::mem::forget(std::mem::take(&mut self.kept));
        }
        self.submitted = true;
        result
    }
}
