//! The context every buffer, kernel and recorder hangs off: instance (with validation), the chosen
//! device, its queue and allocator, kept alive together by `Shared`.

use super::device_info::DeviceInfo;
use super::instance::{create_instance, load_entry, MessageLog, Messenger};
use super::physical::{choose, describe};
use crate::error::Error;
use anyhow::{Context as _, Result};
use ash::vk;
use gpu_allocator::vulkan::Allocator;
use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex};

#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Enable the Khronos validation layer with synchronisation validation.
    pub validate: bool,
    /// `INDEX` or a case-insensitive substring of the device name.
    pub device: Option<String>,
    /// Enable the driver's ray-tracing pipeline and acceleration structures where the device has
    /// them (the `khr-rt` backend); the grid kernels never need it.
    pub ray_tracing: bool,
    /// Print the driver's statistics of every compute pipeline as it is created, where the device
    /// reports them (VK_KHR_pipeline_executable_properties).
    pub kernel_stats: bool,
}

impl ContextOptions {
    /// Options from the environment: `GRIDRAY_VALIDATE=1` turns validation on, `GRIDRAY_DEVICE`
    /// picks the device. Tests use this so the whole suite runs under validation.
    pub fn from_env() -> Self {
        ContextOptions {
            validate: std::env::var("GRIDRAY_VALIDATE")
                .map(|v| v != "0")
                .unwrap_or(false),
            device: std::env::var("GRIDRAY_DEVICE").ok(),
            ray_tracing: false,
            kernel_stats: false,
        }
    }
}

/// Objects whose lifetime every buffer and kernel shares; destroyed last.
pub(crate) struct Shared {
    _entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    pub(crate) device: ash::Device,
    pub(crate) allocator: ManuallyDrop<Mutex<Allocator>>,
    pub(crate) push_descriptor: ash::khr::push_descriptor::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) cmd_pool: vk::CommandPool,
    /// The ray-tracing entry points and limits, when enabled.
    pub(crate) rt: Option<super::rt::RtFns>,
    /// Pipeline statistics queries, where `ContextOptions::kernel_stats` asked and the device has them.
    pub(crate) exec_props: Option<ash::khr::pipeline_executable_properties::Device>,
    /// Debug labels on command buffers (with validation, where debug utils are enabled).
    pub(crate) labels: Option<ash::ext::debug_utils::Device>,
    messenger: Option<Messenger>,
    pub(crate) log: Box<MessageLog>,
    /// Host time spent creating buffers and waiting on submissions (see `HostStats`).
    pub(crate) host: HostCounters,
    /// The fence every submission signals, made once and reset after each wait: creating and
    /// destroying one per submission cost 0.7 ms of host time on the H100's driver, three times
    /// the uniform grid's whole GPU build.
    pub(crate) fence: Mutex<Option<vk::Fence>>,
}

/// Running totals of host time the context spends on behalf of its callers, in nanoseconds.
#[derive(Default)]
pub(crate) struct HostCounters {
    pub(crate) alloc_ns: std::sync::atomic::AtomicU64,
    pub(crate) wait_ns: std::sync::atomic::AtomicU64,
    pub(crate) submits: std::sync::atomic::AtomicU64,
    pub(crate) timer_ns: std::sync::atomic::AtomicU64,
}

impl HostCounters {
    pub(crate) fn add(counter: &std::sync::atomic::AtomicU64, since: std::time::Instant) {
        counter.fetch_add(
            since.elapsed().as_nanos() as u64,
            std::sync::atomic::Ordering::Relaxed,
        );
    }
}

/// Where a job's host wall time went, as running totals (subtract two snapshots for one job):
/// creating and freeing buffers (memory allocation and binding included), waiting for submissions
/// to finish (GPU execution included), and creating timestamp pools and reading them. The rest is
/// command recording and the caller's own work.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct HostStats {
    pub alloc_ms: f64,
    pub wait_ms: f64,
    pub submissions: u64,
    pub timer_ms: f64,
}

impl HostStats {
    pub fn since(self, earlier: HostStats) -> HostStats {
        HostStats {
            alloc_ms: self.alloc_ms - earlier.alloc_ms,
            wait_ms: self.wait_ms - earlier.wait_ms,
            submissions: self.submissions - earlier.submissions,
            timer_ms: self.timer_ms - earlier.timer_ms,
        }
    }
}

impl Drop for Shared {
    fn drop(&mut self) {
        // SAFETY: `Shared` is dropped when the last buffer, kernel and recorder holding it is gone,
        // so after the idle wait nothing uses the device; objects go in reverse creation order.
        unsafe {
            let _ = self.device.device_wait_idle();
            if let Some(f) = self.fence.get_mut().ok().and_then(|f| f.take()) {
                self.device.destroy_fence(f, None);
            }
            ManuallyDrop::drop(&mut self.allocator);
            self.device.destroy_command_pool(self.cmd_pool, None);
            self.device.destroy_device(None);
            if let Some(m) = self.messenger.take() {
                m.destroy();
            }
            self.instance.destroy_instance(None);
        }
    }
}

