//! Storage buffers backed by gpu-allocator, with upload and readback through staging copies.

use super::context::{Context, Shared};
use anyhow::{anyhow, bail, Context as _, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MemoryKind {
    /// Device-local working memory.
    Device,
    /// Host-visible, written by the host and read by the device.
    Upload,
    /// Host-visible, written by the device and read by the host.
    Readback,
}

pub struct Buffer {
    shared: Arc<Shared>,
    pub(crate) raw: vk::Buffer,
    alloc: Option<Allocation>,
    /// Bytes the caller asked for (the Vulkan buffer may be larger: zero-size requests get 16 bytes).
    pub size: u64,
    pub name: String,
}

impl Drop for Buffer {
    fn drop(&mut self) {
        let started = std::time::Instant::now();
        // SAFETY: the buffer was created on this device and its owner guarantees no submission using it is still running (every submission is waited for).
        unsafe { self.shared.device.destroy_buffer(self.raw, None) };
        if let Some(a) = self.alloc.take() {
            if let Ok(mut alloc) = self.shared.allocator.lock() {
                let _ = alloc.free(a);
            }
        }
        super::context::HostCounters::add(&self.shared.host.alloc_ns, started);
    }
}

impl Buffer {
    /// The buffer's device address as the shaders' `uvec2` (low word first), for push constants
    /// of shaders that reach it through a buffer reference (glsl/addr.glsl).
    pub fn shader_address(&self) -> [u32; 2] {
        self.shader_address_at(0)
    }

    /// The device address of byte `offset` of the buffer, as two words.
    pub fn shader_address_at(&self, offset: u64) -> [u32; 2] {
        debug_assert!(offset <= self.size);
        let a = self.device_address() + offset;
        [a as u32, (a >> 32) as u32]
    }

    /// The buffer's device address (every buffer is created with device-address usage).
    pub(super) fn device_address(&self) -> vk::DeviceAddress {
        // SAFETY: the buffer belongs to this device, which has buffer device address enabled whenever a caller asks for addresses (ray tracing).
        unsafe {
            self.shared
                .device
                .get_buffer_device_address(&vk::BufferDeviceAddressInfo::default().buffer(self.raw))
        }
    }

    /// The bytes of a host-visible buffer.
    pub fn mapped(&self) -> Result<&[u8]> {
        let a = self.alloc.as_ref().and_then(|a| a.mapped_slice());
        a.map(|s| &s[..self.size as usize])
            .ok_or_else(|| anyhow!("buffer '{}' is not host-visible", self.name))
    }

    pub fn mapped_mut(&mut self) -> Result<&mut [u8]> {
        let size = self.size as usize;
        let name = self.name.clone();
        let a = self.alloc.as_mut().and_then(|a| a.mapped_slice_mut());
        a.map(|s| &mut s[..size])
            .ok_or_else(|| anyhow!("buffer '{name}' is not host-visible"))
    }
}

impl Context {
    /// A storage buffer of `size` bytes. Sizes are exact; a zero size still yields a valid buffer.
    pub fn buffer(&self, name: &str, size: u64, kind: MemoryKind) -> Result<Buffer> {
        self.buffer_with(name, size, kind, vk::BufferUsageFlags::empty())
    }

    /// A buffer with usages beyond storage and transfer. With ray tracing enabled every buffer can
    /// also be read by acceleration-structure builds through its device address, so the scene's
    /// vertex and index buffers serve the grid and the driver's structures alike.
    pub(super) fn buffer_with(
        &self,
        name: &str,
        size: u64,
        kind: MemoryKind,
        extra: vk::BufferUsageFlags,
    ) -> Result<Buffer> {
        let started = std::time::Instant::now();
        let made = self.create_buffer(name, size, kind, extra);
        super::context::HostCounters::add(&self.shared.host.alloc_ns, started);
        made
    }

    fn create_buffer(
        &self,
        name: &str,
        size: u64,
        kind: MemoryKind,
        extra: vk::BufferUsageFlags,
    ) -> Result<Buffer> {
        let vk_size = size.max(16).next_multiple_of(4);
        let mut usage = vk::BufferUsageFlags::STORAGE_BUFFER
            | vk::BufferUsageFlags::UNIFORM_BUFFER
            | vk::BufferUsageFlags::TRANSFER_SRC
            | vk::BufferUsageFlags::TRANSFER_DST
            | vk::BufferUsageFlags::SHADER_DEVICE_ADDRESS
            // Any buffer may hold the arguments of an indirect dispatch that a kernel writes.
            | vk::BufferUsageFlags::INDIRECT_BUFFER
            | extra;
        if self.shared.rt.is_some() {
            usage |= vk::BufferUsageFlags::ACCELERATION_STRUCTURE_BUILD_INPUT_READ_ONLY_KHR;
        }
        let dev = &self.shared.device;
        // SAFETY: a valid create info with a non-zero size on a live device.
        let raw = unsafe {
            dev.create_buffer(
                &vk::BufferCreateInfo::default()
                    .size(vk_size)
                    .usage(usage)
                    .sharing_mode(vk::SharingMode::EXCLUSIVE),
                None,
            )
        }
        .with_context(|| format!("creating buffer '{name}' of {size} bytes"))?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { dev.get_buffer_memory_requirements(raw) };
        let location = match kind {
            MemoryKind::Device => MemoryLocation::GpuOnly,
            MemoryKind::Upload => MemoryLocation::CpuToGpu,
            MemoryKind::Readback => MemoryLocation::GpuToCpu,
        };
        let alloc = self
            .shared
            .allocator
            .lock()
            .map_err(|_| anyhow!("allocator lock poisoned"))?
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location,
                linear: true,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            });
        let alloc = match alloc {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: `raw` is unbound and unused; this is its only destroy.
                unsafe { dev.destroy_buffer(raw, None) };
                bail!("allocating {size} bytes for '{name}': {e}");
            }
        };
        // SAFETY: the allocation came from this device's allocator for these requirements, so memory and offset fit the buffer.
        let bound = unsafe { dev.bind_buffer_memory(raw, alloc.memory(), alloc.offset()) };
        let buf = Buffer {
            shared: self.shared.clone(),
            raw,
            alloc: Some(alloc),
            size,
            name: name.to_string(),
        };
        bound.with_context(|| format!("binding memory of '{name}'"))?;
        Ok(buf)
    }

    /// A device-local buffer holding `data`.
    pub fn upload(&self, name: &str, data: &[u8]) -> Result<Buffer> {
        self.upload_with(name, data, vk::BufferUsageFlags::empty())
    }

    pub(super) fn upload_with(
        &self,
        name: &str,
        data: &[u8],
        extra: vk::BufferUsageFlags,
    ) -> Result<Buffer> {
        let dst = self.buffer_with(name, data.len() as u64, MemoryKind::Device, extra)?;
        if !data.is_empty() {
            let mut staging = self.buffer(
                &format!("{name} (staging)"),
                data.len() as u64,
                MemoryKind::Upload,
            )?;
            staging.mapped_mut()?.copy_from_slice(data);
            let mut rec = self.recorder()?;
            rec.copy(&staging, &dst, 0, 0, data.len() as u64);
            rec.barrier(&[&dst]);
            rec.submit_and_wait()?;
        }
        Ok(dst)
    }

    /// `len` bytes of `src` from `offset`, copied back to the host.
    pub fn read(&self, src: &Buffer, offset: u64, len: u64) -> Result<Vec<u8>> {
        if len == 0 {
            return Ok(Vec::new());
        }
        if offset + len > src.size {
            bail!(
                "reading {len} bytes at {offset} from '{}' of {} bytes",
                src.name,
                src.size
            );
        }
        let staging = self.buffer(
            &format!("{} (readback)", src.name),
            len,
            MemoryKind::Readback,
        )?;
        let mut rec = self.recorder()?;
        rec.copy(src, &staging, offset, 0, len);
        rec.host_barrier(&[&staging]);
        rec.submit_and_wait()?;
        Ok(staging.mapped()?.to_vec())
    }

    /// The whole buffer as `T`s.
    pub fn read_pod<T: bytemuck::Pod>(&self, src: &Buffer) -> Result<Vec<T>> {
        let bytes = self.read(src, 0, src.size)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }
}
