//! The pieces of the `rovis` command: argument parsing, files, printing.

pub mod calibrate;
pub mod files;
pub mod parse;
pub mod print;
pub mod vision;
