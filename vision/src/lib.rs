//! ROVIS image science: pure, synchronous, deterministic functions over images and geometry.
//!
//! Nothing here knows about async runtimes, protobuf, files or sockets: functions take OpenCV
//! `Mat`s and plain parameters and return plain Rust types, so every algorithm can be tested and
//! benchmarked on its own and called from any thread of the service's CPU pool.

pub mod cancel;
pub mod container;
pub mod corners;
pub mod encoding;
pub mod error;
pub mod frames;
pub mod hand_eye;
pub mod inspect;
pub mod least_squares;
pub mod overlay;
pub mod pan_tilt;
pub mod plot;
pub mod scene;
pub mod segment;
pub mod stereo;
mod subpixel;

pub use cancel::Cancel;
pub use error::VisionError;

/// What unit tests share: OpenCV's sample images (tests/data/opencv-samples, copied from
/// OpenCV) and the synthetic Bumblebee's eye.
#[cfg(test)]
pub(crate) mod test_support {
    use opencv::core::Mat;
    use opencv::prelude::*;

    use crate::stereo::camera_model::PinholeIntrinsics;

    /// The synthetic Bumblebee's eye (rovis-sim's default rig): 1024x768, f = 800 px, the
    /// principal point in the middle, no distortion.
    pub(crate) fn bumblebee_eye() -> PinholeIntrinsics {
        PinholeIntrinsics::centred(1024, 768, 800.0)
    }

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
