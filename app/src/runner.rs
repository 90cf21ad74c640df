//! The headless scenario runner: the simulator, the scripted operator and the assist in one
//! closed loop at a fixed control rate, as fast as the machine allows.
//!
//! Each 10 ms cycle: take the newest delivered scan (points move to the world frame with the
//! pose they were captured at, then are carried forward by their known velocity), read the
//! operator's `V_in`, run one assist step on the points relative to the vehicle, send `V_ref`
//! (or `V_in` with the assist off) to the vehicle, and advance the simulator.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use assist::octree::{InsertStats, OccupancyOctree, OccupancyParams};
use assist::{
    AssistConfig, AssistInput, AssistMode, AssistOutput, Avoidance, Combine, Command, Directions, ObstaclePoint,
};
use link::sim::operator::ScriptedOperator;
use link::{Link, Scan, Scene, Simulator, VehicleCommand, VehicleState};
use nalgebra::{Point3, Vector3};

use crate::held::HeldScan;
use crate::log::record::{array, CycleParts, CycleRecord, InputJson, ScanRecord};
use crate::log::recorder::Recorder;
use crate::map_points::MapPoints;
use crate::report::{mean_and_p99, Report};

/// Control period of the loop.
pub const CONTROL_PERIOD_S: f64 = 0.01;

/// Command-line overrides of the scene.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunOptions {
    /// Assist on or off.
    pub assist: Option<bool>,
    /// Which static SEPFs.
    pub directions: Option<Directions>,
    /// Combination rule.
    pub combine: Option<Combine>,
    /// Assist mode.
    pub mode: Option<AssistMode>,
    /// Build the occupancy map from every scan, at this resolution.
    pub map_voxel_m: Option<f64>,
}

/// One control cycle, for tests and plots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// Time.
    pub time_s: f64,
    /// Position.
    pub position_m: Point3<f64>,
    /// Velocity.
    pub velocity_mps: Vector3<f64>,
    /// `V_in`.
    pub command_mps: Vector3<f64>,
    /// `V_ref` sent.
    pub reference_mps: Vector3<f64>,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct Run {
    /// The report.
    pub report: Report,
    /// Every control cycle.
    pub trace: Vec<TraceSample>,
}

/// Inserts a scan into a map: its points in the world frame, seen from where it was taken.
pub fn insert_scan(map: &mut OccupancyOctree, scan: &Scan) -> InsertStats {
    let (origin, points) = octree_scan(scan);
    map.insert_scan(origin, &points)
}

/// A scan as the octree takes it: the sensor origin and the returns in the world frame, in
/// single precision.
pub fn octree_scan(scan: &Scan) -> ([f32; 3], Vec<[f32; 3]>) {
    let f32s = |p: Point3<f64>| [p.x as f32, p.y as f32, p.z as f32];
    (f32s(scan.world_from_body_position_m), scan.points.iter().map(|p| f32s(scan.world_point(p))).collect())
}

/// The assist configuration of a scene with the command-line overrides applied.
pub fn assist_config(scene: &Scene, file: &Path, options: &RunOptions) -> anyhow::Result<AssistConfig> {
    let mut config = scene.assist_config(file)?;
    if let Some(d) = options.directions {
        config.directions = d;
    }
    if let Some(c) = options.combine {
        config.combine = c;
    }
    if let Some(m) = options.mode {
        config.mode = m;
    }
    Ok(config)
}

/// Running sums for the report.
#[derive(Default)]
struct Tally {
    cycles: u64,
    path_length_m: f64,
    command_speed: f64,
    tracking_error: f64,
    reference_error: f64,
    max_speed: f64,
    points: f64,
    inner_intrusions: u64,
    inner_clamped: u64,
    skipped: u64,
    step_us: Vec<f64>,
}

/// The operator, the assist and the points they act on, for one control cycle at a time.
struct ClosedLoop {
    assist: Box<dyn Avoidance>,
    enabled: bool,
    operator: ScriptedOperator,
    held: HeldScan,
    points: Vec<ObstaclePoint>,
    last: Option<LastCycle>,
    map: Option<OccupancyOctree>,
    map_points: Option<MapPoints>,
    radius_m: f64,
}

