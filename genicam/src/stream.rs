//! A camera's stream: a pool of buffers Aravis fills on its own receive thread, popped here
//! with a timeout and given back when dropped.

use std::collections::HashMap;
use std::ffi::{CString, c_void};
use std::time::Duration;

use crate::error::string;
use crate::ffi::{self, ArvBuffer, ArvStream};
use crate::pixel::PixelFormat;

/// How the GigE Vision receiver recovers lost packets. Ignored on USB3 Vision.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamTuning {
    /// Ask the camera to resend missing packets (GVSP resend).
    pub packet_resend: bool,
    /// Wait after a packet is seen missing before asking for it (packets can arrive out of
    /// order on a switched network).
    pub initial_packet_timeout: Duration,
    /// Wait after a resend request before asking again.
    pub packet_timeout: Duration,
    /// How long a frame with missing packets is kept open after its last packet.
    pub frame_retention: Duration,
    /// The receive socket's buffer; a 14 MP frame at line rate needs several MB.
    pub socket_buffer_bytes: Option<u32>,
}

impl Default for StreamTuning {
    fn default() -> Self {
        // Aravis's defaults (0.8.26), but resend on explicitly.
        StreamTuning {
            packet_resend: true,
            initial_packet_timeout: Duration::from_micros(1_000),
            packet_timeout: Duration::from_micros(20_000),
            frame_retention: Duration::from_micros(100_000),
            socket_buffer_bytes: None,
        }
    }
}

/// A popped buffer's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BufferStatus {
    Complete,
    /// Packets were missing when the frame was given up (after resends).
    MissingPackets,
    /// The frame did not complete in time.
    TimedOut,
    /// Another failure (wrong packet id, size mismatch, aborted), with Aravis's status code.
    Failed(i32),
}

/// Counters of the stream since it was created (Aravis's "infos"), for metrics.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StreamStatistics {
    values: HashMap<String, u64>,
}

impl StreamStatistics {
    /// A counter by Aravis's name ("n_resent_packets"); 0 when the stream has none.
    pub fn get(&self, name: &str) -> u64 {
        self.values.get(name).copied().unwrap_or(0)
    }
}

/// A camera's stream of frames. Used on its camera's thread only.
pub struct Stream {
    raw: *mut ArvStream,
}

// SAFETY: Aravis streams may be used from any one thread at a time; `Stream` is not `Sync` and
// is only moved between threads, never shared.
unsafe impl Send for Stream {}

impl Stream {
    /// Wraps a stream Aravis created and gives it `count` buffers of `payload` bytes.
    ///
    /// # Safety
    /// `raw` is a new stream whose reference passes to the returned value.
    pub(crate) unsafe fn new(raw: *mut ArvStream, payload: usize, count: usize) -> Stream {
        for _ in 0..count {
            // SAFETY: the stream takes the new buffer's reference.
            unsafe { ffi::arv_stream_push_buffer(raw, ffi::arv_buffer_new_allocate(payload)) };
        }
        Stream { raw }
    }

    /// Applies the GigE Vision receiver's settings (a no-op property-wise on other streams,
    /// which the caller does not pass here).
    pub(crate) fn tune(&self, tuning: &StreamTuning) {
        let set_uint = |property: &str, value: u32| {
            let property = CString::new(property).expect("a property name");
            // SAFETY: a GV stream has these properties of type guint; the list ends in NULL.
            unsafe {
                ffi::g_object_set(
                    self.raw.cast::<c_void>(),
                    property.as_ptr(),
                    value,
                    std::ptr::null::<c_void>(),
                )
            };
        };
        let micros = |duration: Duration| duration.as_micros().min(u32::MAX as u128) as u32;
        let resend = CString::new("packet-resend").expect("a property name");
        // SAFETY: "packet-resend" is an enum property (passed as int); the list ends in NULL.
        unsafe {
            ffi::g_object_set(
                self.raw.cast::<c_void>(),
                resend.as_ptr(),
                if tuning.packet_resend {
                    ffi::ARV_GV_STREAM_PACKET_RESEND_ALWAYS
                } else {
                    0
                },
                std::ptr::null::<c_void>(),
            )
        };
        set_uint(
            "initial-packet-timeout",
            micros(tuning.initial_packet_timeout),
        );
        set_uint("packet-timeout", micros(tuning.packet_timeout));
        set_uint("frame-retention", micros(tuning.frame_retention));
        if let Some(bytes) = tuning.socket_buffer_bytes {
            let mode = CString::new("socket-buffer").expect("a property name");
            let size = CString::new("socket-buffer-size").expect("a property name");
            // SAFETY: an enum then an int property; the list ends in NULL.
            unsafe {
                ffi::g_object_set(
                    self.raw.cast::<c_void>(),
                    mode.as_ptr(),
                    ffi::ARV_GV_STREAM_SOCKET_BUFFER_FIXED,
                    size.as_ptr(),
                    bytes.min(i32::MAX as u32) as i32,
                    std::ptr::null::<c_void>(),
                )
            };
        }
    }

