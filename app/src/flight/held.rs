//! The newest scan, held in the world frame between deliveries so every control cycle can
//! give the assist points relative to where the vehicle is now: each return moves to the world
//! with the pose it was captured at, then is carried forward by its known velocity for the
//! scan's age (static points stay put).

use assist::{HazardMemory, ObstaclePoint, PointMotion, ScanView};
use link::{Scan, VehicleState};
use std::sync::Arc;

use nalgebra::Point3;

/// One scan in the world frame, as the views draw it and the view's map takes it.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldScan {
    /// Where the sensor was.
    pub origin_m: Point3<f64>,
    /// The returns.
    pub points: Vec<Point3<f64>>,
}

impl WorldScan {
    /// A scan's returns in the world frame, seen from where it was taken.
    pub fn of(scan: &Scan) -> Self {
        Self {
            origin_m: scan.world_from_body_position_m,
            points: scan.points.iter().map(|p| scan.world_point(p)).collect(),
        }
    }
}

/// The newest scan's points and when it was captured. The world positions are shared
/// ([`HeldScan::world_scan`]), so the views get the same points without a copy per scan.
#[derive(Debug, Clone)]
pub struct HeldScan {
    world: Arc<WorldScan>,
    motion: Vec<PointMotion>,
    capture_time_s: f64,
    heading_rad: f64,
}

impl Default for HeldScan {
    fn default() -> Self {
        Self {
            world: Arc::new(WorldScan { origin_m: Point3::origin(), points: Vec::new() }),
            motion: Vec::new(),
            capture_time_s: 0.0,
            heading_rad: 0.0,
        }
    }
}

impl HeldScan {
    /// Replaces the held points with a new scan's.
    pub fn replace(&mut self, scan: &Scan) {
        // A view may still hold the last scan's points; a fresh buffer then, never a copy.
        self.world = Arc::new(WorldScan::of(scan));
        self.motion.clear();
        self.motion.extend(
            scan.points.iter().map(|p| PointMotion { velocity_mps: p.velocity_world_mps, object_id: p.object_id }),
        );
        self.capture_time_s = scan.capture_time_s;
        self.heading_rad = scan.world_from_body_rotation.euler_angles().2;
    }

    /// Where the held scan looked and its age for the vehicle in `state`.
    pub fn view(&self, state: &VehicleState) -> ScanView {
        ScanView { heading_rad: self.heading_rad, age_s: (state.time_s - self.capture_time_s).max(0.0) }
    }

    /// The held points as they were captured, in the world, seen from the sensor.
    pub fn world_scan(&self) -> Arc<WorldScan> {
        Arc::clone(&self.world)
    }

    /// Hands the held scan to the hazard memory to begin taking it: its returns in the world,
    /// their motion, and where and when it was taken.
    pub fn remember(&self, memory: &mut HazardMemory) {
        memory.begin(self.capture_time_s, &self.world.origin_m, &self.world.points, &self.motion);
    }

    /// The points relative to the vehicle in `state`, carried forward to its time, into `out`
    /// (cleared first).
    pub fn offsets_into(&self, state: &VehicleState, out: &mut Vec<ObstaclePoint>) {
        let age_s = state.time_s - self.capture_time_s;
        out.clear();
        out.extend(self.world.points.iter().zip(&self.motion).map(|(p, m)| ObstaclePoint {
            offset_m: (p + m.velocity_mps * age_s) - state.position_m,
            velocity_mps: Some(m.velocity_mps),
            object_id: m.object_id,
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::ScanPoint;
    use nalgebra::UnitQuaternion;
    use nalgebra::Vector3;

    #[test]
    fn points_go_to_the_world_and_moving_ones_are_carried_forward() {
        let scan = Scan {
            capture_time_s: 1.0,
            world_from_body_position_m: Point3::new(1.0, 0.0, 1.0),
            world_from_body_rotation: UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            points: vec![
                ScanPoint {
                    position_body_m: Vector3::new(2.0, 0.0, 0.0),
                    velocity_world_mps: Vector3::zeros(),
                    object_id: Some(0),
                },
                ScanPoint {
                    position_body_m: Vector3::new(2.0, 0.0, 0.0),
                    velocity_world_mps: Vector3::new(1.0, 0.0, 0.0),
                    object_id: Some(1),
                },
            ],
        };
        let mut held = HeldScan::default();
        held.replace(&scan);
        assert!((held.world_scan().points[0] - Point3::new(1.0, 2.0, 1.0)).norm() < 1e-12);
        let state = VehicleState {
            time_s: 1.5,
            position_m: Point3::new(1.0, 1.0, 1.0),
            attitude: UnitQuaternion::identity(),
            velocity_mps: Vector3::zeros(),
        };
        let mut out = Vec::new();
        held.offsets_into(&state, &mut out);
        assert!((out[0].offset_m - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
        assert!((out[1].offset_m - Vector3::new(0.5, 1.0, 0.0)).norm() < 1e-12, "{}", out[1].offset_m);
    }
}
