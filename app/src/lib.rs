//! The `groundstation` application: command-line subcommands over the link and assist crates.
//! [`cli::run`] is the whole program; `main.rs` only sets up logging and the exit status.
//! [`runner`] flies a scene headless and builds the [`report::Report`] of `spec/scenes.md`;
//! [`view`] turns a flight into the renderer's plain data; [`console`] is the pilot's window.

pub mod bench;
pub mod cli;
pub mod console;
pub mod held;
pub mod log;
pub mod map_points;
pub mod report;
pub mod runner;
pub mod view;
