//! The one control cycle every driver runs: the headless runner, the console's 100 Hz loop, the
//! replay player, what-if and log pictures. A driver keeps only its clock and its I/O; the
//! sequence and its state live here.
//!
//! [`FlightCycle::fly`], once per control period on any [`Link`]:
//! 1. read the vehicle's state and take the newest scan, if one came: record it, hold it in the
//!    world frame ([`HeldScan`]) and begin it in the hazard memory ([`HazardMemory::begin`]:
//!    the scan work, timed; its static returns go in by slices in step 3);
//! 2. ask the driver's pilot for this cycle's demand ([`PilotDemand`]: the phase's demand,
//!    where it came from, assist on or off);
//! 3. [`FlightCycle::decide`]: the next slice of the scan into the memory
//!    ([`HazardMemory::advance`], timed with the scan work), then the memory's points near the vehicle (one per voxel in the
//!    step's region, [`assist::step_on_memory`]), or with `hazard_memory = false` the held scan
//!    carried to the vehicle's pose and time, go to the assist with `V_in` (or `A_in` in angle
//!    mode); the cycle work is timed;
//!    the reference is chosen (assist on or off, velocity or angle mode, the phase's direct
//!    climb or descent, motors off, emergency); the nearest point, its time to contact and the
//!    intervention figure are worked out;
//! 4. record the cycle ([`CycleRecord::new`]) and command the link for one period.
//!
//! What-if and pictures have no link: they call [`FlightCycle::receive`] and
//! [`FlightCycle::decide`] with the logged scans and inputs, the same two steps `fly` takes.

use std::sync::Arc;
use std::time::Instant;

use assist::{
    AssistConfig, AssistError, AssistInput, AssistOutput, Avoidance, Command, HazardMemory, MemorySettings,
    ObstaclePoint, ScanDigest, VerticalRanges,
};
use link::{Link, LinkError, LinkStatus, Scan, Truth, VehicleCommand, VehicleState};
use nalgebra::Vector3;

use super::angle::AngleMode;
use super::held::{HeldScan, PreparedScan};
use super::phase::{Demand, Phase};
use super::prepare::ScanPreparer;
use super::record::{
    vector, CommandMode, CommandSource, ConfigJson, CycleRecord, CycleSink, InputJson, ReferenceJson, ScanRecord,
};

/// The hazard memory's work per cycle ([`HazardMemory::advance`]'s units: one per static
/// return taken or voxel swept, more for a voxel tested against the rays): a dense scan (161k
/// returns at 20 Hz, `dense-corridor`) is spread over the cycles until the next one, about 1 ms
/// of each here, so no one cycle takes all of its scan work. Thesis scans (8-11k returns) go in
/// whole, in the cycle that received them.
pub const MEMORY_SLICE_UNITS: usize = 100_000;

/// What the pilot (or its stand-in: a script, a log) asks of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotDemand {
    /// The flight phase's demand, with `V_in` in the world frame.
    pub demand: Demand,
    /// The yaw rate asked for.
    pub yaw_rate_rps: f64,
    /// Where the command came from.
    pub source: CommandSource,
    /// The shaped stick (body frame, with the yaw rate), when a stick flew.
    pub stick: Option<[f64; 4]>,
    /// The flight phase.
    pub phase: Phase,
    /// Use the assist's reference (off: `V_in` goes straight to the vehicle).
    pub assist_enabled: bool,
}

impl PilotDemand {
    /// Flying on `v_in_mps` (world frame) from `source`.
    pub fn flying(v_in_mps: Vector3<f64>, yaw_rate_rps: f64, source: CommandSource, assist_enabled: bool) -> Self {
        Self {
            demand: Demand::Assisted(v_in_mps),
            yaw_rate_rps,
            source,
            stick: None,
            phase: Phase::Flying,
            assist_enabled,
        }
    }

    /// What a logged cycle's pilot asked.
    pub fn logged(input: &InputJson, reference: &ReferenceJson) -> Self {
        Self {
            demand: Demand::of_phase(reference.phase, vector(&input.v_in)),
            yaw_rate_rps: input.yaw_rate_rps,
            source: input.source,
            stick: input.stick,
            phase: reference.phase,
            assist_enabled: reference.assist_enabled,
        }
    }
}

