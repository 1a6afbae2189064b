//! GenICam cameras through Aravis 0.8 (Debian's `libaravis-0.8`), as a small safe API: find the
//! devices on the host's networks and buses, open one, read and set its features with the
//! ranges its XML declares, and take frames from its stream.
//!
//! Everything here is synchronous and single-threaded per camera: Aravis objects are not
//! thread-safe, so a [`Camera`] and its [`Stream`] are moved to one thread (rovisd's camera
//! actor) and used only there. Aravis receives GigE Vision packets on a thread of its own; no
//! GLib main loop is needed, since buffers are popped with a timeout rather than signalled.

mod camera;
mod discovery;
mod error;
mod feature;
mod ffi;
mod pixel;
mod stream;

pub use camera::Camera;
pub use discovery::{DeviceInfo, discover};
pub use error::{Error, FeatureError};
pub use feature::{Access, Feature, FeatureKind, FeatureValue, Range};
pub use pixel::{BayerCell, Packing, PixelFormat};
pub use stream::{Buffer, BufferStatus, Stream, StreamStatistics, StreamTuning};