    /// The next filled buffer, or None when none came within `timeout`.
    pub fn pop(&self, timeout: Duration) -> Option<Buffer<'_>> {
        let micros = timeout.as_micros().min(u64::MAX as u128) as u64;
        // SAFETY: a live stream (its queues are Aravis's thread-safe async queues); a popped
        // buffer is ours until pushed back.
        let raw = unsafe { ffi::arv_stream_timeout_pop_buffer(self.raw, micros) };
        // `then`, not `then_some`: a Buffer made of a null pointer would be pushed back on drop.
        (!raw.is_null()).then(|| Buffer { stream: self, raw })
    }

    /// A buffer already filled, without waiting.
    pub fn try_pop(&self) -> Option<Buffer<'_>> {
        // SAFETY: as in `pop`.
        let raw = unsafe { ffi::arv_stream_try_pop_buffer(self.raw) };
        // `then`, not `then_some`: a Buffer made of a null pointer would be pushed back on drop.
        (!raw.is_null()).then(|| Buffer { stream: self, raw })
    }

    pub fn statistics(&self) -> StreamStatistics {
        // SAFETY: a live stream; info names are the stream's static strings, copied.
        let values = unsafe {
            (0..ffi::arv_stream_get_n_infos(self.raw))
                .filter_map(|id| string(ffi::arv_stream_get_info_name(self.raw, id)))
                .filter(|name| name.starts_with("n_"))
                .map(|name| {
                    let c_name = CString::new(name.as_str()).expect("an info name");
                    let value = ffi::arv_stream_get_info_uint64_by_name(self.raw, c_name.as_ptr());
                    (name, value)
                })
                .collect()
        };
        StreamStatistics { values }
    }
}

impl Drop for Stream {
    fn drop(&mut self) {
        // SAFETY: the stream's last reference; its receive thread stops and its buffers go.
        unsafe { ffi::g_object_unref(self.raw.cast()) };
    }
}

/// A filled buffer, pushed back to its stream when dropped.
pub struct Buffer<'a> {
    stream: &'a Stream,
    raw: *mut ArvBuffer,
}

impl Buffer<'_> {
    pub fn status(&self) -> BufferStatus {
        // SAFETY: a popped buffer.
        match unsafe { ffi::arv_buffer_get_status(self.raw) } {
            ffi::ARV_BUFFER_STATUS_SUCCESS => BufferStatus::Complete,
            ffi::ARV_BUFFER_STATUS_MISSING_PACKETS => BufferStatus::MissingPackets,
            ffi::ARV_BUFFER_STATUS_TIMEOUT => BufferStatus::TimedOut,
            other => BufferStatus::Failed(other),
        }
    }

    /// The image's bytes as received: no copy.
    pub fn data(&self) -> &[u8] {
        let mut size = 0usize;
        // SAFETY: a popped buffer's image data stays valid until it is pushed back, which
        // needs `self`, which this borrow holds.
        unsafe {
            let data = ffi::arv_buffer_get_image_data(self.raw, &mut size);
            if data.is_null() {
                &[]
            } else {
                std::slice::from_raw_parts(data.cast::<u8>(), size)
            }
        }
    }

    pub fn width(&self) -> u32 {
        // SAFETY: a popped buffer.
        unsafe { ffi::arv_buffer_get_image_width(self.raw) }.max(0) as u32
    }

    pub fn height(&self) -> u32 {
        // SAFETY: a popped buffer.
        unsafe { ffi::arv_buffer_get_image_height(self.raw) }.max(0) as u32
    }

    /// Where the image's region starts on the sensor.
    pub fn offset(&self) -> (u32, u32) {
        // SAFETY: a popped buffer.
        unsafe {
            (
                ffi::arv_buffer_get_image_x(self.raw).max(0) as u32,
                ffi::arv_buffer_get_image_y(self.raw).max(0) as u32,
            )
        }
    }

    pub fn pixel_format(&self) -> PixelFormat {
        // SAFETY: a popped buffer.
        PixelFormat::from_code(unsafe { ffi::arv_buffer_get_image_pixel_format(self.raw) })
    }

    /// The device's timestamp, in its clock's nanoseconds (not comparable to host time).
    pub fn device_timestamp_ns(&self) -> u64 {
        // SAFETY: a popped buffer.
        unsafe { ffi::arv_buffer_get_timestamp(self.raw) }
    }

    /// When the host received the frame, in nanoseconds since the Unix epoch.
    pub fn system_timestamp_ns(&self) -> u64 {
        // SAFETY: a popped buffer.
        unsafe { ffi::arv_buffer_get_system_timestamp(self.raw) }
    }

    /// The device's frame (block) id.
    pub fn frame_id(&self) -> u64 {
        // SAFETY: a popped buffer.
        unsafe { ffi::arv_buffer_get_frame_id(self.raw) }
    }
}

impl Drop for Buffer<'_> {
    fn drop(&mut self) {
        // SAFETY: the buffer was popped from this stream and goes back to its pool.
        unsafe { ffi::arv_stream_push_buffer(self.stream.raw, self.raw) };
    }
}
