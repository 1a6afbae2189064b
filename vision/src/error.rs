//! The vision crate's error type.

/// Everything a vision function can refuse or fail at. Variants are precise so that the service
/// can map each to the right status code without parsing messages.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// A parameter is outside the range the algorithm accepts.
    #[error("{name} = {value} is out of range: {allowed}")]
    ParameterOutOfRange {
        name: &'static str,
        value: f64,
        allowed: String,
    },
    /// A region of interest that is empty or reaches outside the image.
    #[error(
        "roi {x},{y} {width}x{height} is not inside the {image_width}x{image_height} image (and must not be empty)"
    )]
    RoiOutOfBounds {
        x: i32,
        y: i32,
        width: i32,
        height: i32,
        image_width: i32,
        image_height: i32,
    },
    /// A clicked point that is not on the image.
    #[error("the click ({u}, {v}) is outside the {image_width}x{image_height} image")]
    ClickOutside {
        u: f64,
        v: f64,
        image_width: i32,
        image_height: i32,
    },
    /// An image does not have the layout a function needs.
    #[error("unsupported image: {reason}")]
    UnsupportedImage { reason: String },
    /// A template that does not fit in the image it is searched in.
    #[error(
        "the {template_width}x{template_height} template does not fit in the {image_width}x{image_height} image (and must not be empty)"
    )]
    TemplateTooLarge {
        template_width: i32,
        template_height: i32,
        image_width: i32,
        image_height: i32,
    },
    /// A template's search neighbourhood that does not hold the template inside the image.
    #[error(
        "the search region {x},{y} {width}x{height} does not hold the template inside the {image_width}x{image_height} image; check the expected place"
    )]
    SearchOutsideImage {
        x: i32,
        y: i32,
        width: i32,
        height: i32,
        image_width: i32,
        image_height: i32,
    },
    /// A container's model image has too little texture to be recognised.
    #[error(
        "the model image has {found} SIFT features, at least {minimum} are needed: use a larger or more textured image"
    )]
    TooFewModelFeatures { found: usize, minimum: usize },
    /// One sample of a calibration is unusable (counted from 0, as the request lists them).
    #[error("sample {index}: {reason}")]
    InvalidSample { index: usize, reason: String },
    /// A calibration's samples cannot determine the answer (too few, too alike).
    #[error("the samples cannot determine a calibration: {reason}")]
    DegenerateSamples { reason: String },
    /// The caller stopped waiting (see [`crate::cancel::Cancel`]); nothing was computed.
    #[error("cancelled: the caller no longer waits for the answer")]
    Cancelled,
    /// OpenCV raised an exception (a bug or resource exhaustion, not bad input).
    #[error("opencv: {0}")]
    OpenCv(#[from] opencv::Error),
}

impl VisionError {
    /// A parameter outside its range (the simulator's and the vision crate's checks alike).
    pub fn out_of_range(name: &'static str, value: f64, allowed: impl Into<String>) -> Self {
        Self::ParameterOutOfRange {
            name,
            value,
            allowed: allowed.into(),
        }
    }
}
