//! The SEPF collision-avoidance assist: super-ellipsoidal potential functions around the
//! vehicle turn the sensor's obstacle points into avoidance vectors that are subtracted from the
//! operator's command (thesis chapter 3, as corrected in `spec/sepf.md`).
//!
//! Pure computation on nalgebra types: no I/O, no threads. Call [`Assist::step`] once per
//! control cycle with the command, the vehicle's velocity and the latest points; it returns
//! the reference command and everything a display needs to show why.
//!
//! - [`SuperEllipsoid`]: one half-shell and its radius (3.1.6).
//! - [`SepfShape`]: the four halves of one SEPF and the sizing rules of section 3.1.
//! - `sepf`, `repulsion`: where a point lies between the shells and the vector it yields,
//!   static (3.1.8) and moving (3.2.16).
//! - `combine`: the per-axis max+min rule of 3.3.2 and its alternatives.
//! - `moving`: per-object SEPFs for approaching moving obstacles (3.2).
//! - `guard`: our forbidden-region guard on the reference.
//! - `prefilter`, `exact`: the four-wide evaluation of the static SEPFs.
//! - [`scalar`]: a plain scalar implementation, the benchmark's main baseline; [`naive`]: the
//!   formulas transcribed literally, its second.
//! - [`octree`]: the occupancy map, OctoMap's model and keys.
//! - [`HazardMemory`]: what the sensor saw near the vehicle, in world-frame voxels, one point
//!   each for the assist; [`Region`]: where a step looks, so the memory hands out only that;
//!   [`step_on_memory`]: one step on the memory, exact under the culling.

mod assist;
pub mod avoidance;
pub mod brake;
pub mod cbf;
mod combine;
mod config;
mod error;
mod exact;
mod frame;
pub mod guard;
mod input;
mod memory;
mod moving;
pub mod naive;
pub mod octree;
mod output;
mod prefilter;
pub mod px4cp;
pub mod qp;
mod region;
pub mod repulsion;
pub mod scalar;
pub mod sepf;
mod shape;
pub mod slab;
mod superellipsoid;

pub use crate::assist::Assist;
pub use crate::avoidance::{build as build_avoidance, Avoidance};
pub use crate::combine::Combiner;
pub use crate::config::{AssistConfig, AssistMode, Combine, Directions};
pub use crate::error::AssistError;
pub use crate::frame::SepfFrame;
pub use crate::input::{AssistInput, Command, ObstaclePoint, ScanView, VerticalRanges};
pub use crate::memory::{step_on_memory, HazardMemory, MemorySettings, MemoryStats, PointMotion, ScanDigest};
pub use crate::output::{AssistOutput, MovingAvoidance, ObjectKey, Shell, ShellRole};
pub use crate::region::Region;
pub use crate::shape::{inner_front_length_m, stopping_distance_m, SepfShape};
pub use crate::superellipsoid::{Prepared, SuperEllipsoid};
