//! The camera drivers: a synthetic stereo camera over the FRIEND scene, the workcell's 14 MP
//! headlamp camera, recordings replayed from files, and real devices through OpenCV.

pub mod files;
pub mod opencv_capture;
pub mod synthetic;
pub mod workcell;