/// What the last control cycle saw and decided, for drawing it.
#[derive(Debug, Clone)]
pub struct LastCycle {
    /// The vehicle's state the cycle read.
    pub state: VehicleState,
    /// The points fed to the assist (offsets from the vehicle, world axes).
    pub points: Vec<ObstaclePoint>,
    /// The assist's output.
    pub output: AssistOutput,
    /// `V_in`.
    pub command_mps: Vector3<f64>,
    /// The reference sent.
    pub reference_mps: Vector3<f64>,
}

/// A flight stopped at some time: its report and trace so far, the simulator as it is then, and
/// the last control cycle.
pub struct Flight {
    /// Report and trace up to now.
    pub run: Run,
    /// The simulator now.
    pub sim: Simulator,
    /// The last control cycle, if any ran.
    pub last: Option<LastCycle>,
    /// The occupancy map of every scan, when asked for.
    pub map: Option<OccupancyOctree>,
}

impl ClosedLoop {
    /// One control cycle on any link: read, decide, command.
    fn cycle(
        &mut self,
        link: &mut dyn Link,
        tally: &mut Tally,
        recorder: Option<&Recorder>,
    ) -> anyhow::Result<TraceSample> {
        let state = link.state();
        if let Some(scan) = link.take_scan() {
            if let Some(r) = recorder {
                r.scan(ScanRecord { received_s: state.time_s, scan: scan.clone() });
            }
            self.held.replace(&scan);
            if let Some(map) = &mut self.map {
                insert_scan(map, &scan);
            }
            if let Some(m) = &mut self.map_points {
                m.scan(&scan);
            }
        }
        let stick = self.operator.command(state.time_s, &state.position_m, state.yaw_rad());
        self.held.offsets_into(&state, &mut self.points);
        if let Some(m) = &self.map_points {
            m.append_offsets(&state.position_m, &mut self.points);
        }
        let input = AssistInput {
            command: Command::Velocity(stick.velocity_mps),
            vehicle_velocity_mps: state.velocity_mps,
            points: &self.points,
        };
        let t0 = Instant::now();
        let out = self.assist.step(&input);
        tally.step_us.push(t0.elapsed().as_secs_f64() * 1e6);
        let reference = if self.enabled { out.reference } else { stick.velocity_mps };
        let inner_intrusion = out.inner_intrusion();
        let (inner_clamped, skipped_points) = (out.inner_clamped, out.skipped_points);

        tally.cycles += 1;
        tally.command_speed += stick.velocity_mps.norm();
        tally.tracking_error += (state.velocity_mps - stick.velocity_mps).norm();
        tally.reference_error += (state.velocity_mps - reference).norm();
        tally.max_speed = tally.max_speed.max(state.velocity_mps.norm());
        tally.points += self.points.len() as f64;
        tally.inner_intrusions += u64::from(inner_intrusion);
        tally.inner_clamped += u64::from(inner_clamped);
        tally.skipped += skipped_points as u64;
        if let Some(r) = recorder {
            r.cycle(self.record(&state, &out, stick.velocity_mps, reference, link.status()));
        }
        self.last = Some(LastCycle {
            state,
            points: Vec::new(),
            output: out,
            command_mps: stick.velocity_mps,
            reference_mps: reference,
        });

        let command = VehicleCommand::Velocity { velocity_mps: reference, yaw_rate_rps: stick.yaw_rate_rps };
        link.command(&command, CONTROL_PERIOD_S)?;
        tally.path_length_m += (link.state().position_m - state.position_m).norm();
        Ok(TraceSample {
            time_s: state.time_s,
            position_m: state.position_m,
            velocity_mps: state.velocity_mps,
            command_mps: stick.velocity_mps,
            reference_mps: reference,
        })
    }
}

impl ClosedLoop {
    /// The cycle as the log keeps it.
    fn record(
        &self,
        state: &VehicleState,
        out: &AssistOutput,
        v_in: Vector3<f64>,
        v_ref: Vector3<f64>,
        link: link::LinkStatus,
    ) -> CycleRecord {
        let nearest = crate::console::control::nearest(&self.points, &state.velocity_mps, self.radius_m);
        CycleRecord::new(CycleParts {
            state: *state,
            input: InputJson {
                stick: None,
                source: "script".into(),
                mode: "velocity".into(),
                v_in: array(&v_in),
                assist_in: array(&v_in),
            },
            output: out,
            v_ref,
            assist_enabled: self.enabled,
            nearest_m: nearest.map(|n| n.distance_m),
            phase: "flying",
            link,
        })
    }
}

