//! The logical device on the chosen physical device: its extensions and features (subgroup size
//! control where present; ray tracing only when asked for), the compute queue, the command pool
//! and the memory allocator.

use super::device_info::DeviceInfo;
use anyhow::{Context as _, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};

/// What `create` made; `Shared` owns it and destroys it in reverse order.
pub(crate) struct DeviceParts {
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) cmd_pool: vk::CommandPool,
    pub(crate) allocator: Allocator,
    pub(crate) push_descriptor: ash::khr::push_descriptor::Device,
    pub(crate) rt: Option<super::rt::RtFns>,
    pub(crate) exec_props: Option<ash::khr::pipeline_executable_properties::Device>,
    /// Subgroup size control was enabled.
    pub(crate) size_control: bool,
}

/// Creates the device for `info` (which `physical::choose` accepted); `ray_tracing` enables the
/// driver's ray-tracing extensions and `kernel_stats` its pipeline statistics where the device
/// has them.
pub(crate) fn create(
    instance: &ash::Instance,
    pdev: vk::PhysicalDevice,
    info: &DeviceInfo,
    ray_tracing: bool,
    kernel_stats: bool,
) -> Result<DeviceParts> {
    let family = info.queue_family.expect("checked by unsupported_reason");
    let mut exts = vec![ash::khr::push_descriptor::NAME.as_ptr()];
    let size_control = info.subgroup_size_control;
    if size_control && info.api_raw < vk::API_VERSION_1_3 {
        exts.push(ash::ext::subgroup_size_control::NAME.as_ptr());
    }
    let prio = [1.0f32];
    let queues = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(family)
        .queue_priorities(&prio)];
    let mut sc = vk::PhysicalDeviceSubgroupSizeControlFeatures::default()
        .subgroup_size_control(true)
        .compute_full_subgroups(true);
    // computeFullSubgroups may be unsupported even where size control is; ask for what exists.
    if size_control {
        let mut probe = vk::PhysicalDeviceSubgroupSizeControlFeatures::default();
        let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut probe);
        // SAFETY: `pdev` belongs to this live instance; `probe` outlives the call.
        unsafe { instance.get_physical_device_features2(pdev, &mut f2) };
        sc = sc.compute_full_subgroups(probe.compute_full_subgroups == vk::TRUE);
    }
    let use_stats = kernel_stats && info.pipeline_statistics;
    if use_stats {
        exts.push(ash::khr::pipeline_executable_properties::NAME.as_ptr());
    }
    let mut stats_feature = vk::PhysicalDevicePipelineExecutablePropertiesFeaturesKHR::default()
        .pipeline_executable_info(true);
    let use_rt = ray_tracing && info.ray_tracing;
    if use_rt {
        exts.extend(super::rt::RT_EXTENSIONS.iter().map(|e| e.as_ptr()));
    }
    // Buffer device addresses (core in Vulkan 1.2): the arrays that grow with the scene are read
    // and written through them, so no storage-binding limit caps the scene size.
    let mut probe12 = vk::PhysicalDeviceVulkan12Features::default();
    {
        let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut probe12);
        // SAFETY: `pdev` belongs to this live instance; `probe12` outlives the call.
        unsafe { instance.get_physical_device_features2(pdev, &mut f2) };
    }
    if probe12.buffer_device_address != vk::TRUE {
        return Err(crate::Error::DeviceLacks {
            device: info.name.clone(),
            feature: "bufferDeviceAddress (Vulkan 1.2)".into(),
        }
        .into());
    }
    let mut v12 = vk::PhysicalDeviceVulkan12Features::default().buffer_device_address(true);
    let mut rt_features = super::rt::RtFeatures::default();
    let features = vk::PhysicalDeviceFeatures::default().shader_float64(info.shader_float64);
    let mut dinfo = vk::DeviceCreateInfo::default()
        .queue_create_infos(&queues)
        .enabled_extension_names(&exts)
        .enabled_features(&features)
        .push_next(&mut v12);
    if size_control {
        dinfo = dinfo.push_next(&mut sc);
    }
    if use_rt {
        dinfo = rt_features.chain(dinfo);
    }
    if use_stats {
        dinfo = dinfo.push_next(&mut stats_feature);
    }
    // SAFETY: every extension and feature requested was reported by this physical device, and all
    // chained structures are locals that outlive the call.
    let device =
        unsafe { instance.create_device(pdev, &dinfo, None) }.context("vkCreateDevice failed")?;
    // SAFETY: queue 0 of `family` was requested in `queues`.
    let queue = unsafe { device.get_device_queue(family, 0) };
    // SAFETY: a valid create info for a family of this device.
    let cmd_pool = unsafe {
        device.create_command_pool(
            &vk::CommandPoolCreateInfo::default()
                .queue_family_index(family)
                .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER),
            None,
        )
    };
    let cmd_pool = match cmd_pool {
        Ok(p) => p,
        Err(e) => {
            // SAFETY: nothing else was created from the device yet.
            unsafe { device.destroy_device(None) };
            return Err(e).context("vkCreateCommandPool");
        }
    };
    let allocator = Allocator::new(&AllocatorCreateDesc {
        instance: instance.clone(),
        device: device.clone(),
        physical_device: pdev,
        debug_settings: Default::default(),
        buffer_device_address: true,
        allocation_sizes: Default::default(),
    });
    let allocator = match allocator {
        Ok(a) => a,
        Err(e) => {
            // SAFETY: only the command pool was created from the device, and nothing uses it.
            unsafe {
                device.destroy_command_pool(cmd_pool, None);
                device.destroy_device(None);
            }
            return Err(e).context("creating the memory allocator");
        }
    };
    let push_descriptor = ash::khr::push_descriptor::Device::new(instance, &device);
    let rt = use_rt.then(|| super::rt::RtFns::new(instance, pdev, &device));
    let exec_props =
        use_stats.then(|| ash::khr::pipeline_executable_properties::Device::new(instance, &device));
    Ok(DeviceParts {
        device,
        queue,
        cmd_pool,
        allocator,
        push_descriptor,
        rt,
        exec_props,
        size_control,
    })
}
