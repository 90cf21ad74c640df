//! Vehicles for the ground station. This crate holds the internal simulator ([`sim`]): a
//! quadrotor with attitude and thrust dynamics, its on-board velocity and attitude
//! controllers, a 3-D range sensor and moving obstacles, all built from a scene file
//! ([`scene`], `spec/scenes.md`), behind the [`Link`] abstraction that the AR.Drone client and
//! log replay will implement too; they share the [`frame`] types.

pub mod ardrone;
pub mod error;
pub mod frame;
mod link;
pub mod scene;
pub mod sim;
pub mod status;

pub use error::LinkError;
pub use frame::{Scan, ScanPoint, VehicleCommand, VehicleState};
pub use link::Link;
pub use scene::Scene;
pub use sim::Simulator;
pub use status::{Failsafe, LinkState, LinkStatus, PoseSource};
