//! The newest scan, held in the world frame between deliveries so every control cycle can
//! give the assist points relative to where the vehicle is now: each return moves to the world
//! with the pose it was captured at, then is carried forward by its known velocity for the
//! scan's age (static points stay put).
//!
//! A [`PreparedScan`] is everything the cycle needs of a new scan that does not depend on the
//! cycle's state (the held scan and the hazard memory's [`ScanDigest`]), so a driver can make it
//! on another thread ([`super::prepare`]) and the control cycle only swaps it in.

use std::time::Instant;

use assist::{MemorySettings, ObstaclePoint, PointMotion, ScanDigest, ScanView};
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
    /// A scan's points held in the world.
    pub fn of(scan: &Scan) -> Self {
        Self {
            world: Arc::new(WorldScan::of(scan)),
            motion: scan
                .points
                .iter()
                .map(|p| PointMotion { velocity_mps: p.velocity_world_mps, object_id: p.object_id })
                .collect(),
            capture_time_s: scan.capture_time_s,
            heading_rad: scan.world_from_body_rotation.euler_angles().2,
        }
    }

    /// Where the held scan looked and its age for the vehicle in `state`.
    pub fn view(&self, state: &VehicleState) -> ScanView {
        ScanView { heading_rad: self.heading_rad, age_s: (state.time_s - self.capture_time_s).max(0.0) }
    }

    /// The held points as they were captured, in the world, seen from the sensor.
    pub fn world_scan(&self) -> Arc<WorldScan> {
        Arc::clone(&self.world)
    }

    /// The hazard memory's digest of the held scan, for a memory with `settings`: its returns in
    /// the world, their motion, and where and when it was taken. Made in `spare`'s buffers when
    /// given (a digest the memory finished with), so a scan allocates nothing.
    pub fn digest(&self, settings: &MemorySettings, spare: Option<ScanDigest>) -> ScanDigest {
        let mut digest = spare.unwrap_or_default();
        digest.remake(settings, self.capture_time_s, &self.world.origin_m, &self.world.points, &self.motion);
        digest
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

/// A new scan made ready for the cycle: held in the world, and digested for the hazard memory
/// when the cycle has one (see the module's doc).
#[derive(Debug, Clone)]
pub struct PreparedScan {
    pub(crate) held: HeldScan,
    pub(crate) digest: Option<ScanDigest>,
    /// What the digest took, microseconds: scan work, wherever it ran.
    pub(crate) digest_us: f64,
}

impl PreparedScan {
    /// `scan` made ready for a cycle whose memory has `memory` settings (`None`: no memory),
    /// its digest made in `spare`'s buffers when given.
    pub fn new(scan: &Scan, memory: Option<&MemorySettings>, spare: Option<ScanDigest>) -> Self {
        let held = HeldScan::of(scan);
        let t0 = Instant::now();
        let digest = memory.map(|m| held.digest(m, spare));
        let digest_us = if digest.is_some() { t0.elapsed().as_secs_f64() * 1e6 } else { 0.0 };
        Self { held, digest, digest_us }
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
        let held = HeldScan::of(&scan);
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
