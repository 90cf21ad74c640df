//! Baselines `cbf` and `hocbf`: control-barrier-function safety filters on the point cloud,
//! without the SEPF. Both give the closest velocity to the stick that satisfies every point's
//! barrier condition (the same exact QP as the braking guard), so free flight is untouched.
//!
//! - `cbf`, first order: with `h = |p| - R_U - d_s` for each point, `dh/dt = -(V - v_o) . n`,
//!   and `dh/dt >= -gamma h` is the half-space `(V - v_o) . n <= gamma h`. It treats the
//!   commanded velocity as the velocity flown, so it ignores braking, latency and the velocity
//!   loop's lag.
//! - `hocbf`, braking-aware (a higher-order barrier): `h = g - c^2 / (2 a_max)` with `g` the gap
//!   above and `c` the speed at which the vehicle closes on the point now, so `h >= 0` means the
//!   vehicle can still brake before the gap closes. The command reaches `h` through the
//!   vehicle's velocity loop, modelled as first order with time constant `tau`
//!   (`velocity_lag_s`): `dc/dt = (u - c) / tau` for the commanded closing speed `u`. Then
//!   `dh/dt = -c - (c / a_max) (u - c) / tau`, and `dh/dt >= -gamma h` is, for `c > 0`, the
//!   half-space `u <= c + (a_max tau / c) (gamma h - c)`. Closing speeds below 0.1 m/s are
//!   taken as 0.1 m/s, which keeps the bound finite at rest and still backs the vehicle off
//!   when it is already inside the safety distance.

use wide::f32x4;

use crate::brake::{self, PointLanes, SpeedBound};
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

    fn bound_mps(&self, gap_m: f64, _closing_mps: f64) -> f64 {
        if gap_m.is_nan() {
            0.0
        } else {
            self.gamma_per_s * gap_m
        }
    }

    fn bound_lanes(&self, gap_m: f32x4, _closing_mps: f32x4) -> f32x4 {
        f32x4::splat(self.gamma_per_s as f32) * gap_m
    }
}

/// Closing speeds below this are taken as this in the braking-aware barrier (see the module).
pub const MIN_CLOSING_MPS: f64 = 0.1;

/// The braking-aware barrier's cap (`hocbf`, see the module).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakingBarrier {
    /// `R_U + d_s`.
    pub stop_distance_m: f64,
    /// `a_max`.
    pub max_decel_mps2: f64,
    /// `tau`: the velocity loop's time constant.
    pub lag_s: f64,
    /// `gamma`, 1/s.
    pub gamma_per_s: f64,
}

impl SpeedBound for BrakingBarrier {
    const USES_CLOSING: bool = true;

    fn stop_distance_m(&self) -> f64 {
        self.stop_distance_m
    }

    fn bound_mps(&self, gap_m: f64, closing_mps: f64) -> f64 {
        if gap_m.is_nan() || closing_mps.is_nan() {
            return 0.0;
        }
        let c = closing_mps.max(MIN_CLOSING_MPS);
        let h = gap_m - c * c / (2.0 * self.max_decel_mps2);
        c + self.max_decel_mps2 * self.lag_s / c * (self.gamma_per_s * h - c)
    }

    fn bound_lanes(&self, gap_m: f32x4, closing_mps: f32x4) -> f32x4 {
        let c = closing_mps.max(f32x4::splat(MIN_CLOSING_MPS as f32));
        let h = gap_m - c * c * f32x4::splat((0.5 / self.max_decel_mps2) as f32);
        let a_tau = f32x4::splat((self.max_decel_mps2 * self.lag_s) as f32);
        c + a_tau / c * (f32x4::splat(self.gamma_per_s as f32) * h - c)
    }

    /// It is made for the same loop as the braking guard, so it brakes first as the guard does.
    fn velocity_loop(&self) -> Option<brake::VelocityLoop> {
        (self.lag_s > 0.0).then_some(brake::VelocityLoop { lag_s: self.lag_s, max_accel_mps2: self.max_decel_mps2 })
    }
}

/// A barrier filter: `cbf` with [`BarrierBound`], `hocbf` with [`BrakingBarrier`].
#[derive(Debug, Clone)]
pub struct Cbf<B = BarrierBound> {
    bound: B,
    /// `ground_floor`: the downward rangefinder's surface is one more barrier.
    ground_floor: bool,
    /// `overhead_ceiling`: and the upward one's.
    overhead_ceiling: bool,
    lanes: PointLanes,
    scratch: brake::GuardScratch,
}

