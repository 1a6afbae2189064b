//! Finding the GenICam devices the host sees, on every interface Aravis has (GigE Vision,
//! USB3 Vision).

use std::sync::Mutex;

use crate::error::string;
use crate::ffi;

/// Aravis keeps its device list in process-wide state, rebuilt by each discovery and read by
/// each open: one caller at a time.
pub(crate) static SYSTEM: Mutex<()> = Mutex::new(());

/// One device as discovery reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceInfo {
    /// Aravis's id for the device ("Aravis-GV01"): what [`crate::Camera::open`] takes.
    pub id: String,
    pub vendor: String,
    pub model: String,
    pub serial: String,
    /// The device's IP address for GigE Vision; empty on USB.
    pub address: String,
    /// The MAC address (GigE Vision) or bus path (USB3 Vision).
    pub physical_id: String,
    /// "GigEVision" or "USB3Vision".
    pub protocol: String,
}

impl DeviceInfo {
    /// Whether `name` names this device, as a config or a caller may: its Aravis id, serial
    /// number, address or physical id.
    pub fn is_named(&self, name: &str) -> bool {
        [&self.id, &self.serial, &self.address, &self.physical_id]
            .iter()
            .any(|field| !field.is_empty() && field.as_str() == name)
    }
}

/// Sends discovery on every interface and lists what answered. Blocks for Aravis's discovery
/// timeout (about a second on GigE Vision).
pub fn discover() -> Vec<DeviceInfo> {
    let _system = SYSTEM
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    // SAFETY: the system list is only touched under SYSTEM; each getter answers a string Aravis
    // keeps until the next update, copied before the lock is released.
    unsafe {
        ffi::arv_update_device_list();
        (0..ffi::arv_get_n_devices())
            .map(|index| {
                let field = |getter: unsafe extern "C" fn(u32) -> *const std::ffi::c_char| {
                    string(getter(index)).unwrap_or_default()
                };
                DeviceInfo {
                    id: field(ffi::arv_get_device_id),
                    vendor: field(ffi::arv_get_device_vendor),
                    model: field(ffi::arv_get_device_model),
                    serial: field(ffi::arv_get_device_serial_nbr),
                    address: field(ffi::arv_get_device_address),
                    physical_id: field(ffi::arv_get_device_physical_id),
                    protocol: field(ffi::arv_get_device_protocol),
                }
            })
            .collect()
    }
}
