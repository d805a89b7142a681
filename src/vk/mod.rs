//! The Vulkan layer: every `unsafe` call in gridray lives in this module. Callers above it see
//! buffers, compute kernels, a command recorder and a timestamp pool, all with safe signatures.

mod buffer;
mod context;
mod device_info;
mod kernel;
mod recorder;
mod rt;
mod timer;

pub use buffer::{Buffer, MemoryKind};
pub use context::{list_devices, Context, ContextOptions};
pub use device_info::DeviceInfo;
pub use kernel::{Kernel, KernelDesc};
pub use recorder::Recorder;
pub use rt::{RtPipeline, RtScene};
pub use timer::Timer;
