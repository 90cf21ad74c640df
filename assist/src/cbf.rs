//! Baseline `cbf`: a control-barrier-function safety filter on the point cloud, without the
//! SEPF. With `h = |p| - R_U - d_s` for each point, `dh/dt = -(V - v_o) . n`, and the barrier
//! condition `dh/dt >= -gamma h` is the half-space `(V - v_o) . n <= gamma h`. The output is
//! the closest velocity to the stick that satisfies every point's condition (the same exact
//! QP as the braking guard), so free flight is untouched and the vehicle slows exponentially as
//! it nears anything.

use wide::f32x4;

use crate::brake::{self, SpeedBound};
use crate::{AssistConfig, AssistError, AssistInput, AssistOutput};

/// The barrier's cap: `gamma` times the gap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarrierBound {
    /// `R_U + d_s`.
    pub stop_distance_m: f64,
    /// `gamma`, 1/s.
    pub gamma_per_s: f64,
}

impl SpeedBound for BarrierBound {
    fn stop_distance_m(&self) -> f64 {
        self.stop_distance_m
    }

    fn bound_mps(&self, gap_m: f64) -> f64 {
        if gap_m.is_nan() {
            0.0
        } else {
            self.gamma_per_s * gap_m
        }
    }

    fn bound_lanes(&self, gap_m: f32x4) -> f32x4 {
        f32x4::splat(self.gamma_per_s as f32) * gap_m
    }
}

/// The CBF filter.
#[derive(Debug, Clone)]
pub struct Cbf {
    bound: BarrierBound,
}

impl Cbf {
    /// A filter with `config`'s radius, safety distance and `cbf_gamma_per_s`.
    pub fn new(config: &AssistConfig) -> Result<Self, AssistError> {
        config.validate()?;
        Ok(Self {
            bound: BarrierBound {
                stop_distance_m: config.vehicle_radius_m + config.safety_distance_m,
                gamma_per_s: config.cbf_gamma_per_s,
            },
        })
    }

    /// One control cycle: the closest safe velocity to the command (velocity commands; an
    /// angle command passes through, the barrier being on velocity).
    pub fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput {
        let command = input.command.vector();
        let mut out = AssistOutput { reference: command, ..Default::default() };
        if let crate::Command::Velocity(v) = input.command {
            let guarded = brake::guard(&v, &input.vehicle_velocity_mps, input.points, &self.bound);
            out.reference = guarded.reference;
            out.brake_constraints = guarded.constraints;
            out.brake_infeasible = !guarded.feasible;
            out.guard_removed = v - guarded.reference;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Command, ObstaclePoint};
    use nalgebra::Vector3;

    #[test]
    fn free_space_passes_and_the_barrier_slows_the_approach() {
        let mut cbf = Cbf::new(&AssistConfig::default()).unwrap();
        let command = Vector3::new(2.0, 0.0, 0.0);
        let free =
            cbf.step(&AssistInput { command: Command::Velocity(command), vehicle_velocity_mps: command, points: &[] });
        assert_eq!(free.reference, command);
        let wall = [ObstaclePoint::fixed(Vector3::new(1.65, 0.0, 0.0))];
        let near = cbf.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: command,
            points: &wall,
        });
        assert!((near.reference.x - 1.0).abs() < 1e-9, "gamma h = 1 x 1.0 m: {}", near.reference);
        let inside = [ObstaclePoint::fixed(Vector3::new(0.5, 0.0, 0.0))];
        let back = cbf.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: command,
            points: &inside,
        });
        assert!(back.reference.x < 0.0, "too close: the barrier backs off: {}", back.reference);
    }
}
