//! Physical devices: what each one offers (`describe`), the list `gridray devices` prints, and the
//! choice of one by index, name or preference.

use super::device_info::{driver_version_string, version_string, DeviceInfo, DeviceKind};
use super::instance::{create_instance, load_entry, MessageLog};
use anyhow::{anyhow, bail, Context as _, Result};
use ash::vk;
use std::ffi::CStr;

pub(crate) fn has_device_ext(
    instance: &ash::Instance,
    pdev: vk::PhysicalDevice,
    name: &CStr,
) -> bool {
    // SAFETY: `pdev` was enumerated from this live instance.
    unsafe { instance.enumerate_device_extension_properties(pdev) }
        .map(|v| {
            v.iter().any(|e| {
                e.extension_name_as_c_str()
                    .map(|n| n == name)
                    .unwrap_or(false)
            })
        })
        .unwrap_or(false)
}

pub(crate) fn describe(
    instance: &ash::Instance,
    index: usize,
    pdev: vk::PhysicalDevice,
) -> DeviceInfo {
    // SAFETY (all queries below): `pdev` was enumerated from this live instance, and every
    // structure chained into a query outlives it.
    let base = unsafe { instance.get_physical_device_properties(pdev) };
    let size_control = base.api_version >= vk::API_VERSION_1_3
        || has_device_ext(instance, pdev, ash::ext::subgroup_size_control::NAME);
    let mut p11 = vk::PhysicalDeviceVulkan11Properties::default();
    let mut p12 = vk::PhysicalDeviceVulkan12Properties::default();
    let mut psc = vk::PhysicalDeviceSubgroupSizeControlProperties::default();
    {
        let mut p2 = vk::PhysicalDeviceProperties2::default()
            .push_next(&mut p11)
            .push_next(&mut p12);
        if size_control {
            p2 = p2.push_next(&mut psc);
        }
        // SAFETY: as above.
        unsafe { instance.get_physical_device_properties2(pdev, &mut p2) };
    }
    let mut sc_features = vk::PhysicalDeviceSubgroupSizeControlFeatures::default();
    if size_control {
        let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut sc_features);
        // SAFETY: as above.
        unsafe { instance.get_physical_device_features2(pdev, &mut f2) };
    }
    // SAFETY: as above.
    let base_features = unsafe { instance.get_physical_device_features(pdev) };
    // SAFETY: as above.
    let families = unsafe { instance.get_physical_device_queue_family_properties(pdev) };
    // Prefer a compute-only family (async compute); any compute family with timestamps will do.
    let mut queue_family = None;
    for (i, f) in families.iter().enumerate() {
        if f.queue_flags.contains(vk::QueueFlags::COMPUTE) && f.timestamp_valid_bits > 0 {
            let compute_only = !f.queue_flags.contains(vk::QueueFlags::GRAPHICS);
            if queue_family.is_none() || compute_only {
                queue_family = Some((i as u32, f.timestamp_valid_bits));
            }
            if compute_only {
                break;
            }
        }
    }
    let need = vk::SubgroupFeatureFlags::BASIC
        | vk::SubgroupFeatureFlags::VOTE
        | vk::SubgroupFeatureFlags::ARITHMETIC
        | vk::SubgroupFeatureFlags::BALLOT
        | vk::SubgroupFeatureFlags::SHUFFLE
        | vk::SubgroupFeatureFlags::SHUFFLE_RELATIVE;
    let lim = base.limits;
    let (min_sg, max_sg) = if size_control {
        (psc.min_subgroup_size, psc.max_subgroup_size)
    } else {
        (p11.subgroup_size, p11.subgroup_size)
    };
    DeviceInfo {
        index,
        name: base
            .device_name_as_c_str()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        kind: DeviceKind::from_vk(base.device_type),
        api_version: version_string(base.api_version),
        driver_version: driver_version_string(base.vendor_id, base.driver_version),
        driver_name: p12
            .driver_name_as_c_str()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        driver_info: p12
            .driver_info_as_c_str()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        subgroup_size: p11.subgroup_size,
        min_subgroup_size: min_sg,
        max_subgroup_size: max_sg,
        subgroup_size_control: size_control && sc_features.subgroup_size_control == vk::TRUE,
        subgroup_ops_ok: p11
            .subgroup_supported_stages
            .contains(vk::ShaderStageFlags::COMPUTE)
            && p11.subgroup_supported_operations.contains(need),
        max_storage_buffer_range: lim.max_storage_buffer_range as u64,
        max_uniform_buffer_range: lim.max_uniform_buffer_range as u64,
        max_workgroup_count: lim.max_compute_work_group_count,
        max_workgroup_size: lim.max_compute_work_group_size,
        max_workgroup_invocations: lim.max_compute_work_group_invocations,
        max_shared_memory: lim.max_compute_shared_memory_size,
        max_push_constants: lim.max_push_constants_size,
        timestamp_period_ns: lim.timestamp_period,
        timestamp_valid_bits: queue_family.map(|q| q.1).unwrap_or(0),
        push_descriptor: has_device_ext(instance, pdev, ash::khr::push_descriptor::NAME),
        ray_tracing: super::rt::RT_EXTENSIONS
            .iter()
            .all(|e| has_device_ext(instance, pdev, e)),
        shader_float64: base_features.shader_float64 == vk::TRUE,
        pipeline_statistics: has_device_ext(
            instance,
            pdev,
            ash::khr::pipeline_executable_properties::NAME,
        ),
        api_raw: base.api_version,
        queue_family: queue_family.map(|q| q.0),
    }
}

