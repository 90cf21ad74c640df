//! [`Assist::step`]: one control cycle of the SEPF assist.
//!
//! 1. Build the static SEPFs (3.3.3): one on the command direction while the operator
//!    commands, one on the motion direction while the vehicle moves; `directions` can drop
//!    either for the thesis's ablations. Their magnitudes follow 3.3.4: `mu_bar = |V_in|` and
//!    `mu_bar = |v_r|` (in command units).
//! 2. One pass over the points: each point's vector for each static SEPF goes into one
//!    [`Combiner`] (3.3.2). Points that move toward the vehicle (`v_ro > 0`) are also set
//!    aside by object, remembering each object's nearest one.
//! 3. Each moving object gets an SEPF on the direction of its nearest approaching point
//!    (3.2); its points' `V_Dca` (3.2.16) are combined per object and summed over objects.
//! 4. `V_ref = V_in - V_Sca - sum V_Dca` (3.3.3), or the `A_ref` of (3.3.4).
//! 5. In mode `sepf+guard` (the default; our addition), two guards follow. The reference loses
//!    any component toward a point inside an inner shell (the nearest such vector, see
//!    `guard.rs`): the thesis's max+min rule alone lets a side wall's points behind the vehicle
//!    cancel the push of a wall ahead, so a vehicle driven into a corner creeps in. Then the
//!    closing speed toward every point is capped so the vehicle can still stop short of the
//!    safety distance (`brake.rs`, velocity commands only).
//!
//! Mode `sepf` stops after step 4; mode `none` computes everything (for display) and returns
//! the command unchanged; mode `guard` (an ablation) computes the SEPFs for their shells, which
//! find the forbidden points, but starts step 5 from `V_in`, so it is the two guards alone.

use nalgebra::Vector3;

use crate::brake::{self, BrakeLimits, GuardScratch, Keep, PointLanes, Unseen};
use crate::combine::Combiner;
use crate::exact::{ExactLanes, ExactSepf};
use crate::moving::MovingObstacles;
use crate::prefilter::{Lanes, OuterTest};
use crate::qp::ActiveSet;
use crate::repulsion::static_vector;
use crate::sepf::PreparedSepf;
use crate::{
    memory::REGION_SLACK_M, AssistConfig, AssistError, AssistInput, AssistMode, AssistOutput, Command, Directions,
    ObstaclePoint, Region, SepfFrame, SepfShape, Shell, ShellRole,
};

/// Points per lane test.
const LANES: usize = 4;
/// Mask with every lane set, for SEPFs the lane test cannot handle.
const ALL_LANES: i32 = (1 << LANES) - 1;
/// A static SEPF's four-wide evaluators: the single-precision filter and the exact pass.
#[derive(Clone, Copy)]
struct LaneSepf {
    outer: OuterTest,
    exact: ExactSepf,
}

impl LaneSepf {
    /// `None` for shapes the four-wide code does not handle (other exponents): those points
    /// take the scalar path.
    fn new(sepf: &PreparedSepf) -> Option<Self> {
        Some(Self { outer: OuterTest::new(sepf)?, exact: ExactSepf::new(sepf)? })
    }
}

/// A static SEPF in use this cycle, with its magnitude.
#[derive(Clone, Copy)]
struct StaticSepf {
    prepared: PreparedSepf,
    mu_bar: f64,
}

/// The SEPF assist. Holds its configuration and scratch buffers reused across cycles.
#[derive(Clone)]
pub struct Assist {
    config: AssistConfig,
    moving: MovingObstacles,
    forbidden: Vec<Vector3<f64>>,
    /// The points' single-precision lanes, made by the SEPF pass and read by the guard.
    lanes: PointLanes,
    /// The guards' working buffers, kept so a warm cycle allocates nothing.
    braking: GuardScratch,
    projection: ActiveSet,
}

impl std::fmt::Debug for Assist {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Assist").field("config", &self.config).finish_non_exhaustive()
    }
}

/// All three components finite.
pub(crate) fn is_finite(v: &Vector3<f64>) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
}

fn finite_or_zero(v: Vector3<f64>) -> Vector3<f64> {
    if is_finite(&v) {
        v
    } else {
        Vector3::zeros()
    }
}

