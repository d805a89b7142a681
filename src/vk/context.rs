//! Instance, optional validation with a counting messenger, device choice, the compute queue,
//! the command pool and the memory allocator.

use super::device_info::{driver_version_string, type_name, version_string, DeviceInfo};
use anyhow::{anyhow, bail, Context as _, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use std::ffi::{c_void, CStr};
use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Enable the Khronos validation layer with synchronisation validation.
    pub validate: bool,
    /// `INDEX` or a case-insensitive substring of the device name.
    pub device: Option<String>,
    /// Enable the driver's ray-tracing pipeline and acceleration structures where the device has
    /// them (the peer backend `khr-rt`); the grid kernels never need it.
    pub ray_tracing: bool,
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
        }
    }
}

/// Validation messages seen by the messenger (warnings and errors of the validation type).
#[derive(Default)]
pub(crate) struct MessageLog {
    pub(crate) messages: Mutex<Vec<String>>,
}

unsafe extern "system" fn on_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    let serious = severity.intersects(
        vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
            | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
    );
    if serious && types.intersects(vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION) && !data.is_null()
    {
        let msg = if (*data).p_message.is_null() {
            String::from("(no message)")
        } else {
            CStr::from_ptr((*data).p_message)
                .to_string_lossy()
                .into_owned()
        };
        eprintln!("gridray: Vulkan validation: {msg}");
        let log = &*(user as *const MessageLog);
        if let Ok(mut m) = log.messages.lock() {
            m.push(msg);
        }
    }
    vk::FALSE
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
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    pub(crate) log: Box<MessageLog>,
}

