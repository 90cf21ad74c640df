//! The Parrot AR.Drone 2.0 (`spec/ardrone.md`).
//!
//! - Protocol: AT commands out (`at`), the emulator's parser of them (`parse`), navdata in and
//!   out (`navdata`), and the frame and unit conversions between the drone and us (`frame`).
//! - Client: `session` is its state machine (handshake, configuration, failsafes, dead
//!   reckoning), `commander` turns our commands into REF and PCMD, `pose` is the external pose
//!   input, `client` the network task, and [`ArDroneLink`] the [`crate::Link`] around it.
//! - Emulator: the drone's own behaviour (`drone`), its sockets (`emulator`), the faults it
//!   can inject (`faults`) and its front camera's video (`video`).

pub mod at;
pub mod client;
pub mod commander;
pub mod drone;
mod drone_link;
pub mod emulator;
pub use crate::faults;
pub mod frame;
pub mod navdata;
pub mod parse;
pub mod pose;
pub mod session;
pub mod video;

pub use client::{ClientConfig, Counters};
pub use drone_link::ArDroneLink;
