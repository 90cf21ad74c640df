//! MAVLink vehicles (PX4, ArduPilot): the pure protocol pieces the link is built from, each
//! tested on its own, the link itself and our emulator.
//!
//! - [`frame`]: the one place MAVLink's frames (local NED, body FRD) meet ours (world x north,
//!   y west, z up; body x forward, y left, z up), both ways.
//! - [`address`]: connection strings as QGroundControl and MAVSDK users write them
//!   (`udpin:0.0.0.0:14550`, `udpout:HOST:PORT`, `tcpout:HOST:PORT`, `serial:DEVICE:BAUD`).
//! - [`obstacle`]: `OBSTACLE_DISTANCE` (72 bins in cm, body- or north-aligned, `increment_f`,
//!   `angle_offset`; `max + 1` free, `UINT16_MAX` unknown) as sensor points and sectors.
//! - [`mode`]: armed state and flight modes from a HEARTBEAT, PX4's and ArduCopter's.
//! - [`command`]: `COMMAND_LONG` and its `COMMAND_ACK`: resends, timeouts, refusals.
//! - [`sequence`]: packet loss from each sender's sequence numbers, and which sender the link
//!   believes (its own vehicle only).
//! - [`setpoint`]: the setpoint stream PX4 (OFFBOARD) and ArduPilot (GUIDED) need, and when
//!   each vehicle gives up on its own.
//! - [`wire`]: messages built and read through the `mavlink` crate.
//!
//! - [`session`]: the ground station's state for one vehicle (pure); [`client`]: the tokio task
//!   that drives it on a connection; [`MavlinkLink`]: both behind [`crate::Link`];
//!   [`report`]: what the vehicle reports beyond the link's status.
//! - [`autopilot`] and [`emulator`]: our stand-in for a PX4 or ArduPilot vehicle (not SITL).

pub mod address;
pub mod autopilot;
pub mod client;
pub mod command;
pub mod emulator;
pub mod frame;
pub mod mode;
pub mod obstacle;
pub mod report;
pub mod sequence;
pub mod session;
pub mod setpoint;
mod vehicle_link;
pub mod video;
pub mod wire;

pub use client::MavlinkConfig;
pub use vehicle_link::MavlinkLink;
