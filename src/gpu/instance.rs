//! The Vulkan instance: loader, optional validation layer, and a debug
//! messenger that counts what the layer reports.
//!
//! Validation is a test assertion in this project, so the messenger does not
//! only print: every warning and error goes into a [`ValidationLog`] that
//! the bake checks at the end and tests assert to be empty. With validation
//! on, synchronization validation is enabled too, since the bake's
//! correctness rests on its barriers.

use std::ffi::{c_void, CStr, CString};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use ash::vk;

use crate::error::{vulkan_error, BakeError, Result};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Messages the validation layer reported (warnings and errors).
#[derive(Debug, Default)]
pub struct ValidationLog {
    count: AtomicU64,
    messages: Mutex<Vec<String>>,
}

impl ValidationLog {
    /// How many warnings and errors were reported so far.
    pub fn count(&self) -> u64 {
        self.count.load(Ordering::SeqCst)
    }

    /// The reported messages, oldest first (the first 100 are kept).
    pub fn messages(&self) -> Vec<String> {
        self.messages.lock().map(|m| m.clone()).unwrap_or_default()
    }

    fn record(&self, message: String) {
        self.count.fetch_add(1, Ordering::SeqCst);
        if let Ok(mut messages) = self.messages.lock() {
            if messages.len() < 100 {
                messages.push(message);
            }
        }
    }
}

unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: the loader passes a valid callback-data pointer for the
    // duration of the call, and `user_data` is the `ValidationLog` that the
    // owning `Instance` keeps alive (in an Arc) until after the messenger is
    // destroyed.
    let (log, message) = unsafe {
        let log = &*(user_data as *const ValidationLog);
        let message = if data.is_null() || (*data).p_message.is_null() {
            String::from("(no message)")
        } else {
            CStr::from_ptr((*data).p_message).to_string_lossy().into_owned()
        };
        (log, message)
    };
    let text = format!("[{severity:?} {types:?}] {message}");
    eprintln!("vulkan: {text}");
    log.record(text);
    vk::FALSE
}

/// A Vulkan instance with its debug messenger.
pub struct Instance {
    debug_messenger: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    pub debug_utils_enabled: bool,
    pub validation_enabled: bool,
    pub raw: ash::Instance,
    pub entry: ash::Entry,
    validation_log: Arc<ValidationLog>,
}

impl Instance {
    /// Creates an instance. With `validate`, the Khronos validation layer
    /// must be installed, and its messages are counted in the log.
    pub fn new(validate: bool) -> Result<Arc<Self>> {
        // SAFETY: loading the Vulkan loader library runs its initialisers;
        // the loader is a well-behaved system library.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| BakeError::Loader(e.to_string()))?;

        // SAFETY: plain queries on a loaded entry.
        let layers = unsafe { entry.enumerate_instance_layer_properties() }
            .map_err(vulkan_error("vkEnumerateInstanceLayerProperties", "instance"))?;
        // SAFETY: as above.
        let extensions = unsafe { entry.enumerate_instance_extension_properties(None) }
            .map_err(vulkan_error("vkEnumerateInstanceExtensionProperties", "instance"))?;
        let has_layer = layers.iter().any(|l| l.layer_name_as_c_str().ok() == Some(VALIDATION_LAYER));
        if validate && !has_layer {
            return Err(BakeError::InvalidSetting {
                setting: "--validate",
                problem: "the Vulkan validation layer VK_LAYER_KHRONOS_validation is not \
                          installed (Debian: apt-get install vulkan-validationlayers)"
                    .into(),
            });
        }
        let debug_utils_enabled =
            extensions.iter().any(|e| e.extension_name_as_c_str().ok() == Some(ash::ext::debug_utils::NAME))
                || validate;

        let app_name = CString::new("bundlebake").unwrap_or_default();
        let app_info = vk::ApplicationInfo::default()
            .application_name(&app_name)
            .application_version(vk::make_api_version(0, 0, 1, 0))
            .engine_name(&app_name)
            .api_version(vk::API_VERSION_1_3);
        let layer_names = if validate { vec![VALIDATION_LAYER.as_ptr()] } else { vec![] };
        let mut extension_names = Vec::new();
        if debug_utils_enabled {
            extension_names.push(ash::ext::debug_utils::NAME.as_ptr());
        }
        if validate {
            extension_names.push(ash::ext::validation_features::NAME.as_ptr());
        }
        let enabled_features = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut validation_features =
            vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_features);
        let mut create_info = vk::InstanceCreateInfo::default()
            .application_info(&app_info)
            .enabled_layer_names(&layer_names)
            .enabled_extension_names(&extension_names);
        if validate {
            create_info = create_info.push_next(&mut validation_features);
        }
        // SAFETY: every pointer in `create_info` refers to locals that
        // outlive the call.
        let raw = unsafe { entry.create_instance(&create_info, None) }
            .map_err(vulkan_error("vkCreateInstance", "instance"))?;

        let mut instance = Instance {
            debug_messenger: None,
            debug_utils_enabled,
            validation_enabled: validate,
            raw,
            entry,
            validation_log: Arc::new(ValidationLog::default()),
        };
        if debug_utils_enabled {
            let loader = ash::ext::debug_utils::Instance::new(&instance.entry, &instance.raw);
            let messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::WARNING | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
                )
                .message_type(
                    vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                        | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                        | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
                )
                .pfn_user_callback(Some(debug_callback))
                .user_data(Arc::as_ptr(&instance.validation_log) as *mut c_void);
            // SAFETY: the user-data pointer stays valid while the messenger
            // lives: the Arc is a field of this Instance, dropped after Drop
            // destroys the messenger.
            let messenger = unsafe { loader.create_debug_utils_messenger(&messenger_info, None) }
                .map_err(vulkan_error("vkCreateDebugUtilsMessengerEXT", "debug messenger"))?;
            instance.debug_messenger = Some((loader, messenger));
        }
        Ok(Arc::new(instance))
    }

    /// What the validation layer (and the driver) reported so far.
    pub fn validation_log(&self) -> &ValidationLog {
        &self.validation_log
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: every child object (devices, and through them all other
        // objects) holds an Arc of this instance, so none is alive here.
        unsafe {
            if let Some((loader, messenger)) = self.debug_messenger.take() {
                loader.destroy_debug_utils_messenger(messenger, None);
            }
            self.raw.destroy_instance(None);
        }
    }
}
