//! The few Aravis 0.8 and GLib calls this crate makes, declared by hand from Debian's headers
//! (`/usr/include/aravis-0.8`). Hand-written rather than generated: about sixty functions, no
//! bindgen step, and no glib-rs whose versions would have to match Debian's GLib.

#![allow(non_camel_case_types)]

use std::ffi::{c_char, c_double, c_int, c_uint, c_void};

pub type gboolean = c_int;
pub type GType = usize;

#[repr(C)]
pub struct GError {
    pub domain: u32,
    pub code: c_int,
    pub message: *mut c_char,
}

#[repr(C)]
pub struct GSList {
    pub data: *mut c_void,
    pub next: *mut GSList,
}

/// Opaque Aravis objects: only ever handled by pointer.
#[repr(C)]
pub struct Opaque {
    _private: [u8; 0],
}
pub type ArvCamera = Opaque;
pub type ArvDevice = Opaque;
pub type ArvStream = Opaque;
pub type ArvBuffer = Opaque;
pub type ArvGc = Opaque;
pub type ArvGcNode = Opaque;

pub const ARV_BUFFER_STATUS_SUCCESS: c_int = 0;
pub const ARV_BUFFER_STATUS_TIMEOUT: c_int = 2;
pub const ARV_BUFFER_STATUS_MISSING_PACKETS: c_int = 3;
pub const ARV_GC_ACCESS_MODE_RO: c_int = 0;
pub const ARV_GC_ACCESS_MODE_WO: c_int = 1;
pub const ARV_RANGE_CHECK_POLICY_ENABLE: c_int = 1;
pub const ARV_ACCESS_CHECK_POLICY_ENABLE: c_int = 1;
pub const ARV_GV_STREAM_PACKET_RESEND_ALWAYS: c_int = 1;
pub const ARV_GV_STREAM_SOCKET_BUFFER_FIXED: c_int = 0;

#[link(name = "glib-2.0")]
unsafe extern "C" {
    pub fn g_error_free(error: *mut GError);
    pub fn g_free(memory: *mut c_void);
}

#[link(name = "gobject-2.0")]
unsafe extern "C" {
    pub fn g_object_unref(object: *mut c_void);
    pub fn g_object_set(object: *mut c_void, first_property: *const c_char, ...);
    pub fn g_type_check_instance_is_a(instance: *mut c_void, type_: GType) -> gboolean;
}