impl Assist {
    /// An assist with a validated configuration.
    pub fn new(config: AssistConfig) -> Result<Self, AssistError> {
        config.validate()?;
        Ok(Self {
            config,
            moving: MovingObstacles::default(),
            forbidden: Vec::new(),
            lanes: PointLanes::default(),
            braking: GuardScratch::default(),
            projection: ActiveSet::default(),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &AssistConfig {
        &self.config
    }

    /// Runs one control cycle. A non-finite command or velocity is treated as zero.
    pub fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput {
        let command = finite_or_zero(input.command.vector());
        let velocity = finite_or_zero(input.vehicle_velocity_mps);
        let units = input.command.units_per_mps(self.config.angle_per_mps);
        let mut out = AssistOutput::default();

        let (sepfs, count) = self.static_sepfs(&command, &velocity, units, &mut out);
        let sepfs = &sepfs[..count];
        let lane_sepfs = [0, 1].map(|j| sepfs.get(j).and_then(|s| LaneSepf::new(&s.prepared)));
        let mut combiner = Combiner::new(self.config.combine);
        self.moving.clear();
        self.forbidden.clear();
        self.lanes.clear();

        for (c, chunk) in input.points.chunks(LANES).enumerate() {
            self.static_chunk(c * LANES, chunk, sepfs, &lane_sepfs, &mut combiner, &velocity, &mut out);
        }
        out.static_avoidance = combiner.finish();
        self.moving.evaluate(&self.config, input.points, &velocity, units, &mut out, &mut self.forbidden);
        let reference = match self.config.mode {
            AssistMode::Guard => command,
            _ => command - out.static_avoidance - out.moving_avoidance(),
        };
        out.reference = reference;
        if self.config.mode == AssistMode::None {
            out.reference = command;
            return out;
        }
        if !matches!(self.config.mode, AssistMode::SepfGuard | AssistMode::Guard) {
            return out;
        }
        out.reference = self.guard(reference);
        let limits = BrakeLimits {
            stop_distance_m: self.config.stop_distance_m(),
            max_decel_mps2: self.config.max_decel_mps2,
            delay_s: self.config.guard_delay_s,
            lag_s: self.config.velocity_lag_s,
            spread_m: input.spread_m,
            max_speed_mps: self.config.max_speed_mps,
        };
        let keep = Keep {
            ranges: input.ranges.guarded(&self.config),
            unseen: Unseen::new(
                input.scan.heading_rad,
                self.config.sensor_fov_deg,
                self.config.unseen_speed_mps,
                self.config.max_speed_mps,
            ),
        };
        let cap = brake::resolve_cap_mps(self.config.resolve_width_m, self.config.sensor_spacing_deg, &limits);
        out.resolve_cap_mps = cap;
        if matches!(input.command, Command::Velocity(_)) {
            let asked = cap.map_or(out.reference, |c| brake::cap_horizontal(&out.reference, c));
            let braked =
                brake::guard_on_lanes(&asked, &velocity, input.points, &self.lanes, &keep, &limits, &mut self.braking);
            out.guard_paths.extend_from_slice(braked.paths());
            out.reference = braked.reference;
            out.brake_constraints = braked.constraints;
            out.brake_infeasible = !braked.feasible;
            out.braking_first = braked.braking_first;
        } else {
            let (lanes, braking) = (&self.lanes, &mut self.braking);
            Self::brake_angle(&velocity, units, input.points, lanes, &keep, cap, &limits, braking, &mut out);
        }
        out.guard_removed = reference - out.reference;
        out
    }

    /// Whether the mode runs the guards (and so reads the path tubes and the ball).
    fn guarded(&self) -> bool {
        matches!(self.config.mode, AssistMode::SepfGuard | AssistMode::Guard)
    }

    /// The radius of the braking guard's path tubes and ball.
    fn tube_m(&self) -> f64 {
        self.config.stop_distance_m() + crate::brake::TUBE_MARGIN_M
    }

    /// Where a step for `input` will look before it runs: the boxes of its static SEPFs'
    /// outer shells and, with the guards, the ball and tubes along the command and the
    /// vehicle's velocity, a quarter metre wider than the guard's so a reference the SEPF
    /// turns a little stays inside (see [`Region::covers`]).
    pub fn region(&self, input: &AssistInput<'_>) -> Region {
        let command = finite_or_zero(input.command.vector());
        let velocity = finite_or_zero(input.vehicle_velocity_mps);
        let units = input.command.units_per_mps(self.config.angle_per_mps);
        let mut shells = AssistOutput::default();
        self.static_sepfs(&command, &velocity, units, &mut shells);
        let guarded = self.guarded();
        let mut region = Region::ball(if guarded { self.tube_m() } else { 0.0 }, self.config.sensor_range_m);
        for shell in &shells.shells {
            region.add_shell(shell);
        }
        if guarded {
            region.add_tube(&command, self.tube_m() + REGION_SLACK_M);
            region.add_tube(&velocity, self.tube_m() + REGION_SLACK_M);
        }
        region
    }

    /// Where the step that gave `out` looked: its static shells' boxes and the guard's tubes.
    pub fn region_read(&self, out: &AssistOutput) -> Region {
        let guarded = self.guarded();
        let mut region = Region::ball(if guarded { self.tube_m() } else { 0.0 }, self.config.sensor_range_m);
        for shell in &out.shells {
            region.add_shell(shell);
        }
        for path in &out.guard_paths {
            region.add_tube(path, self.tube_m());
        }
        region
    }

    /// The braking guard in angle mode. `A_ref / angle_per_mps` is the velocity the tilt asks
    /// for (the scale of 3.3.4); when the guard would change it, or the vehicle's own velocity
    /// already breaks the bound, the vehicle is to track the guarded velocity instead of the
    /// tilt, and `A_ref` becomes that velocity in angle units. A cap for the sensor's resolution
    /// (`cap_mps`) applies to the tilt's velocity the same way.
    #[allow(clippy::too_many_arguments)]
    fn brake_angle(
        velocity: &Vector3<f64>,
        units: f64,
        points: &[ObstaclePoint],
        lanes: &PointLanes,
        keep: &Keep,
        cap_mps: Option<f64>,
        limits: &BrakeLimits,
        scratch: &mut GuardScratch,
        out: &mut AssistOutput,
    ) {
        let tilt = out.reference / units;
        let asked = cap_mps.map_or(tilt, |c| brake::cap_horizontal(&tilt, c));
        let braked = brake::guard_on_lanes(&asked, velocity, points, lanes, keep, limits, scratch);
        let now = brake::guard_on_lanes(velocity, velocity, points, lanes, keep, limits, scratch);
        out.guard_paths.extend_from_slice(braked.paths());
        out.guard_paths.extend_from_slice(now.paths());
        out.brake_constraints = braked.constraints.max(now.constraints);
        out.brake_infeasible = !braked.feasible;
        out.braking_first = braked.braking_first;
        // Against the tilt's velocity: a cap for the sensor's resolution is a change too.
        if (braked.reference - tilt).norm() > 1e-9 || (now.reference - velocity).norm() > 1e-9 {
            out.velocity_override = Some(braked.reference);
            out.reference = braked.reference * units;
        }
    }

    /// Step 5: the nearest reference with no component toward a forbidden point.
    fn guard(&mut self, reference: Vector3<f64>) -> Vector3<f64> {
        if self.forbidden.is_empty() {
            return reference;
        }
        for p in &mut self.forbidden {
            *p /= p.norm();
        }
        crate::guard::project_out_in(&reference, &self.forbidden, &mut self.projection)
    }

    /// Step 2 for up to four points starting at `base`: validity and the outer-shell tests
    /// run four-wide, the exact evaluation only where a test passed; then each point is
    /// counted and, if it moves toward the vehicle, set aside.
    #[allow(clippy::too_many_arguments)]
    fn static_chunk(
        &mut self,
        base: usize,
        chunk: &[ObstaclePoint],
        sepfs: &[StaticSepf],
        lanes_sepfs: &[Option<LaneSepf>; 2],
        combiner: &mut Combiner,
        velocity: &Vector3<f64>,
        out: &mut AssistOutput,
    ) {
        let lanes = Lanes::new(chunk);
        let (x, y, z) = lanes.xyz();
        let mut valid = (1 << chunk.len()) - 1;
        let plainly = lanes.plainly_valid() & valid;
        let mut any_velocity = false;
        // The points that move, for the guard (`PointLanes`).
        let mut moving = 0u8;
        for (k, point) in chunk.iter().enumerate() {
            let position_ok =
                plainly & (1 << k) != 0 || (is_finite(&point.offset_m) && point.offset_m.norm_squared() >= 1e-18);
            let velocity_ok = match point.velocity_mps {
                None => true,
                Some(v) => {
                    any_velocity = true;
                    moving |= u8::from(brake::is_moving(&v)) << k;
                    is_finite(&v)
                }
            };
            if !(position_ok && velocity_ok) {
                valid &= !(1 << k);
            }
        }
        self.lanes.push(x, y, z, moving);
        out.skipped_points += chunk.len() - valid.count_ones() as usize;
        let mut active = [false; LANES];
        let mut inner = [false; LANES];
        let mut any = false;
        // Made in place by the first SEPF that needs them (an `Option` of them cost a copy of
        // its 128 bytes through `memcpy` per chunk, 2.6 % of a benchmark flight's time).
        let (mut points, mut made) = (ExactLanes::unset(), false);
        for (sepf, lane) in sepfs.iter().zip(lanes_sepfs) {
            let mut mask = valid & lane.as_ref().map_or(ALL_LANES, |l| l.outer.mask(&lanes));
            if mask == 0 {
                continue;
            }
            // The four-wide pass pays for all four lanes: worth it only when most are in.
            let exact = lane.as_ref().map(|l| &l.exact).filter(|_| mask.count_ones() >= 3);
            let Some(exact) = exact else {
                while mask != 0 {
                    let k = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let p = &chunk[k].offset_m;
                    if let Some(sample) = sepf.prepared.sample(p) {
                        active[k] = true;
                        inner[k] |= sample.inside_inner;
                        any = true;
                        combiner.add(&static_vector(p, &sample, sepf.mu_bar));
                    }
                }
                continue;
            };
            if !made {
                points.set(chunk);
                made = true;
            }
            let samples = exact.evaluate(&points);
            while mask != 0 {
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if samples.outer_implicit[k] < 1.0 {
                    active[k] = true;
                    inner[k] |= samples.inner_implicit[k] <= 1.0;
                    any = true;
                    combiner.add(&(chunk[k].offset_m * (-sepf.mu_bar * samples.rho[k] * points.inv_norm[k])));
                }
            }
        }
        if !any && !any_velocity {
            return;
        }
        let threshold2 = self.config.moving_threshold_mps * self.config.moving_threshold_mps;
        for (k, point) in chunk.iter().enumerate() {
            if valid & (1 << k) == 0 {
                continue;
            }
            out.active_points += usize::from(active[k]);
            out.inner_points += usize::from(inner[k]);
            if inner[k] {
                self.forbidden.push(point.offset_m);
            }
            if let Some(v_o) = point.velocity_mps {
                if v_o.norm_squared() > threshold2 {
                    self.moving.set_aside(base + k, point, velocity, active[k], inner[k]);
                }
            }
        }
    }

    /// Step 1: the static SEPFs and their shells.
    fn static_sepfs(
        &self,
        command: &Vector3<f64>,
        velocity: &Vector3<f64>,
        units: f64,
        out: &mut AssistOutput,
    ) -> ([StaticSepf; 2], usize) {
        let config = &self.config;
        let command_norm = command.norm();
        let speed = velocity.norm();
        let commanded = command_norm > config.command_threshold;
        let mut wanted: [Option<(ShellRole, Vector3<f64>, f64)>; 2] = [None, None];
        if commanded && config.directions != Directions::Motion {
            wanted[0] = Some((ShellRole::Command, *command, command_norm));
        }
        if speed > config.motion_threshold_mps && config.directions != Directions::Command {
            wanted[1] = Some((ShellRole::Motion, *velocity, speed * units));
        }
        let shape = SepfShape::static_case(config, speed, commanded);
        let placeholder =
            StaticSepf { prepared: PreparedSepf::new(SepfFrame::along(&Vector3::x()), &shape), mu_bar: 0.0 };
        let mut sepfs = [placeholder; 2];
        let mut count = 0;
        for (role, direction, mu_bar) in wanted.into_iter().flatten() {
            let frame = SepfFrame::along(&direction);
            sepfs[count] = StaticSepf { prepared: PreparedSepf::new(frame, &shape), mu_bar };
            count += 1;
            out.inner_clamped |= shape.inner_clamped;
            out.shells.push(Shell { role, world_from_local: frame.world_from_local(), shape });
        }
        (sepfs, count)
    }
}
