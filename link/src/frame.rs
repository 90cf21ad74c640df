//! What every link delivers: the vehicle's state each control cycle and its range scans.

use nalgebra::{Point3, UnitQuaternion, Vector3};

/// One sensor return.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanPoint {
    /// The point in the body frame at capture time.
    pub position_body_m: Vector3<f64>,
    /// Velocity of the surface hit, world frame (zero for static surfaces).
    pub velocity_world_mps: Vector3<f64>,
    /// The obstacle's index in the scene, `None` for the ground.
    pub object_id: Option<u32>,
}

/// One range scan.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// When it was captured (vehicle clock).
    pub capture_time_s: f64,
    /// Vehicle position at capture, world frame.
    pub world_from_body_position_m: Point3<f64>,
    /// Vehicle attitude at capture, `world_from_body`.
    pub world_from_body_rotation: UnitQuaternion<f64>,
    /// The returns.
    pub points: Vec<ScanPoint>,
}

impl Scan {
    /// Where a return lies in the world.
    pub fn world_point(&self, point: &ScanPoint) -> Point3<f64> {
        self.world_from_body_position_m + self.world_from_body_rotation * point.position_body_m
    }

    /// This scan with `other`'s returns added, moved into this scan's body frame through the
    /// world (two sensors of one vehicle, delivered apart, as one held scan).
    pub fn with_points_of(mut self, other: &Scan) -> Scan {
        let body_from_world = self.world_from_body_rotation.inverse();
        let origin = self.world_from_body_position_m;
        self.points.extend(
            other
                .points
                .iter()
                .map(|p| ScanPoint { position_body_m: body_from_world * (other.world_point(p) - origin), ..*p }),
        );
        self
    }
}

/// The vehicle's state at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Vehicle clock.
    pub time_s: f64,
    /// Position, world frame.
    pub position_m: Point3<f64>,
    /// `world_from_body`.
    pub attitude: UnitQuaternion<f64>,
    /// Velocity, world frame.
    pub velocity_mps: Vector3<f64>,
}

impl VehicleState {
    /// `world_from_body`: the body frame's pose in the world.
    pub fn world_from_body(&self) -> nalgebra::Isometry3<f64> {
        nalgebra::Isometry3::from_parts(nalgebra::Translation3::from(self.position_m.coords), self.attitude)
    }

    /// Heading, radians about world z.
    pub fn yaw_rad(&self) -> f64 {
        self.attitude.euler_angles().2
    }
}

/// What a link is told to do for the next control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VehicleCommand {
    /// Track a world-frame velocity (the simulation case).
    Velocity {
        /// `V_ref`, world frame.
        velocity_mps: Vector3<f64>,
        /// Yaw rate.
        yaw_rate_rps: f64,
    },
    /// Motors off: no thrust, level attitude. What a landed vehicle idles with. A drone that
    /// lands by itself (the AR.Drone) is told to land.
    MotorsOff,
    /// The emergency stop: the motors cut at once, wherever the vehicle is (it falls).
    Emergency,
    /// Hold an attitude and climb rate (what the AR.Drone takes).
    Attitude {
        /// Roll about the body x axis (radians); positive lowers the right side and accelerates
        /// to the right.
        roll_rad: f64,
        /// Pitch about the body y axis (radians); positive lowers the nose and accelerates forward.
        pitch_rad: f64,
        /// Yaw rate.
        yaw_rate_rps: f64,
        /// Climb rate.
        climb_rate_mps: f64,
    },
}

/// Where a real vehicle stands when its link starts, in the world frame (a scene's start).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Origin {
    /// Start position; `z` is the height of the vehicle's centre resting on the ground.
    pub position_m: Point3<f64>,
    /// Start heading, counter-clockwise.
    pub yaw_rad: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn another_scans_points_keep_their_world_place_in_this_scans_frame() {
        let point = |x: f64, y: f64| ScanPoint {
            position_body_m: Vector3::new(x, y, 0.0),
            velocity_world_mps: Vector3::zeros(),
            object_id: None,
        };
        let turned = Scan {
            capture_time_s: 1.0,
            world_from_body_position_m: Point3::new(1.0, 2.0, 1.0),
            world_from_body_rotation: UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            points: vec![point(1.0, 0.0)],
        };
        let level = Scan {
            capture_time_s: 0.9,
            world_from_body_position_m: Point3::new(0.0, 0.0, 1.0),
            world_from_body_rotation: UnitQuaternion::identity(),
            points: vec![point(3.0, 0.5), point(0.0, -1.0)],
        };
        let before: Vec<Point3<f64>> = turned
            .points
            .iter()
            .map(|p| turned.world_point(p))
            .chain(level.points.iter().map(|p| level.world_point(p)))
            .collect();
        let merged = turned.clone().with_points_of(&level);
        assert_eq!(merged.points.len(), 3);
        assert_eq!(
            (merged.capture_time_s, merged.world_from_body_position_m),
            (1.0, turned.world_from_body_position_m)
        );
        for (p, want) in merged.points.iter().zip(&before) {
            assert!((merged.world_point(p) - want).norm() < 1e-12, "{} vs {want}", merged.world_point(p));
        }
    }
}