/// The nearest sensed point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Gap from the vehicle's surface.
    pub distance_m: f64,
    /// Time to contact at the present closing speed, if closing.
    pub time_to_contact_s: Option<f64>,
}

/// What one cycle decided.
#[derive(Debug, Clone)]
pub struct CycleOutcome {
    /// The command for the link.
    pub command: VehicleCommand,
    /// Velocity or angle mode.
    pub mode: CommandMode,
    /// `V_in`, world frame.
    pub command_mps: Vector3<f64>,
    /// What went into the assist.
    pub assist_in: Command,
    /// The velocity sent, or its equivalent in angle mode.
    pub reference_mps: Vector3<f64>,
    /// The assist's output.
    pub output: AssistOutput,
    /// Wall time of this cycle's assist work, microseconds: the scan work if a scan came this
    /// cycle (the hazard memory's insertion) plus the cycle work (the memory's points and the
    /// step). The split is in `output.scan_us` and `output.cycle_us`.
    pub step_us: f64,
    /// The nearest point fed to the assist.
    pub nearest: Option<Nearest>,
    /// The vertical rangefinders' readings fed to the assist ([`Link::ranges`]).
    pub ranges: VerticalRanges,
    /// How much the assist overrides the stick, 0 to 1.
    pub intervention: f64,
}

/// One flown cycle, for the driver's telemetry and tallies.
#[derive(Debug)]
pub struct Flown {
    /// The state the cycle read.
    pub state: VehicleState,
    /// What the pilot asked.
    pub pilot: PilotDemand,
    /// What the cycle decided.
    pub outcome: CycleOutcome,
    /// The scan that came this cycle (it is the held one now).
    pub scan: Option<Arc<Scan>>,
    /// The link's report.
    pub link: LinkStatus,
    /// The simulator's truth.
    pub truth: Option<Truth>,
    /// The link refused the command.
    pub command_error: Option<LinkError>,
}

/// How much the assist overrides the stick, 0 to 1: `|V_ref - V_in| / |V_in|`, zero with the
/// assist off or the stick under 5 cm/s.
pub fn intervention(assist_enabled: bool, v_in: &Vector3<f64>, v_ref: &Vector3<f64>) -> f64 {
    if assist_enabled && v_in.norm() > 0.05 {
        ((v_ref - v_in).norm() / v_in.norm()).min(1.0)
    } else {
        0.0
    }
}

/// The point nearest the vehicle.
pub fn nearest_of(points: &[ObstaclePoint]) -> Option<ObstaclePoint> {
    points.iter().min_by(|a, b| a.offset_m.norm_squared().total_cmp(&b.offset_m.norm_squared())).copied()
}

/// The nearest point's gap from the vehicle's surface and the time to contact.
pub fn nearest(p: &ObstaclePoint, velocity: &Vector3<f64>, radius_m: f64) -> Nearest {
    let d = p.offset_m.norm();
    let n = p.offset_m / d.max(1e-9);
    let closing = (velocity - p.velocity_mps.unwrap_or_default()).dot(&n);
    let distance_m = d - radius_m;
    Nearest { distance_m, time_to_contact_s: (closing > 0.05).then(|| distance_m.max(0.0) / closing) }
}

/// The cycle's state: the assist, the held scan, the hazard memory, and the points buffer.
pub struct FlightCycle {
    assist: Box<dyn Avoidance>,
    config: AssistConfig,
    angle: Option<AngleMode>,
    radius_m: f64,
    held: HeldScan,
    memory: Option<HazardMemory>,
    last_read: Option<assist::Region>,
    scan_us: Option<f64>,
    points: Vec<ObstaclePoint>,
    preparer: Option<ScanPreparer>,
    /// A digest the memory finished with, to make the next scan's in (no thread prepares).
    spare_digest: Option<ScanDigest>,
}

impl FlightCycle {
    /// A cycle with the assist built from `config` (its `hazard_memory` starts an empty memory), for a
    /// vehicle of `radius_m`, in angle mode when `angle` is given.
    pub fn new(config: AssistConfig, radius_m: f64, angle: Option<AngleMode>) -> Result<Self, AssistError> {
        let mut cycle = Self {
            assist: assist::build_avoidance(config.clone())?,
            config: AssistConfig::default(),
            angle,
            radius_m,
            held: HeldScan::default(),
            memory: None,
            last_read: None,
            scan_us: None,
            points: Vec::new(),
            preparer: None,
            spare_digest: None,
        };
        cycle.adopt(config);
        Ok(cycle)
    }

