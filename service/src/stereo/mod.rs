//! The stereo domain: Reconstruct (the objects of a segmentation matched in the right eye and
//! triangulated). Calibrating a stereo camera is a camera call (`cameras::calibration`).

pub mod reconstruct;