/// Runs a scene headless for its `duration_s`.
pub fn run_scene(scene: &Scene, file: &Path, options: &RunOptions) -> anyhow::Result<Run> {
    Ok(fly(scene, file, options, scene.duration(file)?)?.run)
}

/// Flies a scene headless for `duration_s` and keeps the simulator and the last cycle.
pub fn fly(scene: &Scene, file: &Path, options: &RunOptions, duration_s: f64) -> anyhow::Result<Flight> {
    fly_recorded(scene, file, options, duration_s, None)
}

/// [`fly`], recording every cycle and scan (and the assist's settings) to `recorder`.
pub fn fly_recorded(
    scene: &Scene,
    file: &Path,
    options: &RunOptions,
    duration_s: f64,
    recorder: Option<&Recorder>,
) -> anyhow::Result<Flight> {
    let config = assist_config(scene, file, options)?;
    let enabled = options.assist.unwrap_or_else(|| scene.assist_enabled());
    let (directions, combine, mode) = (config.directions, config.combine, config.mode);
    let map_points = config.use_map.then(|| MapPoints::new(config.sensor_range_m));
    if let Some(r) = recorder {
        r.config(0.0, &config);
    }
    let assist = assist::build_avoidance(config).with_context(|| format!("{}: [assist]", file.display()))?;
    let mut closed_loop = ClosedLoop {
        assist,
        enabled,
        operator: ScriptedOperator::new(&scene.operator, scene.vehicle.max_speed_mps),
        held: HeldScan::default(),
        points: Vec::new(),
        last: None,
        map: options.map_voxel_m.filter(|s| *s > 0.0).map(|s| OccupancyOctree::new(OccupancyParams::new(s))),
        map_points,
        radius_m: scene.vehicle.radius_m,
    };
    let mut sim = Simulator::new(scene);
    let started = Instant::now();
    let cycles = (duration_s / CONTROL_PERIOD_S).round() as u64;
    let mut tally = Tally { step_us: Vec::with_capacity(cycles as usize), ..Default::default() };
    let mut trace = Vec::with_capacity(cycles as usize);
    for _ in 0..cycles {
        trace.push(closed_loop.cycle(&mut sim, &mut tally, recorder)?);
    }

    let wall_s = started.elapsed().as_secs_f64();
    let end = sim.state();
    let contacts = sim.contacts();
    let n = tally.cycles.max(1) as f64;
    let (assist_mean_us, assist_p99_us) = mean_and_p99(&mut tally.step_us);
    let report = Report {
        scene: scene.name.clone(),
        duration_s: end.time_s,
        collided: contacts.first_collision_s.is_some(),
        first_collision_s: contacts.first_collision_s,
        min_clearance_m: contacts.min_clearance.map_or(f64::INFINITY, |c| c.distance_m),
        inner_intrusions: tally.inner_intrusions,
        final_position: [end.position_m.x, end.position_m.y, end.position_m.z],
        path_length_m: tally.path_length_m,
        mean_command_speed_mps: tally.command_speed / n,
        mean_tracking_error_mps: tally.tracking_error / n,
        max_speed_mps: tally.max_speed,
        assist_mean_us,
        assist_p99_us,
        points_per_step: tally.points / n,
        assist: enabled,
        mode: mode.name().into(),
        directions: format!("{directions:?}").to_lowercase(),
        combine: match combine {
            Combine::MaxMin => "max-min".into(),
            other => format!("{other:?}").to_lowercase(),
        },
        closest: match contacts.min_clearance.and_then(|c| c.obstacle) {
            Some(i) => format!("obstacle[{i}]"),
            None => "ground".into(),
        },
        final_speed_mps: end.velocity_mps.norm(),
        mean_reference_error_mps: tally.reference_error / n,
        inner_clamped_cycles: tally.inner_clamped,
        skipped_points: tally.skipped,
        realtime_factor: if wall_s > 0.0 { end.time_s / wall_s } else { f64::INFINITY },
    };
    let last = closed_loop.last.take().map(|mut last| {
        // The points buffer holds the last cycle's input; hand it over instead of copying it
        // every cycle.
        last.points = std::mem::take(&mut closed_loop.points);
        last
    });
    Ok(Flight { run: Run { report, trace }, sim, last, map: closed_loop.map.take() })
}