    /// Rebuilds the assist with new settings; on an error the old ones stay. The memory survives
    /// a change of other settings (a new voxel size empties it).
    pub fn reconfigure(&mut self, config: AssistConfig) -> Result<(), AssistError> {
        self.assist = assist::build_avoidance(config.clone())?;
        self.adopt(config);
        Ok(())
    }

    fn adopt(&mut self, config: AssistConfig) {
        let settings = MemorySettings::of(&config);
        match (&mut self.memory, config.hazard_memory) {
            (Some(m), true) => m.set_settings(settings),
            (None, true) => self.memory = Some(HazardMemory::new(settings)),
            (_, false) => self.memory = None,
        }
        if let Some(a) = &mut self.angle {
            a.per_mps = config.angle_per_mps;
        }
        self.config = config;
    }

    /// The assist's settings.
    pub fn config(&self) -> &AssistConfig {
        &self.config
    }

    /// How far the vehicle may still climb before it is within the assist's stop distance
    /// (`R_U + d_s`) of the ceiling `ranges` read, while the assist keeps a ceiling
    /// (`overhead_ceiling`); what the take-off, which goes around the assist, keeps to.
    pub fn headroom_m(&self, ranges: &VerticalRanges) -> Option<f64> {
        let stop_m = self.config.stop_distance_m();
        ranges.guarded(&self.config).ceiling_m.map(|c| (c - stop_m).max(0.0))
    }

    /// The settings as the log keeps them.
    pub fn settings(&self) -> ConfigJson {
        ConfigJson { config: self.config.clone(), angle: self.angle }
    }

    /// Velocity or angle mode.
    pub fn mode(&self) -> CommandMode {
        if self.angle.is_some() {
            CommandMode::Angle
        } else {
            CommandMode::Velocity
        }
    }

    /// From now on [`FlightCycle::fly`] prepares the link's scans on a thread of its own
    /// ([`super::prepare`]) and takes each when it is ready, in a later cycle; until then a scan
    /// is prepared in the cycle that takes it.
    pub fn prepare_off_thread(&mut self) -> std::io::Result<()> {
        if self.preparer.is_none() {
            self.preparer = Some(ScanPreparer::spawn()?);
        }
        Ok(())
    }

    /// Scans dropped because the preparing thread was still busy with earlier ones.
    pub fn scans_dropped(&self) -> u64 {
        self.preparer.as_ref().map_or(0, ScanPreparer::dropped)
    }

    /// Takes a new scan, prepared here (see [`FlightCycle::adopt_scan`]).
    pub fn receive(&mut self, scan: &Scan) {
        let spare = self.spare_digest.take();
        let prepared = PreparedScan::new(scan, self.memory.as_ref().map(HazardMemory::settings), spare);
        drop(self.adopt_scan(prepared));
    }

    /// Takes a prepared scan: held in the world frame, and begun by the hazard memory (the
    /// digest's and the beginning's time are scan work; a digest made for other settings is made
    /// again); its static returns go in over this and the next cycles' decisions, at most
    /// [`MEMORY_SLICE_UNITS`] a cycle.
    /// Returns the scan held until now, for the caller to free where it likes.
    pub fn adopt_scan(&mut self, prepared: PreparedScan) -> HeldScan {
        let last = std::mem::replace(&mut self.held, prepared.held);
        if let Some(memory) = &mut self.memory {
            let t0 = Instant::now();
            let digest = match prepared.digest {
                Some(d) if d.fits(memory.settings()) => d,
                other => self.held.digest(memory.settings(), other),
            };
            memory.begin_digest(digest);
            *self.scan_us.get_or_insert(0.0) += prepared.digest_us + t0.elapsed().as_secs_f64() * 1e6;
        }
        last
    }

    /// The hazard memory, when the assist flies on it.
    pub fn memory(&self) -> Option<&HazardMemory> {
        self.memory.as_ref()
    }

    /// The held scan.
    pub fn held(&self) -> &HeldScan {
        &self.held
    }

    /// The points the last decision fed the assist (offsets from the vehicle, world axes).
    pub fn points(&self) -> &[ObstaclePoint] {
        &self.points
    }

