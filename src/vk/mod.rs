//! The Vulkan layer: every `unsafe` call in gridray lives in this module, each block with a
//! `// SAFETY:` note. Callers above it see buffers, compute kernels, a command recorder with named
//! timed passes, and the driver's ray-tracing objects, all with safe signatures.
//!
//! - `instance`: loader, instance, validation layer and its messenger
//! - `physical`: what each physical device offers, and the choice of one
//! - `device`: the logical device, its queue, command pool and allocator
//! - `context`: the `Context` that owns them; `buffer`, `kernel`, `recorder`, `timer`, `rt` hang off it
//! - `kernel_stats`: the driver's statistics of a compute pipeline, for `--kernel-stats`

mod buffer;
mod context;
mod device;
mod device_info;
mod instance;
mod kernel;
mod kernel_stats;
mod physical;
mod recorder;
mod rt;
mod timer;

pub use buffer::{Buffer, MemoryKind};
pub use context::{Context, ContextOptions, HostStats};
pub use device_info::{DeviceInfo, DeviceKind};
pub use kernel::{Kernel, KernelDesc};
pub use physical::list_devices;
pub use recorder::Recorder;
pub use rt::{RtPipeline, RtScene, RtShaders};
pub use timer::{PassTime, PassTimer, Timer, WHOLE_SUBMISSION};