/// A Vulkan device ready for compute work.
pub struct Context {
    pub(crate) shared: Arc<Shared>,
    pub info: DeviceInfo,
    pub validation: bool,
}

impl Context {
    /// Host time spent so far creating buffers and waiting on submissions.
    pub fn host_stats(&self) -> HostStats {
        use std::sync::atomic::Ordering::Relaxed;
        let h = &self.shared.host;
        HostStats {
            alloc_ms: h.alloc_ns.load(Relaxed) as f64 * 1e-6,
            wait_ms: h.wait_ns.load(Relaxed) as f64 * 1e-6,
            submissions: h.submits.load(Relaxed),
            timer_ms: h.timer_ns.load(Relaxed) as f64 * 1e-6,
        }
    }

    pub fn new(opts: &ContextOptions) -> Result<Context> {
        let entry = load_entry()?;
        let log = Box::<MessageLog>::default();
        let instance = create_instance(&entry, opts.validate, &log)?;
        // Everything made from the instance before `Shared` owns it is freed on each error path.
        let destroy = |instance: &ash::Instance, messenger: &Option<Messenger>| {
            // SAFETY: nothing else created from the instance is alive.
            unsafe {
                if let Some(m) = messenger {
                    m.destroy();
                }
                instance.destroy_instance(None);
            }
        };
        let messenger = match opts
            .validate
            .then(|| Messenger::new(&entry, &instance, &log))
            .transpose()
        {
            Ok(m) => m,
            Err(e) => {
                destroy(&instance, &None);
                return Err(e);
            }
        };
        // SAFETY: the instance is alive.
        let pdevs = match unsafe { instance.enumerate_physical_devices() } {
            Ok(p) => p,
            Err(e) => {
                destroy(&instance, &messenger);
                return Err(e).context("vkEnumeratePhysicalDevices");
            }
        };
        let infos: Vec<_> = pdevs
            .iter()
            .enumerate()
            .map(|(i, &p)| describe(&instance, i, p))
            .collect();
        let chosen = choose(&infos, opts.device.as_deref()).and_then(|pick| {
            let parts = super::device::create(
                &instance,
                pdevs[pick],
                &infos[pick],
                opts.ray_tracing,
                opts.kernel_stats,
            )?;
            Ok((pick, parts))
        });
        let (pick, parts) = match chosen {
            Ok(c) => c,
            Err(e) => {
                destroy(&instance, &messenger);
                return Err(e);
            }
        };
        let labels = messenger
            .as_ref()
            .map(|_| ash::ext::debug_utils::Device::new(&instance, &parts.device));
        let mut info = infos[pick].clone();
        info.subgroup_size_control = parts.size_control;
        if opts.kernel_stats && !info.pipeline_statistics {
            eprintln!(
                "kernel statistics: {} does not report pipeline statistics (no VK_KHR_pipeline_executable_properties)",
                info.name
            );
        }
        // GRIDRAY_MAX_BINDING_BYTES lowers the binding limit gridray plans with, so that the
        // batching and tiling paths can be exercised with small inputs (tests do).
        if let Some(cap) = std::env::var("GRIDRAY_MAX_BINDING_BYTES")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
        {
            info.max_storage_buffer_range = info.max_storage_buffer_range.min(cap.max(1 << 16));
        }
        let shared = Arc::new(Shared {
            _entry: entry,
            instance,
            device: parts.device,
            allocator: ManuallyDrop::new(Mutex::new(parts.allocator)),
            push_descriptor: parts.push_descriptor,
            queue: parts.queue,
            cmd_pool: parts.cmd_pool,
            rt: parts.rt,
            exec_props: parts.exec_props,
            labels,
            messenger,
            log,
            host: HostCounters::default(),
            fence: Mutex::new(None),
        });
        Ok(Context {
            shared,
            info,
            validation: opts.validate,
        })
    }

    /// Validation messages reported so far (empty without `--validate`).
    pub fn validation_messages(&self) -> Vec<String> {
        self.shared
            .log
            .messages
            .lock()
            .map(|m| m.clone())
            .unwrap_or_default()
    }

    /// Fails if the validation layer reported anything (with validation on, any message is an error).
    pub fn check_validation(&self) -> Result<()> {
        let n = self.validation_messages().len();
        if n > 0 {
            return Err(Error::Validation { messages: n }.into());
        }
        Ok(())
    }

    /// Largest byte range one storage-buffer binding may cover on this device.
    pub fn max_binding_bytes(&self) -> u64 {
        self.info.max_storage_buffer_range
    }

    pub fn wait_idle(&self) -> Result<()> {
        // SAFETY: the device is alive for as long as `self`.
        unsafe { self.shared.device.device_wait_idle() }.context("vkDeviceWaitIdle")
    }
}
