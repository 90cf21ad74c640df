//! The headless scenario runner: the simulator, the scripted operator and the assist in one
//! closed loop, as fast as the machine allows. Each control period is one
//! [`FlightCycle::fly`] on the simulator, with the scene's operator as the pilot; this module
//! keeps the tallies and builds the [`Report`] of `spec/scenes.md`.

pub mod report;
pub mod seen;

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use assist::octree::{OccupancyOctree, OccupancyParams};
use assist::{AssistConfig, AssistMode, Combine, Directions};
use link::sim::operator::ScriptedOperator;
use link::{Scene, Simulator, VehicleState};
use nalgebra::{Point3, Vector3};

use crate::flight::map;
use crate::flight::stats::mean_and_p99;
use crate::flight::{CommandSource, CycleOutcome, FlightCycle, PilotDemand, CONTROL_PERIOD_S};
use crate::log::recorder::Recorder;
use crate::view::FlightPicture;
pub use report::Report;
pub use seen::SeenSurfaces;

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
    /// Fly at this many times real time (a live view watches it) instead of as fast as it goes.
    pub pace: Option<f64>,
    /// Keep what the sensor returned, surface by surface ([`SeenSurfaces`]), for telling a
    /// collision with something seen from one with something never seen.
    pub track_seen: bool,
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
    cycle_us: f64,
    scan_us: f64,
    raw_points: f64,
    received: u64,
    voxels: f64,
    passes: f64,
}

/// Scans received (at least one, for means).
fn tally_scans(tally: &Tally) -> f64 {
    tally.received.max(1) as f64
}

/// A flight stopped at some time: its report and trace so far, the simulator as it is then, and
/// the flight cycle with its last decision.
pub struct Flight {
    /// Report and trace up to now.
    pub run: Run,
    /// The simulator now.
    pub sim: Simulator,
    /// The cycle: its held scan, its hazard memory and the points of its last decision.
    pub cycle: FlightCycle,
    /// The last control cycle's position and decision, if any ran.
    pub last: Option<(VehicleState, CycleOutcome)>,
    /// The occupancy map of every scan at `map_voxel_m`, when asked for.
    map: Option<OccupancyOctree>,
    /// What the sensor returned, when asked for (`track_seen`).
    pub seen: Option<SeenSurfaces>,
}

impl Flight {
    /// The occupancy map of every scan, when one was asked for.
    pub fn map(&self) -> Option<&OccupancyOctree> {
        self.map.as_ref()
    }