impl Cbf<BarrierBound> {
    /// The first-order filter, with `config`'s radius, safety distance and `cbf_gamma_per_s`.
    pub fn new(config: &AssistConfig) -> Result<Self, AssistError> {
        config.validate()?;
        Ok(Self {
            bound: BarrierBound { stop_distance_m: config.stop_distance_m(), gamma_per_s: config.cbf_gamma_per_s },
            ground_floor: config.ground_floor,
            overhead_ceiling: config.overhead_ceiling,
            lanes: PointLanes::default(),
            scratch: brake::GuardScratch::default(),
        })
    }
}

impl Cbf<BrakingBarrier> {
    /// The braking-aware filter, with `config`'s radius, safety distance, `a_max`,
    /// `hocbf_gamma_per_s` and `velocity_lag_s`.
    pub fn braking(config: &AssistConfig) -> Result<Self, AssistError> {
        config.validate()?;
        Ok(Self {
            bound: BrakingBarrier {
                stop_distance_m: config.stop_distance_m(),
                max_decel_mps2: config.max_decel_mps2,
                lag_s: config.velocity_lag_s,
                gamma_per_s: config.hocbf_gamma_per_s,
            },
            ground_floor: config.ground_floor,
            overhead_ceiling: config.overhead_ceiling,
            lanes: PointLanes::default(),
            scratch: brake::GuardScratch::default(),
        })
    }
}

impl<B: SpeedBound> Cbf<B> {
    /// One control cycle: the closest safe velocity to the command (velocity commands; an
    /// angle command passes through, the barrier being on velocity).
    pub fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput {
        let command = input.command.vector();
        let mut out = AssistOutput { reference: command, ..Default::default() };
        if let crate::Command::Velocity(v) = input.command {
            let ranges = input.ranges.kept(self.ground_floor, self.overhead_ceiling);
            self.lanes.fill(input.points);
            let guarded = brake::guard_on_lanes(
                &v,
                &input.vehicle_velocity_mps,
                input.points,
                &self.lanes,
                &ranges.into(),
                &self.bound,
                &mut self.scratch,
            );
            out.reference = guarded.reference;
            out.brake_constraints = guarded.constraints;
            out.brake_infeasible = !guarded.feasible;
            out.braking_first = guarded.braking_first;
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
        let free = cbf.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: command,
            points: &[],
            scan: Default::default(),
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        });
        assert_eq!(free.reference, command);
        let wall = [ObstaclePoint::fixed(Vector3::new(1.65, 0.0, 0.0))];
        let near = cbf.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: command,
            points: &wall,
            scan: Default::default(),
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        });
        let gamma = AssistConfig::default().cbf_gamma_per_s;
        assert!((near.reference.x - gamma).abs() < 1e-9, "gamma h = gamma x 1.0 m: {}", near.reference);
        let inside = [ObstaclePoint::fixed(Vector3::new(0.5, 0.0, 0.0))];
        let back = cbf.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: command,
            points: &inside,
            scan: Default::default(),
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        });
        assert!(back.reference.x < 0.0, "too close: the barrier backs off: {}", back.reference);
    }

    #[test]
    fn the_braking_barrier_lets_a_slow_approach_through_and_brakes_a_fast_one_in_time() {
        let config = AssistConfig::default();
        let mut cbf = Cbf::braking(&config).unwrap();
        let wall = [ObstaclePoint::fixed(Vector3::new(2.65, 0.0, 0.0))];
        let command = Vector3::new(2.0, 0.0, 0.0);
        // From rest 2 m out the stick passes (the cap is far above it).
        let rest = cbf.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: Vector3::zeros(),
            points: &wall,
            scan: Default::default(),
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        });
        assert_eq!(rest.reference, command);
        // Closing at 2 m/s with 2 m left: c^2 / 2a = 2 m, so h = 0 and the barrier asks for
        // braking at a_max through the velocity loop: u = c - a tau.
        let fast = cbf.step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: command,
            points: &wall,
            scan: Default::default(),
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        });
        let expected = 2.0 - config.max_decel_mps2 * config.velocity_lag_s;
        assert!((fast.reference.x - expected).abs() < 1e-9, "{} vs {expected}", fast.reference);
        // The lane bound agrees with the scalar one.
        let b = cbf.bound;
        for (gap, c) in [(2.0, 2.0), (0.5, 0.05), (-0.1, 0.0), (1.0, -1.0)] {
            let lanes = b.bound_lanes(f32x4::splat(gap as f32), f32x4::splat(c as f32)).to_array()[0];
            assert!((f64::from(lanes) - b.bound_mps(gap, c)).abs() < 1e-3, "{gap} {c}");
        }
        // Already inside the safety distance at rest: back off.
        assert!(b.bound_mps(-0.1, 0.0) < 0.0);
    }
}