    /// Decides one cycle for the vehicle in `state`, its vertical rangefinders reading
    /// `ranges`, and the pilot's demand.
    pub fn decide(&mut self, state: &VehicleState, ranges: VerticalRanges, pilot: &PilotDemand) -> CycleOutcome {
        if let Some(memory) = &mut self.memory {
            let t = Instant::now();
            if memory.advance(MEMORY_SLICE_UNITS) {
                *self.scan_us.get_or_insert(0.0) += t.elapsed().as_secs_f64() * 1e6;
            }
        }
        let t0 = Instant::now();
        let command_mps = pilot.demand.velocity_mps();
        let assist_in = match self.angle {
            Some(a) => Command::Angle(a.angle_in(&command_mps)),
            None => Command::Velocity(command_mps),
        };
        let mut input = AssistInput {
            command: assist_in,
            vehicle_velocity_mps: state.velocity_mps,
            points: &[],
            scan: self.held.view(state),
            spread_m: 0.0,
            ranges,
        };
        let (mut output, nearest_point) = match &mut self.memory {
            Some(memory) => assist::step_on_memory(
                self.assist.as_mut(),
                memory,
                &input,
                &state.position_m,
                state.time_s,
                &mut self.points,
                &mut self.last_read,
            ),
            None => {
                self.held.offsets_into(state, &mut self.points);
                input.points = &self.points;
                (self.assist.step(&input), nearest_of(&self.points))
            }
        };
        output.cycle_us = t0.elapsed().as_secs_f64() * 1e6;
        output.scan_us = self.scan_us.take();
        output.memory = self.memory.as_ref().map(HazardMemory::stats);
        let step_us = output.cycle_us + output.scan_us.unwrap_or(0.0);
        let yaw_rate_rps = pilot.yaw_rate_rps;
        let (command, reference_mps) = match pilot.demand {
            Demand::Emergency => (VehicleCommand::Emergency, Vector3::zeros()),
            Demand::MotorsOff => (VehicleCommand::MotorsOff, Vector3::zeros()),
            // The take-off and landing go to and from the ground the assist would hold the
            // vehicle off, without turning.
            Demand::Direct(v) => (VehicleCommand::Velocity { velocity_mps: v, yaw_rate_rps: 0.0 }, v),
            Demand::Assisted(v) => match self.angle {
                Some(a) => {
                    let (a_ref, brake) = if pilot.assist_enabled {
                        (output.reference, output.velocity_override)
                    } else {
                        (a.angle_in(&v), None)
                    };
                    a.command(&a_ref, brake, state, yaw_rate_rps)
                }
                None => {
                    let r = if pilot.assist_enabled { output.reference } else { v };
                    (VehicleCommand::Velocity { velocity_mps: r, yaw_rate_rps }, r)
                }
            },
        };
        CycleOutcome {
            command,
            mode: self.mode(),
            command_mps,
            assist_in,
            reference_mps,
            nearest: nearest_point.map(|p| nearest(&p, &state.velocity_mps, self.radius_m)),
            ranges,
            intervention: intervention(pilot.assist_enabled, &command_mps, &reference_mps),
            output,
            step_us,
        }
    }

    /// One whole cycle on `link` for `period_s` (see the module's doc); `pilot` gives the
    /// demand for the state read and the climb left below the ceiling ([`Self::headroom_m`]).
    /// A refused command is handed back in [`Flown`], for the driver to report.
    pub fn fly(
        &mut self,
        link: &mut dyn Link,
        period_s: f64,
        pilot: impl FnOnce(&VehicleState, Option<f64>) -> PilotDemand,
        sink: Option<&dyn CycleSink>,
    ) -> Flown {
        let state = link.state();
        let ranges = link.ranges();
        let taken = link.take_scan().map(Arc::new);
        let mut adopted = Vec::new();
        match &mut self.preparer {
            None => {
                if let Some(scan) = taken {
                    self.receive(&scan);
                    adopted.push(scan);
                }
            }
            Some(preparer) => {
                if let Some(scan) = taken {
                    preparer.submit(scan, self.memory.as_ref().map(|m| *m.settings()));
                }
                while let Some((scan, prepared)) = self.preparer.as_mut().and_then(ScanPreparer::take) {
                    let last = self.adopt_scan(prepared);
                    if let Some(p) = &self.preparer {
                        p.discard(Box::new(last));
                    }
                    adopted.push(scan);
                }
            }
        }
        // Recorded in the cycle that took them, so what-if takes them there too.
        if let Some(s) = sink {
            for scan in &adopted {
                s.scan(ScanRecord { received_s: state.time_s, scan: Arc::clone(scan) });
            }
        }
        let scan = adopted.pop();
        let pilot = pilot(&state, self.headroom_m(&ranges));
        let outcome = self.decide(&state, ranges, &pilot);
        // The memory's spent digests go back to whoever makes the next ones, to be made again
        // in their buffers: the preparing thread, or this cycle.
        if let Some(memory) = &mut self.memory {
            for digest in memory.take_finished() {
                match &self.preparer {
                    Some(p) => p.recycle(digest),
                    None => self.spare_digest = Some(digest),
                }
            }
        }
        let (status, truth) = (link.status(), link.truth());
        if let Some(s) = sink {
            s.cycle(CycleRecord::new(&state, &pilot, &outcome, status, truth));
        }
        let command_error = link.command(&outcome.command, period_s).err();
        Flown { state, pilot, outcome, scan, link: status, truth, command_error }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, UnitQuaternion};

