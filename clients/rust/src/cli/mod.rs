//! The pieces of the `rovis` command: argument parsing, files, printing.

pub mod archive;
pub mod audit;
pub mod calibrate;
pub mod cameras;
pub mod containers;
pub mod files;
pub mod golden;
pub mod hand_eye;
pub mod inspection;
pub mod parse;
pub mod print;
pub mod scene;
pub mod tasks;
pub mod templates;
pub mod vision;
