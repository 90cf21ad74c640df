//! What the assist reads each control cycle.

use nalgebra::Vector3;

/// One obstacle point from the range sensor, relative to the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstaclePoint {
    /// `p_ro`: vehicle centre to the point, in world-aligned axes (z up), metres.
    pub offset_m: Vector3<f64>,
    /// The point's velocity in the world frame, when the source knows it (the simulator and
    /// virtual obstacles do; a real sensor does not).
    pub velocity_mps: Option<Vector3<f64>>,
    /// Which object the point belongs to, when the source knows it. Moving points without an id
    /// are grouped by velocity.
    pub object_id: Option<u32>,
}

impl ObstaclePoint {
    /// A static point with no object id.
    pub fn fixed(offset_m: Vector3<f64>) -> Self {
        Self { offset_m, velocity_mps: None, object_id: None }
    }
}

/// The operator's command, in one of the two modes of section 3.3.1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// `V_in`: desired velocity in world axes, m/s (the simulation case, 3.3.1, 3.3.3).
    Velocity(Vector3<f64>),
    /// `A_in`: attitude command in world-aligned axes as fractions of the maximum tilt, with the
    /// vertical part a fraction of the maximum climb rate (the AR.Drone case, 3.3.2, 3.3.4).
    Angle(Vector3<f64>),
}

impl Command {
    /// The command vector, whatever its units.
    pub fn vector(&self) -> Vector3<f64> {
        match self {
            Self::Velocity(v) | Self::Angle(v) => *v,
        }
    }

    /// Command units per m/s of vehicle or closing speed: 1 for velocity mode.
    pub(crate) fn units_per_mps(&self, angle_per_mps: f64) -> f64 {
        match self {
            Self::Velocity(_) => 1.0,
            Self::Angle(_) => angle_per_mps,
        }
    }
}

/// Where the latest scan looked and how old it is: what a baseline that tracks its sensor's
/// field of view and data age reads (`px4-cp`). The SEPF does not read it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ScanView {
    /// The vehicle's heading when the scan was captured, radians about world z (the field of
    /// view is centred on it).
    pub heading_rad: f64,
    /// Time from the scan's capture to this cycle, seconds.
    pub age_s: f64,
}

/// Everything one [`crate::Assist::step`] reads.
#[derive(Debug, Clone, Copy)]
pub struct AssistInput<'a> {
    /// The operator's command.
    pub command: Command,
    /// `v_r`: the vehicle's velocity in the world frame.
    pub vehicle_velocity_mps: Vector3<f64>,
    /// The latest sensor points.
    pub points: &'a [ObstaclePoint],
    /// Where the latest scan looked and how old it is.
    pub scan: ScanView,
    /// How far each static point may stand for raw returns around it: the hazard memory's voxel
    /// diagonal, zero for a raw scan. The braking guard allows for the direction it hides.
    pub spread_m: f64,
    /// The distance from the vehicle's centre straight down to the surface below, from a
    /// downward rangefinder (the AR.Drone's ultrasound, a MAVLink `DISTANCE_SENSOR` facing
    /// down, the simulator's); `None` without one or with nothing in its range. The braking
    /// guard keeps the stop distance from that surface as from a floor (`ground_floor`), so a
    /// sensor that does not look down (a horizontal ring, a forward camera) still keeps the
    /// vehicle off the ground.
    pub ground_m: Option<f64>,
}