impl Drop for Shared {
    fn drop(&mut self) {
        unsafe {
            let _ = self.device.device_wait_idle();
            ManuallyDrop::drop(&mut self.allocator);
            self.device.destroy_command_pool(self.cmd_pool, None);
            self.device.destroy_device(None);
            if let Some((du, m)) = self.debug.take() {
                du.destroy_debug_utils_messenger(m, None);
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

fn load_entry() -> Result<ash::Entry> {
    unsafe { ash::Entry::load() }.map_err(|e| {
        anyhow!("cannot load the Vulkan loader (libvulkan.so.1): {e}; install it with scripts/deps.sh or `apt-get install libvulkan1 mesa-vulkan-drivers`")
    })
}

fn create_instance(
    entry: &ash::Entry,
    validate: bool,
    log: &MessageLog,
) -> Result<(ash::Instance, bool)> {
    let app_name = c"gridray";
    let app = vk::ApplicationInfo::default()
        .application_name(app_name)
        .application_version(1)
        .engine_name(app_name)
        .api_version(vk::API_VERSION_1_3);
    let available_ext = unsafe { entry.enumerate_instance_extension_properties(None) }?;
    let has_debug_utils = available_ext.iter().any(|e| {
        e.extension_name_as_c_str()
            .map(|n| n == ash::ext::debug_utils::NAME)
            .unwrap_or(false)
    });
    let mut layers = Vec::new();
    let mut exts = Vec::new();
    if validate {
        let available = unsafe { entry.enumerate_instance_layer_properties() }?;
        let present = available.iter().any(|l| {
            l.layer_name_as_c_str()
                .map(|n| n == VALIDATION_LAYER)
                .unwrap_or(false)
        });
        if !present {
            bail!("validation requested but VK_LAYER_KHRONOS_validation is not installed (apt-get install vulkan-validationlayers)");
        }
        if !has_debug_utils {
            bail!("validation requested but VK_EXT_debug_utils is not available");
        }
        layers.push(VALIDATION_LAYER.as_ptr());
        exts.push(ash::ext::debug_utils::NAME.as_ptr());
    }
    let enables = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
    let mut features = vk::ValidationFeaturesEXT::default().enabled_validation_features(&enables);
    let mut messenger_info = messenger_create_info(log);
    let mut info = vk::InstanceCreateInfo::default()
        .application_info(&app)
        .enabled_layer_names(&layers)
        .enabled_extension_names(&exts);
    if validate {
        info = info.push_next(&mut features).push_next(&mut messenger_info);
    }
    let instance =
        unsafe { entry.create_instance(&info, None) }.context("vkCreateInstance failed")?;
    Ok((instance, validate))
}

fn messenger_create_info(log: &MessageLog) -> vk::DebugUtilsMessengerCreateInfoEXT<'static> {
    vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(
            vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
        )
        .message_type(
            vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                | vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
        )
        .pfn_user_callback(Some(on_message))
        .user_data(log as *const MessageLog as *mut c_void)
}

fn has_device_ext(instance: &ash::Instance, pdev: vk::PhysicalDevice, name: &CStr) -> bool {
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

fn describe(instance: &ash::Instance, index: usize, pdev: vk::PhysicalDevice) -> DeviceInfo {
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
        unsafe { instance.get_physical_device_properties2(pdev, &mut p2) };
    }
    let mut sc_features = vk::PhysicalDeviceSubgroupSizeControlFeatures::default();
    if size_control {
        let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut sc_features);
        unsafe { instance.get_physical_device_features2(pdev, &mut f2) };
    }
    let base_features = unsafe { instance.get_physical_device_features(pdev) };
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
        | vk::SubgroupFeatureFlags::BALLOT;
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
        kind: type_name(base.device_type).into(),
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
        api_raw: base.api_version,
        queue_family: queue_family.map(|q| q.0),
        device_type: base.device_type,
    }
}

/// Every physical device with what gridray reports about it.
pub fn list_devices() -> Result<Vec<DeviceInfo>> {
    let entry = load_entry()?;
    let log = MessageLog::default();
    let (instance, _) = create_instance(&entry, false, &log)?;
    let result = unsafe { instance.enumerate_physical_devices() }
        .context("vkEnumeratePhysicalDevices failed")
        .map(|devs| {
            devs.iter()
                .enumerate()
                .map(|(i, &p)| describe(&instance, i, p))
                .collect()
        });
    unsafe { instance.destroy_instance(None) };
    result
}

fn choose(infos: &[DeviceInfo], want: Option<&str>) -> Result<usize> {
    if infos.is_empty() {
        bail!("no Vulkan device found; on a machine without a GPU install lavapipe (scripts/deps.sh or `apt-get install mesa-vulkan-drivers`)");
    }
    let pick = match want {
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

impl Context {
    pub fn new(opts: &ContextOptions) -> Result<Context> {
        let entry = load_entry()?;
        let log = Box::<MessageLog>::default();
        let (instance, validation) = create_instance(&entry, opts.validate, &log)?;
        let debug = if validation {
            let du = ash::ext::debug_utils::Instance::new(&entry, &instance);
            let m = unsafe { du.create_debug_utils_messenger(&messenger_create_info(&log), None) }
                .context("creating the debug messenger")?;
            Some((du, m))
        } else {
            None
        };
        let pdevs = unsafe { instance.enumerate_physical_devices() }
            .context("vkEnumeratePhysicalDevices")?;
        let infos: Vec<_> = pdevs
            .iter()
            .enumerate()
            .map(|(i, &p)| describe(&instance, i, p))
            .collect();
        let pick = match choose(&infos, opts.device.as_deref()) {
            Ok(p) => p,
            Err(e) => {
                unsafe {
                    if let Some((du, m)) = &debug {
                        du.destroy_debug_utils_messenger(*m, None);
                    }
                    instance.destroy_instance(None);
                }
                return Err(e);
            }
        };
        let info = infos[pick].clone();
        let pdev = pdevs[pick];
        let family = info.queue_family.expect("checked by unsupported_reason");

        let mut exts = vec![ash::khr::push_descriptor::NAME.as_ptr()];
        let use_size_control = info.subgroup_size_control;
        if use_size_control && info.api_raw < vk::API_VERSION_1_3 {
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
        if use_size_control {
            let mut probe = vk::PhysicalDeviceSubgroupSizeControlFeatures::default();
            let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut probe);
            unsafe { instance.get_physical_device_features2(pdev, &mut f2) };
            sc = sc.compute_full_subgroups(probe.compute_full_subgroups == vk::TRUE);
        }
        let use_rt = opts.ray_tracing && info.ray_tracing;
        if use_rt {
            exts.extend(super::rt::RT_EXTENSIONS.iter().map(|e| e.as_ptr()));
        }
        let mut rt_features = super::rt::RtFeatures::default();
        let features = vk::PhysicalDeviceFeatures::default().shader_float64(info.shader_float64);
        let mut dinfo = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queues)
            .enabled_extension_names(&exts)
            .enabled_features(&features);
        if use_size_control {
            dinfo = dinfo.push_next(&mut sc);
        }
        if use_rt {
            dinfo = rt_features.chain(dinfo);
        }
        let device = unsafe { instance.create_device(pdev, &dinfo, None) }
            .context("vkCreateDevice failed")?;
        let queue = unsafe { device.get_device_queue(family, 0) };
        let cmd_pool = unsafe {
            device.create_command_pool(
                &vk::CommandPoolCreateInfo::default()
                    .queue_family_index(family)
                    .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER),
                None,
            )
        }
        .context("vkCreateCommandPool")?;
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: pdev,
            debug_settings: Default::default(),
            buffer_device_address: use_rt,
            allocation_sizes: Default::default(),
        })
        .context("creating the memory allocator")?;
        let push_descriptor = ash::khr::push_descriptor::Device::new(&instance, &device);
        let rt = use_rt.then(|| super::rt::RtFns::new(&instance, pdev, &device));
        let shared = Arc::new(Shared {
            _entry: entry,
            instance,
            device,
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
            push_descriptor,
            queue,
            cmd_pool,
            rt,
            debug,
            log,
        });
        let mut info = info;
        info.subgroup_size_control = use_size_control;
        Ok(Context {
            shared,
            info,
            validation,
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
            bail!("{n} Vulkan validation message(s); see above");
        }
        Ok(())
    }

    /// Largest byte range one storage-buffer binding may cover on this device.
    pub fn max_binding_bytes(&self) -> u64 {
        self.info.max_storage_buffer_range
    }

    pub fn wait_idle(&self) -> Result<()> {
        unsafe { self.shared.device.device_wait_idle() }.context("vkDeviceWaitIdle")
    }
}
