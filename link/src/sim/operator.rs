//! The scene's scripted operator: a piecewise command over time, the stand-in for the pilot
//! in headless runs. Each entry holds from its `t` until the next one; before the first entry
//! the stick is centred.

use nalgebra::{Point3, Vector3};

use crate::scene::OperatorEntry;

/// Replays a scene's `[[operator]]` entries.
#[derive(Debug, Clone)]
pub struct ScriptedOperator {
    entries: Vec<OperatorEntry>,
    max_speed_mps: f64,
}

/// The operator's stick at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StickCommand {
    /// `V_in`, world frame, capped at the vehicle's top speed.
    pub velocity_mps: Vector3<f64>,
    /// Yaw rate.
    pub yaw_rate_rps: f64,
}

impl ScriptedOperator {
    /// The script; `entries` must be sorted by `t` (the scene loader does this).
    pub fn new(entries: &[OperatorEntry], max_speed_mps: f64) -> Self {
        Self { entries: entries.to_vec(), max_speed_mps }
    }

    /// The command at `t` for a vehicle at `position` with heading `yaw`.
    pub fn command(&self, t_s: f64, position: &Point3<f64>, yaw_rad: f64) -> StickCommand {
        let Some(entry) = self.entries.iter().rev().find(|e| e.t <= t_s) else {
            return StickCommand { velocity_mps: Vector3::zeros(), yaw_rate_rps: 0.0 };
        };
        let velocity = match (entry.velocity, entry.toward) {
            (Some(body), _) => {
                let (s, c) = yaw_rad.sin_cos();
                Vector3::new(c * body[0] - s * body[1], s * body[0] + c * body[1], body[2])
            }
            (None, Some(target)) => {
                let to = Point3::from(target) - position;
                let speed = entry.speed_mps.unwrap_or(0.0);
                if to.norm() > 1e-6 {
                    to.normalize() * speed
                } else {
                    Vector3::zeros()
                }
            }
            (None, None) => Vector3::zeros(),
        };
        let speed = velocity.norm();
        let velocity = if speed > self.max_speed_mps { velocity * (self.max_speed_mps / speed) } else { velocity };
        StickCommand { velocity_mps: velocity, yaw_rate_rps: entry.yaw_rate_dps.to_radians() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(t: f64, velocity: Option<[f64; 3]>, toward: Option<[f64; 3]>) -> OperatorEntry {
        OperatorEntry { t, velocity, toward, speed_mps: toward.map(|_| 3.0), yaw_rate_dps: 0.0 }
    }

    #[test]
    fn later_entries_win_and_body_velocity_turns_with_heading() {
        let op = ScriptedOperator::new(
            &[entry(1.0, Some([1.0, 0.0, 0.0]), None), entry(2.0, None, Some([0.0, 5.0, 0.0]))],
            2.0,
        );
        let origin = Point3::origin();
        assert_eq!(op.command(0.5, &origin, 0.0).velocity_mps, Vector3::zeros());
        let v = op.command(1.5, &origin, std::f64::consts::FRAC_PI_2).velocity_mps;
        assert!((v - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
        let v = op.command(2.5, &origin, 0.0).velocity_mps;
        assert!((v - Vector3::new(0.0, 2.0, 0.0)).norm() < 1e-12, "capped at the top speed: {v}");
    }
}
