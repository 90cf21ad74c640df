//! Vehicles for the ground station, behind the [`Link`] abstraction, sharing the [`frame`]
//! types and reporting a [`status::LinkStatus`]: the internal simulator ([`sim`]: a quadrotor
//! with attitude and thrust dynamics, its on-board velocity and attitude controllers, a 3-D
//! range sensor and moving obstacles, all built from a scene file, [`scene`], `spec/scenes.md`)
//! and the Parrot AR.Drone 2.0 ([`ardrone`]: the client over UDP with virtual obstacles from a
//! scene, and the emulator its tests fly against) and log replay ([`replay`]), and PX4/ArduPilot vehicles over MAVLink
//! ([`mavlink`]: the link and our emulator). Their cameras' video, decoded for the screen and
//! the log, is [`video`]'s.

pub mod ardrone;
pub mod background;
pub mod error;
pub mod faults;
pub mod frame;
mod link;
pub mod mavlink;
pub mod replay;
pub mod scene;
pub mod sim;
pub mod status;
pub mod video;

pub use error::LinkError;
pub use frame::{Scan, ScanPoint, VehicleCommand, VehicleState};
pub use link::Link;
pub use scene::Scene;
pub use sim::Simulator;
pub use status::{Failsafe, LinkState, LinkStatus, NotReady, PoseSource, Truth};