    fn state() -> VehicleState {
        VehicleState {
            time_s: 0.0,
            position_m: Point3::new(0.0, 0.0, 1.5),
            attitude: UnitQuaternion::identity(),
            velocity_mps: Vector3::zeros(),
        }
    }

    #[test]
    fn nearest_gap_and_time_to_contact() {
        let points =
            [ObstaclePoint::fixed(Vector3::new(3.0, 0.0, 0.0)), ObstaclePoint::fixed(Vector3::new(0.0, 2.0, 0.0))];
        let p = nearest_of(&points).unwrap();
        let n = nearest(&p, &Vector3::new(0.0, 1.0, 0.0), 0.5);
        assert!((n.distance_m - 1.5).abs() < 1e-12);
        assert!((n.time_to_contact_s.unwrap() - 1.5).abs() < 1e-12);
        let away = nearest(&p, &Vector3::new(0.0, -1.0, 0.0), 0.5);
        assert_eq!(away.time_to_contact_s, None);
        assert!(nearest_of(&[]).is_none());
    }

    #[test]
    fn the_demand_picks_the_reference() {
        let mut c = FlightCycle::new(AssistConfig::default(), 0.35, None).unwrap();
        let v = Vector3::new(1.0, 0.0, 0.0);
        let flying =
            c.decide(&state(), VerticalRanges::default(), &PilotDemand::flying(v, 0.2, CommandSource::Stick, true));
        assert_eq!(flying.command, VehicleCommand::Velocity { velocity_mps: flying.reference_mps, yaw_rate_rps: 0.2 });
        assert!((flying.reference_mps - v).norm() < 1e-9, "nothing sensed: the stick flies");
        let direct = PilotDemand { demand: Demand::Direct(Vector3::z()), phase: Phase::TakingOff, ..flying_demand() };
        let out = c.decide(&state(), VerticalRanges::default(), &direct);
        assert_eq!(out.command, VehicleCommand::Velocity { velocity_mps: Vector3::z(), yaw_rate_rps: 0.0 });
        let stop = PilotDemand { demand: Demand::Emergency, phase: Phase::Emergency, ..flying_demand() };
        assert_eq!(c.decide(&state(), VerticalRanges::default(), &stop).command, VehicleCommand::Emergency);
        let off = PilotDemand { demand: Demand::MotorsOff, phase: Phase::Landed, ..flying_demand() };
        assert_eq!(c.decide(&state(), VerticalRanges::default(), &off).command, VehicleCommand::MotorsOff);
    }

    fn flying_demand() -> PilotDemand {
        PilotDemand::flying(Vector3::zeros(), 0.0, CommandSource::Script, true)
    }

    #[test]
    fn the_memory_is_switched_with_the_settings() {
        let mut c = FlightCycle::new(AssistConfig::default(), 0.35, None).unwrap();
        assert!(c.memory().is_some(), "on by default");
        c.reconfigure(AssistConfig { hazard_memory: false, ..AssistConfig::default() }).unwrap();
        assert!(c.memory().is_none());
        let bad = AssistConfig { safety_distance_m: -1.0, ..AssistConfig::default() };
        assert!(c.reconfigure(bad).is_err());
        assert!(!c.config().hazard_memory, "a refused change keeps the old settings");
    }
}
