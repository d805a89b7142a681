//! The Vulkan loader, the instance and, with validation, the Khronos layer (synchronisation
//! validation on) with a messenger that counts every warning and error it reports.

use anyhow::{anyhow, bail, Context as _, Result};
use ash::vk;
use std::ffi::{c_void, CStr};
use std::sync::Mutex;

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Validation messages seen by the messenger (warnings and errors of the validation type).
#[derive(Default)]
pub(crate) struct MessageLog {
    pub(crate) messages: Mutex<Vec<String>>,
}

/// # Safety
/// Called by the validation layer with a valid callback-data pointer (or null) and the
/// `user_data` given at creation, which points at a `MessageLog` boxed in `Shared`, alive as long
/// as the messenger.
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
        // SAFETY: `data` is non-null and valid for the call; `p_message` is a NUL-terminated string
        // when non-null.
        let msg = if unsafe { (*data).p_message.is_null() } {
            String::from("(no message)")
        } else {
            unsafe { CStr::from_ptr((*data).p_message) }
                .to_string_lossy()
                .into_owned()
        };
        eprintln!("gridray: Vulkan validation: {msg}");
        // SAFETY: `user` is the boxed MessageLog registered with this messenger (see above).
        let log = unsafe { &*(user as *const MessageLog) };
        if let Ok(mut m) = log.messages.lock() {
            m.push(msg);
        }
    }
    vk::FALSE
}

pub(crate) fn load_entry() -> Result<ash::Entry> {
    // SAFETY: loading libvulkan.so.1 runs its initialisers; the loader is designed to be loaded so.
    unsafe { ash::Entry::load() }.map_err(|e| {
        anyhow!("cannot load the Vulkan loader (libvulkan.so.1): {e}; install it with scripts/deps.sh or `apt-get install libvulkan1 mesa-vulkan-drivers`")
    })
}

fn has_instance_ext(entry: &ash::Entry, name: &CStr) -> Result<bool> {
    // SAFETY: a plain query of the loader with no layer named.
    let available = unsafe { entry.enumerate_instance_extension_properties(None) }?;
    Ok(available.iter().any(|e| {
        e.extension_name_as_c_str()
            .map(|n| n == name)
            .unwrap_or(false)
    }))
}

/// Creates the instance; with `validate`, the validation layer (with synchronisation validation)
/// and debug utils, whose messenger also covers instance creation itself.
pub(crate) fn create_instance(
    entry: &ash::Entry,
    validate: bool,
    log: &MessageLog,
) -> Result<ash::Instance> {
    let app_name = c"gridray";
    let app = vk::ApplicationInfo::default()
        .application_name(app_name)
        .application_version(1)
        .engine_name(app_name)
        .api_version(vk::API_VERSION_1_3);
    let mut layers = Vec::new();
    let mut exts = Vec::new();
    if validate {
        // SAFETY: a plain query of the loader.
        let available = unsafe { entry.enumerate_instance_layer_properties() }?;
        let present = available.iter().any(|l| {
            l.layer_name_as_c_str()
                .map(|n| n == VALIDATION_LAYER)
                .unwrap_or(false)
        });
        if !present {
            bail!("validation requested but VK_LAYER_KHRONOS_validation is not installed (apt-get install vulkan-validationlayers)");
        }
        if !has_instance_ext(entry, ash::ext::debug_utils::NAME)? {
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
    // SAFETY: every pointer in `info` refers to locals that outlive the call.
    unsafe { entry.create_instance(&info, None) }.context("vkCreateInstance failed")
}

/// The instance's messenger, destroyed with [`Messenger::destroy`] before the instance.
pub(crate) struct Messenger {
    pub(crate) utils: ash::ext::debug_utils::Instance,
    raw: vk::DebugUtilsMessengerEXT,
}

impl Messenger {
    pub(crate) fn new(
        entry: &ash::Entry,
        instance: &ash::Instance,
        log: &MessageLog,
    ) -> Result<Self> {
        let utils = ash::ext::debug_utils::Instance::new(entry, instance);
        // SAFETY: `log` is boxed by the caller and outlives the messenger (both live in `Shared`).
        let raw = unsafe { utils.create_debug_utils_messenger(&messenger_create_info(log), None) }
            .context("creating the debug messenger")?;
        Ok(Messenger { utils, raw })
    }

    /// # Safety
    /// Call once, before the instance is destroyed.
    pub(crate) unsafe fn destroy(&self) {
        // SAFETY: the caller guarantees the instance is alive and this is the only destroy.
        unsafe { self.utils.destroy_debug_utils_messenger(self.raw, None) };
    }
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
