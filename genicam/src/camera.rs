//! One open GenICam camera: its features and its stream.

use std::ffi::CString;

use crate::discovery::{SYSTEM, discover};
use crate::error::{Error, FeatureError, checked, string};
use crate::feature::{Feature, FeatureKind, FeatureValue, Node};
use crate::ffi::{self, ArvCamera, ArvDevice};
use crate::stream::{Stream, StreamTuning};

/// An open camera. Used on one thread at a time (it is `Send`, not `Sync`).
pub struct Camera {
    raw: *mut ArvCamera,
    device: *mut ArvDevice,
    /// Whether it is a GigE Vision device (its stream takes [`StreamTuning`]).
    gige: bool,
}

// SAFETY: Aravis's camera and device objects may be used from any one thread at a time;
// `Camera` is not `Sync`, so it is only ever moved, never shared.
unsafe impl Send for Camera {}

impl Camera {
    /// Opens the device `name` names: its Aravis id, an IP address, or (found by discovery) its
    /// serial number or MAC address.
    pub fn open(name: &str) -> Result<Camera, Error> {
        match Self::open_exact(name) {
            Ok(camera) => Ok(camera),
            Err(first) => {
                let found = discover().into_iter().find(|device| device.is_named(name));
                match found {
                    Some(device) if device.id != name => Self::open_exact(&device.id),
                    _ => Err(first),
                }
            }
        }
    }

    fn open_exact(name: &str) -> Result<Camera, Error> {
        let c_name = CString::new(name)
            .map_err(|_| Error::Device(format!("'{name}': a device name has no NUL byte")))?;
        let _system = SYSTEM
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        // SAFETY: the name outlives the call; a camera answered is ours (one reference).
        let raw = checked(|error| unsafe { ffi::arv_camera_new(c_name.as_ptr(), error) })
            .map_err(|message| Error::Device(format!("cannot open '{name}': {message}")))?;
        if raw.is_null() {
            return Err(Error::Device(format!(
                "cannot open '{name}': no such device"
            )));
        }
        // SAFETY: a live camera; its device is borrowed for the camera's life.
        let (device, gige) = unsafe {
            let device = ffi::arv_camera_get_device(raw);
            // The checks Aravis can make itself, on top of this crate's own (see feature.rs).
            ffi::arv_device_set_range_check_policy(device, ffi::ARV_RANGE_CHECK_POLICY_ENABLE);
            ffi::arv_device_set_access_check_policy(device, ffi::ARV_ACCESS_CHECK_POLICY_ENABLE);
            (device, ffi::arv_camera_is_gv_device(raw) != 0)
        };
        Ok(Camera { raw, device, gige })
    }

    pub fn is_gige(&self) -> bool {
        self.gige
    }

    fn node(&self, name: &str) -> Result<Node, Error> {
        let unknown = || FeatureError::Unknown { name: name.into() };
        let c_name = CString::new(name).map_err(|_| unknown())?;
        // SAFETY: a live device; the node belongs to its tree for the camera's life.
        let raw = unsafe { ffi::arv_device_get_feature(self.device, c_name.as_ptr()) };
        if raw.is_null() {
            return Err(unknown().into());
        }
        Ok(Node {
            raw,
            name: name.into(),
        })
    }

    /// The feature `name` as the device declares it, with its present value.
    pub fn feature(&self, name: &str) -> Result<Feature, Error> {
        self.node(name)?.describe()
    }

    /// Every feature under the XML's Root category, in its order (categories left out).
    pub fn feature_names(&self) -> Vec<String> {
        let mut names = Vec::new();
        // SAFETY: a live device; its tree's category lists are read, not kept.
        unsafe {
            let genicam = ffi::arv_device_get_genicam(self.device);
            self.walk(genicam, "Root", 0, &mut names);
        }
        names
    }

    /// # Safety
    /// `genicam` is the live tree of this camera's device.
    unsafe fn walk(
        &self,
        genicam: *mut ffi::ArvGc,
        category: &str,
        depth: u8,
        into: &mut Vec<String>,
    ) {
        // A malformed XML could make categories contain each other.
        if depth > 16 {
            return;
        }
        let Ok(c_name) = CString::new(category) else {
            return;
        };
        // SAFETY: the caller's contract; the list's strings are the tree's, copied.
        unsafe {
            let node = ffi::arv_gc_get_node(genicam, c_name.as_ptr());
            if node.is_null() {
                return;
            }
            let mut item = ffi::arv_gc_category_get_features(node);
            while !item.is_null() {
                if let Some(name) = string((*item).data.cast()) {
                    match self.node(&name).map(|node| node.kind()) {
                        Ok(FeatureKind::Category) => self.walk(genicam, &name, depth + 1, into),
                        Ok(_) if !into.contains(&name) => into.push(name),
                        _ => {}
                    }
                }
                item = (*item).next;
            }
        }
    }

    /// Checks `value` against the feature's declaration and writes it; nothing is written when
    /// it does not fit. Answers the feature as it reads afterwards.
    pub fn set(&self, name: &str, value: &FeatureValue) -> Result<Feature, Error> {
        let node = self.node(name)?;
        node.set(value)?;
        node.describe()
    }

    /// Executes a command feature (TriggerSoftware).
    pub fn execute(&self, name: &str) -> Result<(), Error> {
        self.node(name)?.execute()
    }

    /// The bytes one frame needs at the present settings.
    pub fn payload(&self) -> Result<usize, Error> {
        // SAFETY: a live camera.
        checked(|error| unsafe { ffi::arv_camera_get_payload(self.raw, error) })
            .map(|bytes| bytes as usize)
            .map_err(|message| Error::Device(format!("cannot read the payload size: {message}")))
    }

    /// Creates the camera's stream with `buffers` buffers of the present payload, tuned for
    /// packet loss when the camera is on GigE Vision. Acquisition is not started.
    pub fn stream(&self, buffers: usize, tuning: &StreamTuning) -> Result<Stream, Error> {
        if self.gige {
            // The largest packet the path carries: jumbo frames where the network has them.
            // SAFETY: a live GV camera.
            let _ =
                checked(|error| unsafe { ffi::arv_camera_gv_auto_packet_size(self.raw, error) });
        }
        let payload = self.payload()?;
        // SAFETY: no callback; a stream answered is ours (one reference).
        let raw = checked(|error| unsafe {
            ffi::arv_camera_create_stream(self.raw, std::ptr::null(), std::ptr::null_mut(), error)
        })
        .map_err(|message| Error::Device(format!("cannot create the stream: {message}")))?;
        if raw.is_null() {
            return Err(Error::Device("cannot create the stream".into()));
        }
        // SAFETY: a new stream, handed over.
        let stream = unsafe { Stream::new(raw, payload, buffers) };
        if self.gige {
            stream.tune(tuning);
        }
        Ok(stream)
    }

    pub fn start_acquisition(&self) -> Result<(), Error> {
        // SAFETY: a live camera.
        checked(|error| unsafe { ffi::arv_camera_start_acquisition(self.raw, error) })
            .map_err(|message| Error::Device(format!("cannot start acquisition: {message}")))
    }

    pub fn stop_acquisition(&self) -> Result<(), Error> {
        // SAFETY: a live camera.
        checked(|error| unsafe { ffi::arv_camera_stop_acquisition(self.raw, error) })
            .map_err(|message| Error::Device(format!("cannot stop acquisition: {message}")))
    }
}

impl Drop for Camera {
    fn drop(&mut self) {
        // SAFETY: the camera's one reference; its device goes with it.
        unsafe { ffi::g_object_unref(self.raw.cast()) };
    }
}