/// Every physical device with what gridray reports about it.
pub fn list_devices() -> Result<Vec<DeviceInfo>> {
    let entry = load_entry()?;
    let log = MessageLog::default();
    let instance = create_instance(&entry, false, &log)?;
    // SAFETY: the instance is alive until destroyed below, after its last use.
    let result = unsafe { instance.enumerate_physical_devices() }
        .context("vkEnumeratePhysicalDevices failed")
        .map(|devs| {
            devs.iter()
                .enumerate()
                .map(|(i, &p)| describe(&instance, i, p))
                .collect()
        });
    // SAFETY: nothing created from this instance outlives this function.
    unsafe { instance.destroy_instance(None) };
    result
}

pub(crate) fn choose(infos: &[DeviceInfo], want: Option<&str>) -> Result<usize> {
    if infos.is_empty() {
        bail!("no Vulkan device found; on a machine without a GPU install lavapipe (scripts/deps.sh or `apt-get install mesa-vulkan-drivers`)");
    }
    let pick = match want {
        Some(w) if w.trim().is_empty() => {
            bail!("--device is empty: give a device index or part of its name (see `gridray devices`)")
        }
        Some(w) => {
            let found = match w.parse::<usize>() {
                Ok(i) => infos.iter().position(|d| d.index == i),
                Err(_) => infos
                    .iter()
                    .position(|d| d.name.to_lowercase().contains(&w.to_lowercase())),
            };
            found.ok_or_else(|| {
                let names: Vec<_> = infos
                    .iter()
                    .map(|d| format!("{}: {}", d.index, d.name))
                    .collect();
                anyhow!(
                    "no Vulkan device matches '{w}'; devices: {}",
                    names.join(", ")
                )
            })?
        }
        None => infos
            .iter()
            .enumerate()
            .filter(|(_, d)| d.unsupported_reason().is_none())
            .min_by_key(|(_, d)| d.preference())
            .map(|(i, _)| i)
            .ok_or_else(|| {
                let why: Vec<_> = infos
                    .iter()
                    .map(|d| format!("{}: {}", d.name, d.unsupported_reason().unwrap_or_default()))
                    .collect();
                anyhow!("no usable Vulkan device: {}", why.join("; "))
            })?,
    };
    if let Some(why) = infos[pick].unsupported_reason() {
        bail!("device '{}' cannot run gridray: {why}", infos[pick].name);
    }
    Ok(pick)
}