#[link(name = "aravis-0.8")]
unsafe extern "C" {
    // Discovery (arvsystem.h).
    pub fn arv_update_device_list();
    pub fn arv_get_n_devices() -> c_uint;
    pub fn arv_get_device_id(index: c_uint) -> *const c_char;
    pub fn arv_get_device_physical_id(index: c_uint) -> *const c_char;
    pub fn arv_get_device_address(index: c_uint) -> *const c_char;
    pub fn arv_get_device_vendor(index: c_uint) -> *const c_char;
    pub fn arv_get_device_model(index: c_uint) -> *const c_char;
    pub fn arv_get_device_serial_nbr(index: c_uint) -> *const c_char;
    pub fn arv_get_device_protocol(index: c_uint) -> *const c_char;

    // The camera (arvcamera.h).
    pub fn arv_camera_new(name: *const c_char, error: *mut *mut GError) -> *mut ArvCamera;
    pub fn arv_camera_get_device(camera: *mut ArvCamera) -> *mut ArvDevice;
    pub fn arv_camera_create_stream(
        camera: *mut ArvCamera,
        callback: *const c_void,
        user_data: *mut c_void,
        error: *mut *mut GError,
    ) -> *mut ArvStream;
    pub fn arv_camera_get_payload(camera: *mut ArvCamera, error: *mut *mut GError) -> c_uint;
    pub fn arv_camera_start_acquisition(camera: *mut ArvCamera, error: *mut *mut GError);
    pub fn arv_camera_stop_acquisition(camera: *mut ArvCamera, error: *mut *mut GError);
    pub fn arv_camera_is_gv_device(camera: *mut ArvCamera) -> gboolean;
    pub fn arv_camera_gv_auto_packet_size(
        camera: *mut ArvCamera,
        error: *mut *mut GError,
    ) -> c_uint;

    // The device's feature tree (arvdevice.h, arvgc*.h).
    pub fn arv_device_get_feature(device: *mut ArvDevice, feature: *const c_char)
    -> *mut ArvGcNode;
    pub fn arv_device_get_genicam(device: *mut ArvDevice) -> *mut ArvGc;
    pub fn arv_device_set_range_check_policy(device: *mut ArvDevice, policy: c_int);
    pub fn arv_device_set_access_check_policy(device: *mut ArvDevice, policy: c_int);
    pub fn arv_gc_get_node(genicam: *mut ArvGc, name: *const c_char) -> *mut ArvGcNode;
    pub fn arv_gc_category_get_features(category: *mut ArvGcNode) -> *const GSList;
    pub fn arv_gc_feature_node_get_actual_access_mode(node: *mut ArvGcNode) -> c_int;
    pub fn arv_gc_feature_node_is_available(
        node: *mut ArvGcNode,
        error: *mut *mut GError,
    ) -> gboolean;
    pub fn arv_gc_feature_node_is_implemented(
        node: *mut ArvGcNode,
        error: *mut *mut GError,
    ) -> gboolean;
    pub fn arv_gc_feature_node_get_description(node: *mut ArvGcNode) -> *const c_char;
    pub fn arv_gc_feature_node_get_tooltip(node: *mut ArvGcNode) -> *const c_char;
    pub fn arv_gc_feature_node_get_display_name(node: *mut ArvGcNode) -> *const c_char;

    pub fn arv_gc_integer_get_type() -> GType;
    pub fn arv_gc_float_get_type() -> GType;
    pub fn arv_gc_enumeration_get_type() -> GType;
    pub fn arv_gc_boolean_get_type() -> GType;
    pub fn arv_gc_command_get_type() -> GType;
    pub fn arv_gc_string_get_type() -> GType;
    pub fn arv_gc_category_get_type() -> GType;

    pub fn arv_gc_integer_get_value(node: *mut ArvGcNode, error: *mut *mut GError) -> i64;
    pub fn arv_gc_integer_set_value(node: *mut ArvGcNode, value: i64, error: *mut *mut GError);
    pub fn arv_gc_integer_get_min(node: *mut ArvGcNode, error: *mut *mut GError) -> i64;
    pub fn arv_gc_integer_get_max(node: *mut ArvGcNode, error: *mut *mut GError) -> i64;
    pub fn arv_gc_integer_get_inc(node: *mut ArvGcNode, error: *mut *mut GError) -> i64;
    pub fn arv_gc_integer_get_unit(node: *mut ArvGcNode) -> *const c_char;
    pub fn arv_gc_float_get_value(node: *mut ArvGcNode, error: *mut *mut GError) -> c_double;
    pub fn arv_gc_float_set_value(node: *mut ArvGcNode, value: c_double, error: *mut *mut GError);
    pub fn arv_gc_float_get_min(node: *mut ArvGcNode, error: *mut *mut GError) -> c_double;
    pub fn arv_gc_float_get_max(node: *mut ArvGcNode, error: *mut *mut GError) -> c_double;
    pub fn arv_gc_float_get_unit(node: *mut ArvGcNode) -> *const c_char;
    pub fn arv_gc_boolean_get_value(node: *mut ArvGcNode, error: *mut *mut GError) -> gboolean;
    pub fn arv_gc_boolean_set_value(node: *mut ArvGcNode, value: gboolean, error: *mut *mut GError);
    pub fn arv_gc_enumeration_get_string_value(
        node: *mut ArvGcNode,
        error: *mut *mut GError,
    ) -> *const c_char;
    pub fn arv_gc_enumeration_set_string_value(
        node: *mut ArvGcNode,
        value: *const c_char,
        error: *mut *mut GError,
    ) -> gboolean;
    pub fn arv_gc_enumeration_dup_available_string_values(
        node: *mut ArvGcNode,
        n_values: *mut c_uint,
        error: *mut *mut GError,
    ) -> *mut *const c_char;
    pub fn arv_gc_string_get_value(node: *mut ArvGcNode, error: *mut *mut GError) -> *const c_char;
    pub fn arv_gc_string_set_value(
        node: *mut ArvGcNode,
        value: *const c_char,
        error: *mut *mut GError,
    );
    pub fn arv_gc_command_execute(node: *mut ArvGcNode, error: *mut *mut GError);

    // Streams and buffers (arvstream.h, arvbuffer.h).
    pub fn arv_buffer_new_allocate(size: usize) -> *mut ArvBuffer;
    pub fn arv_stream_push_buffer(stream: *mut ArvStream, buffer: *mut ArvBuffer);
    pub fn arv_stream_timeout_pop_buffer(stream: *mut ArvStream, timeout_us: u64)
    -> *mut ArvBuffer;
    pub fn arv_stream_try_pop_buffer(stream: *mut ArvStream) -> *mut ArvBuffer;
    pub fn arv_stream_get_info_uint64_by_name(stream: *mut ArvStream, name: *const c_char) -> u64;
    pub fn arv_stream_get_n_infos(stream: *mut ArvStream) -> c_uint;
    pub fn arv_stream_get_info_name(stream: *mut ArvStream, id: c_uint) -> *const c_char;
    pub fn arv_buffer_get_status(buffer: *mut ArvBuffer) -> c_int;
    pub fn arv_buffer_get_image_data(buffer: *mut ArvBuffer, size: *mut usize) -> *const c_void;
    pub fn arv_buffer_get_image_width(buffer: *mut ArvBuffer) -> c_int;
    pub fn arv_buffer_get_image_height(buffer: *mut ArvBuffer) -> c_int;
    pub fn arv_buffer_get_image_x(buffer: *mut ArvBuffer) -> c_int;
    pub fn arv_buffer_get_image_y(buffer: *mut ArvBuffer) -> c_int;
    pub fn arv_buffer_get_image_pixel_format(buffer: *mut ArvBuffer) -> u32;
    pub fn arv_buffer_get_timestamp(buffer: *mut ArvBuffer) -> u64;
    pub fn arv_buffer_get_system_timestamp(buffer: *mut ArvBuffer) -> u64;
    pub fn arv_buffer_get_frame_id(buffer: *mut ArvBuffer) -> u64;
}