    /// The flight as the views draw it.
    pub fn picture<'a>(&'a self, scene: &'a Scene) -> FlightPicture<'a> {
        FlightPicture {
            scene,
            world: self.sim.world(),
            state: self.sim.state(),
            path: self.run.trace.iter().step_by(5).map(|s| s.position_m).collect(),
            last: self.last.as_ref().map(|(state, o)| {
                let mut cloud = Vec::new();
                self.cycle.held().offsets_into(state, &mut cloud);
                (state.position_m, cloud, o)
            }),
            map: self.map().map(map::cubes),
        }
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

/// [`fly`], recording every cycle and scan (and the assist's settings) to `sink`.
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
    let mut cycle = FlightCycle::new(config, scene.vehicle.radius_m, None)
        .with_context(|| format!("{}: [assist]", file.display()))?;
    if let Some(r) = recorder {
        r.settings(0.0, &cycle.settings());
    }
    let mut seen = options.track_seen.then(SeenSurfaces::default);
    let mut extra_map = options.map_voxel_m.filter(|s| *s > 0.0).map(|s| OccupancyOctree::new(OccupancyParams::new(s)));
    let operator = ScriptedOperator::new(&scene.operator, scene.vehicle.max_speed_mps);
    let mut sim = Simulator::new(scene);
    let started = Instant::now();
    let paced_from_unix_s =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
    let cycles = (duration_s / CONTROL_PERIOD_S).round() as u64;
    let mut tally = Tally { step_us: Vec::with_capacity(cycles as usize), ..Default::default() };
    let mut trace = Vec::with_capacity(cycles as usize);
    let mut last = None;
    for index in 0..cycles {
        if let Some(speed) = options.pace {
            // The cycle flies when the vehicle clock, scaled, reaches the wall clock.
            let due = started + Duration::from_secs_f64(index as f64 * CONTROL_PERIOD_S / speed);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
        let flown = cycle.fly(
            &mut sim,
            CONTROL_PERIOD_S,
            // It flies from the air, with no take-off to keep below a ceiling.
            |state, _| {
                let stick = operator.command(state.time_s, &state.position_m, state.yaw_rad());
                PilotDemand::flying(stick.velocity_mps, stick.yaw_rate_rps, CommandSource::Script, enabled)
            },
            recorder.map(|r| r as &dyn crate::flight::CycleSink),
        );
        if let Some(e) = flown.command_error {
            return Err(e.into());
        }
        if let (Some(scan), Some(extra)) = (&flown.scan, &mut extra_map) {
            map::insert_scan(extra, scan);
        }
        if let (Some(scan), Some(seen)) = (&flown.scan, &mut seen) {
            seen.take(scan, sim.world());
        }
        let (state, out) = (flown.state, &flown.outcome);
        let v_in = out.command_mps;
        tally.cycles += 1;
        tally.step_us.push(out.step_us);
        tally.cycle_us += out.output.cycle_us;
        if let Some(us) = out.output.scan_us {
            tally.scan_us += us;
        }
        if let Some(m) = &out.output.memory {
            tally.voxels += m.voxels as f64;
        }
        tally.passes += f64::from(out.output.region_passes);
        if let Some(scan) = &flown.scan {
            tally.raw_points += scan.points.len() as f64;
            tally.received += 1;
        }
        tally.command_speed += v_in.norm();
        tally.tracking_error += (state.velocity_mps - v_in).norm();
        tally.reference_error += (state.velocity_mps - out.reference_mps).norm();
        tally.max_speed = tally.max_speed.max(state.velocity_mps.norm());
        tally.points += cycle.points().len() as f64;
        tally.inner_intrusions += u64::from(out.output.inner_intrusion());
        tally.inner_clamped += u64::from(out.output.inner_clamped);
        tally.skipped += out.output.skipped_points as u64;
        tally.path_length_m += (sim.state().position_m - state.position_m).norm();
        trace.push(TraceSample {
            time_s: state.time_s,
            position_m: state.position_m,
            velocity_mps: state.velocity_mps,
            command_mps: v_in,
            reference_mps: out.reference_mps,
        });
        last = Some((state, flown.outcome));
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
        // Per scan received: a dense scan's work is spread over several cycles.
        assist_scan_mean_us: tally.scan_us / tally_scans(&tally),
        assist_cycle_mean_us: tally.cycle_us / n,
        raw_points_per_scan: tally.raw_points / tally_scans(&tally),
        memory_voxels: tally.voxels / n,
        region_passes: tally.passes / n,
        points_per_step: tally.points / n,
        assist: enabled,
        mode: mode.to_string(),
        directions: directions.to_string(),
        combine: combine.to_string(),
        closest: match contacts.min_clearance.and_then(|c| c.obstacle) {
            Some(i) => format!("obstacle[{i}]"),
            None => "ground".into(),
        },
        final_speed_mps: end.velocity_mps.norm(),
        mean_reference_error_mps: tally.reference_error / n,
        inner_clamped_cycles: tally.inner_clamped,
        skipped_points: tally.skipped,
        realtime_factor: if wall_s > 0.0 { end.time_s / wall_s } else { f64::INFINITY },
        paced_from_unix_s: options.pace.map(|_| paced_from_unix_s),
    };
    Ok(Flight { run: Run { report, trace }, sim, cycle, last, map: extra_map, seen })
}
