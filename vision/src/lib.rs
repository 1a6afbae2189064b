//! ROVIS image science: pure, synchronous, deterministic functions over images and geometry.
//!
//! Nothing here knows about async runtimes, protobuf, files or sockets: functions take OpenCV
//! `Mat`s and plain parameters and return plain Rust types, so every algorithm can be tested and
//! benchmarked on its own and called from any thread of the service's CPU pool.

pub mod container;
pub mod corners;
pub mod encoding;
pub mod error;
pub mod inspect;
pub mod overlay;
pub mod pan_tilt;
pub mod plot;
pub mod segment;
pub mod stereo;
mod subpixel;

pub use error::VisionError;

/// Loading OpenCV's sample images (tests/data/opencv-samples, copied from OpenCV) in unit tests.
#[cfg(test)]
pub(crate) mod test_images {
    use opencv::core::Mat;
    use opencv::prelude::*;

    /// The sample `name` read with imread `flags`; panics (failing the test) when it is missing.
    pub(crate) fn opencv_sample(name: &str, flags: i32) -> Mat {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/data/opencv-samples")
            .join(name);
        let image = opencv::imgcodecs::imread(&*path.to_string_lossy(), flags)
            .unwrap_or_else(|error| panic!("{}: {error}", path.display()));
        assert!(!image.empty(), "{} is missing", path.display());
        image
    }
}
