//! What gridray reports about a physical device and what it needs from its limits.

use ash::vk;
use serde::Serialize;

#[derive(Clone, Debug, Serialize)]
pub struct DeviceInfo {
    pub index: usize,
    pub name: String,
    pub kind: DeviceKind,
    pub api_version: String,
    pub driver_version: String,
    pub driver_name: String,
    pub driver_info: String,
    pub subgroup_size: u32,
    pub min_subgroup_size: u32,
    pub max_subgroup_size: u32,
    pub subgroup_size_control: bool,
    pub subgroup_ops_ok: bool,
    pub max_storage_buffer_range: u64,
    pub max_uniform_buffer_range: u64,
    pub max_workgroup_count: [u32; 3],
    pub max_workgroup_size: [u32; 3],
    pub max_workgroup_invocations: u32,
    pub max_shared_memory: u32,
    pub max_push_constants: u32,
    pub timestamp_period_ns: f32,
    pub timestamp_valid_bits: u32,
    pub push_descriptor: bool,
    /// VK_KHR_ray_tracing_pipeline with VK_KHR_acceleration_structure (the `khr-rt` peer).
    pub ray_tracing: bool,
    /// Double precision in shaders (the watertight test's exact fallback).
    pub shader_float64: bool,
    /// VK_KHR_pipeline_executable_properties: the driver reports each compute pipeline's
    /// statistics (registers, shared memory, ...), printed by `--kernel-stats`.
    pub pipeline_statistics: bool,
    #[serde(skip)]
    pub(crate) api_raw: u32,
    #[serde(skip)]
    pub(crate) queue_family: Option<u32>,
}

impl DeviceInfo {
    /// Why gridray cannot run on this device, if it cannot.
    pub fn unsupported_reason(&self) -> Option<String> {
        if self.api_raw < vk::API_VERSION_1_2 {
            return Some(format!(
                "Vulkan {} is below the required 1.2",
                self.api_version
            ));
        }
        if self.queue_family.is_none() {
            return Some("no compute queue with timestamp support".into());
        }
        if !self.subgroup_ops_ok {
            return Some(
                "compute shaders lack subgroup basic/vote/arithmetic/ballot operations".into(),
            );
        }
        if !self.push_descriptor {
            return Some("VK_KHR_push_descriptor is not supported".into());
        }
        if self.max_workgroup_invocations < 256 {
            return Some("fewer than 256 invocations per workgroup".into());
        }
        None
    }

    /// Rank for the default choice: discrete, then integrated, then virtual, then CPU.
    pub(crate) fn preference(&self) -> u32 {
        match self.kind {
            DeviceKind::DiscreteGpu => 0,
            DeviceKind::IntegratedGpu => 1,
            DeviceKind::VirtualGpu => 2,
            DeviceKind::Cpu => 3,
            DeviceKind::Other => 4,
        }
    }
}

pub(crate) fn version_string(v: u32) -> String {
    format!(
        "{}.{}.{}",
        vk::api_version_major(v),
        vk::api_version_minor(v),
        vk::api_version_patch(v)
    )
}

/// Driver versions are vendor-encoded; NVIDIA packs 10.8.8.6 bits.
pub(crate) fn driver_version_string(vendor: u32, v: u32) -> String {
    if vendor == 0x10de {
        format!("{}.{}.{}", v >> 22, (v >> 14) & 0xff, (v >> 6) & 0xff)
    } else {
        version_string(v)
    }
}

/// The kind of a physical device, spelled in reports as `discrete-gpu`, `cpu`, ...
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DeviceKind {
    DiscreteGpu,
    IntegratedGpu,
    VirtualGpu,
    /// A software implementation on the host's cores (lavapipe).
    Cpu,
    Other,
}

impl DeviceKind {
    pub(crate) fn from_vk(t: vk::PhysicalDeviceType) -> Self {
        match t {
            vk::PhysicalDeviceType::DISCRETE_GPU => DeviceKind::DiscreteGpu,
            vk::PhysicalDeviceType::INTEGRATED_GPU => DeviceKind::IntegratedGpu,
            vk::PhysicalDeviceType::VIRTUAL_GPU => DeviceKind::VirtualGpu,
            vk::PhysicalDeviceType::CPU => DeviceKind::Cpu,
            _ => DeviceKind::Other,
        }
    }

    /// A real GPU (discrete, integrated or virtual), whose clocks and targets are a GPU's.
    pub fn is_gpu(self) -> bool {
        matches!(
            self,
            DeviceKind::DiscreteGpu | DeviceKind::IntegratedGpu | DeviceKind::VirtualGpu
        )
    }
}

impl std::fmt::Display for DeviceKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DeviceKind::DiscreteGpu => "discrete GPU",
            DeviceKind::IntegratedGpu => "integrated GPU",
            DeviceKind::VirtualGpu => "virtual GPU",
            DeviceKind::Cpu => "CPU",
            DeviceKind::Other => "other",
        })
    }
}
