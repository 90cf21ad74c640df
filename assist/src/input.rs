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
    /// What the vehicle's vertical rangefinders read (see [`VerticalRanges`]). The braking
    /// guard keeps the stop distance from each surface they read, as from a floor or a ceiling
    /// (`ground_floor`, `overhead_ceiling`), so a sensor that looks neither down nor up (a
    /// horizontal ring, a forward camera) still keeps the vehicle off the ground and the roof.
    pub ranges: VerticalRanges,
}

/// What the vehicle's vertical rangefinders read: each the distance from the vehicle's centre
/// along the world vertical to the surface there, `None` without that rangefinder or with
/// nothing in its range. An autopilot reports them tilt-corrected; the simulator casts along
/// the vertical.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VerticalRanges {
    /// Straight down: a downward rangefinder (the AR.Drone's ultrasound, a MAVLink
    /// `DISTANCE_SENSOR` facing down, the simulator's).
    pub ground_m: Option<f64>,
    /// Straight up: an upward rangefinder (a MAVLink `DISTANCE_SENSOR` facing up, as ArduPilot's
    /// avoidance reads one under a roof, the simulator's when fitted).
    pub ceiling_m: Option<f64>,
}

impl VerticalRanges {
    /// Only a downward reading.
    pub fn ground(ground_m: Option<f64>) -> Self {
        Self { ground_m, ceiling_m: None }
    }

    /// The readings `config` has the guards keep off (`ground_floor`, `overhead_ceiling`).
    pub fn guarded(&self, config: &crate::AssistConfig) -> Self {
        self.kept(config.ground_floor, config.overhead_ceiling)
    }

    /// The surfaces read, as the guards keep them and the views draw them: for the floor and
    /// then the ceiling, its distance from the vehicle's centre and the unit direction to it
    /// (down, up), `None` for a reading that is not a positive finite distance.
    pub fn surfaces(&self) -> [Option<(f64, Vector3<f64>)>; 2] {
        let surface = |distance_m: Option<f64>, direction: Vector3<f64>| {
            distance_m.filter(|d| d.is_finite() && *d > 0.0).map(|d| (d, direction))
        };
        [surface(self.ground_m, -Vector3::z()), surface(self.ceiling_m, Vector3::z())]
    }

    /// The readings of the rangefinders kept: the downward one with `ground`, the upward one
    /// with `ceiling`.
    pub fn kept(&self, ground: bool, ceiling: bool) -> Self {
        Self { ground_m: self.ground_m.filter(|_| ground), ceiling_m: self.ceiling_m.filter(|_| ceiling) }
    }
}
