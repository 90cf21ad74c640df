//! The simulated 3-D range sensor of `spec/scenes.md`: a grid of rays over the horizontal and
//! vertical fields of view, fixed to the body, cast against the world at the scan rate.
//!
//! Ray directions are laid out once, at the centres of equal angular cells (so a full 360°
//! field has no duplicate seam ray and a 180° field no rays stacked on the poles). Each scan
//! adds Gaussian range noise from a seeded generator and is held back for `latency_s` before
//! delivery, so a given seed always yields the same scans. With `interleave` each scan turns
//! the whole grid about the body's z axis by a further golden-ratio fraction of the horizontal
//! spacing (mod one spacing): the offsets of successive scans never repeat and fill the gaps
//! evenly, so a pole thinner than the spacing is hit within a few scans rather than never.
//!
//! A sensor casts where it is told: inline, at the capture (deterministic timing, for the
//! headless runner and the tests), or on a thread of its own ([`RangeSensor::on_thread`]), as
//! a real sensor delivers asynchronously: the control loop that drives the simulator then only
//! hands over the pose of each capture and picks up finished scans, so a dense sensor costs it
//! nothing. A threaded scan is delivered at its latency or when its cast finishes, whichever is
//! later; a capture that falls due while two casts are still unfinished is skipped and counted,
//! as a real sensor drops frames it cannot process. The scans themselves (rays, noise, order)
//! are the same either way.

use std::collections::VecDeque;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::sync::{Arc, Mutex, PoisonError};

use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::frame::{Scan, ScanPoint};
use crate::scene::Sensor;
use crate::sim::world::World;

/// Casts the unfinished by a threaded sensor may have before a due capture is skipped.
const MAX_IN_FLIGHT: usize = 2;

/// One capture: when, from where, and the grid's turn about body z.
#[derive(Debug, Clone, Copy)]
struct Capture {
    t_s: f64,
    position: Point3<f64>,
    attitude: UnitQuaternion<f64>,
    turn: UnitQuaternion<f64>,
}

/// What turns a capture into a scan: the world, the rays and the noise.
#[derive(Debug, Clone)]
struct Caster {
    world: Arc<World>,
    directions_body: Arc<[Vector3<f64>]>,
    range_m: f64,
    rng: ChaCha8Rng,
    noise: Option<Normal<f64>>,
}

impl Caster {
    fn cast(&mut self, c: &Capture) -> Scan {
        let at = self.world.at(c.t_s);
        let mut rays = at.rays_from(&c.position, self.range_m);
        let mut points = Vec::with_capacity(self.directions_body.len());
        for dir_grid in self.directions_body.iter() {
            let dir_body = c.turn * dir_grid;
            let dir_world = c.attitude * dir_body;
            let Some(hit) = rays.cast(&dir_world) else { continue };
            let noisy = match &self.noise {
                Some(n) => (hit.distance_m + n.sample(&mut self.rng)).max(0.0),
                None => hit.distance_m,
            };
            points.push(ScanPoint {
                position_body_m: dir_body * noisy,
                velocity_world_mps: hit.velocity_mps,
                object_id: hit.obstacle.map(|i| i as u32),
            });
        }
        Scan {
            capture_time_s: c.t_s,
            world_from_body_position_m: c.position,
            world_from_body_rotation: c.attitude,
            points,
        }
    }
}

/// A caster on its own thread: captures go in, scans come back in order. Dropping it closes
/// the capture queue, which ends the thread after its current cast (nobody waits for it).
#[derive(Debug)]
struct CastThread {
    captures: SyncSender<Capture>,
    // Behind a lock only so that a sensor is `Sync` (an emulated drone is shared by its server's
    // tasks); one thread ever takes it, so it is never contended.
    scans: Mutex<Receiver<Scan>>,
    in_flight: usize,
}

#[derive(Debug)]
enum Casting {
    Inline(Box<Caster>),
    Thread(CastThread),
}

/// The sensor with its pending (captured, not yet delivered) scans.
#[derive(Debug)]
pub struct RangeSensor {
    config: Sensor,
    directions_body: Arc<[Vector3<f64>]>,
    period_s: f64,
    next_capture_s: f64,
    scans_captured: u64,
    scans_skipped: u64,
    pending: VecDeque<Scan>,
    max_pending: usize,
    casting: Casting,
}

fn cell_centres(fov_deg: f64, count: u32) -> impl Iterator<Item = f64> {
    let fov = fov_deg.to_radians();
    (0..count).map(move |i| -fov / 2.0 + (i as f64 + 0.5) * fov / count as f64)
}

impl RangeSensor {
    /// A sensor per the scene's `[sensor]` table over `world`, casting inline; `seed` drives
    /// its noise.
    pub fn new(config: &Sensor, seed: u64, world: Arc<World>) -> Self {
        let mut directions = Vec::with_capacity((config.horizontal_rays * config.vertical_rays) as usize);
        for elevation in cell_centres(config.vertical_fov_deg, config.vertical_rays) {
            for azimuth in cell_centres(config.horizontal_fov_deg, config.horizontal_rays) {
                let (se, ce) = elevation.sin_cos();
                let (sa, ca) = azimuth.sin_cos();
                directions.push(Vector3::new(ce * ca, ce * sa, se));
            }
        }
        let directions_body: Arc<[Vector3<f64>]> = directions.into();
        let noise = (config.noise_std_m > 0.0).then(|| Normal::new(0.0, config.noise_std_m)).and_then(Result::ok);
        let caster = Caster {
            world,
            directions_body: Arc::clone(&directions_body),
            range_m: config.range_m,
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise,
        };
        Self {
            config: config.clone(),
            directions_body,
            period_s: 1.0 / config.rate_hz,
            next_capture_s: 0.0,
            scans_captured: 0,
            scans_skipped: 0,
            pending: VecDeque::new(),
            // Those still inside the latency, plus the newest delivered.
            max_pending: (config.latency_s * config.rate_hz).ceil() as usize + 2,
            casting: Casting::Inline(Box::new(caster)),
        }
    }

    /// The same sensor casting on a thread of its own (see the module's doc).
    pub fn on_thread(mut self) -> std::io::Result<Self> {
        let Casting::Inline(caster) = self.casting else { return Ok(self) };
        let mut caster = *caster;
        let (captures, captures_rx) = sync_channel::<Capture>(MAX_IN_FLIGHT);
        let (scans_tx, scans) = sync_channel::<Scan>(MAX_IN_FLIGHT);
        let (started_tx, started) = sync_channel::<std::io::Result<()>>(1);
        std::thread::Builder::new().name("sensor".into()).spawn(move || {
            // The sensor stands in for hardware: it must not take the control loop's CPU.
            let background = crate::background::run_in_background();
            let ok = background.is_ok();
            if started_tx.send(background).is_err() || !ok {
                return;
            }
            for capture in captures_rx {
                // The sensor went away: nobody wants the scan.
                if scans_tx.send(caster.cast(&capture)).is_err() {
                    return;
                }
            }
        })?;
        started.recv().map_err(|_| std::io::Error::other("the sensor thread stopped at its start"))??;
        self.casting = Casting::Thread(CastThread { captures, scans: Mutex::new(scans), in_flight: 0 });
        Ok(self)
    }

    /// Unit ray directions in the body frame.
    pub fn directions_body(&self) -> &[Vector3<f64>] {
        &self.directions_body
    }

    /// Captures due but skipped because the cast thread was still busy with two.
    pub fn scans_skipped(&self) -> u64 {
        self.scans_skipped
    }

    /// Captures a scan if one is due at `t_s`, with the vehicle at `position` and `attitude`
    /// (`world_from_body`).
    pub fn capture_if_due(&mut self, t_s: f64, position: &Point3<f64>, attitude: &UnitQuaternion<f64>) {
        if t_s + 1e-9 < self.next_capture_s {
            return;
        }
        self.next_capture_s += self.period_s;
        if let Casting::Thread(thread) = &self.casting {
            if thread.in_flight >= MAX_IN_FLIGHT {
                self.scans_skipped += 1;
                return;
            }
        }
        let capture = Capture { t_s, position: *position, attitude: *attitude, turn: self.next_azimuth_offset() };
        match &mut self.casting {
            Casting::Inline(caster) => {
                let scan = caster.cast(&capture);
                Self::hold_in(&mut self.pending, self.max_pending, scan);
            }
            Casting::Thread(thread) => match thread.captures.try_send(capture) {
                Ok(()) => thread.in_flight += 1,
                // Full cannot happen below MAX_IN_FLIGHT; a dead thread casts no more.
                Err(_) => self.scans_skipped += 1,
            },
        }
    }

    /// The turn about body z of the next scan's grid: zero unless interleaved.
    fn next_azimuth_offset(&mut self) -> UnitQuaternion<f64> {
        let k = self.scans_captured;
        self.scans_captured += 1;
        if !self.config.interleave {
            return UnitQuaternion::identity();
        }
        const GOLDEN_FRACTION: f64 = 0.618_033_988_749_894_9;
        let spacing = self.config.horizontal_fov_deg.to_radians() / f64::from(self.config.horizontal_rays);
        let fraction = (k as f64 * GOLDEN_FRACTION).fract();
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (fraction - 0.5) * spacing)
    }

    /// Holds a captured scan until its latency passes. Nobody may be taking the scans (a simulator whose driver ignores them): past the most
    /// that can be waiting out the latency, the oldest goes, as [`RangeSensor::deliver`] would
    /// have dropped it anyway.
    fn hold_in(pending: &mut VecDeque<Scan>, max_pending: usize, scan: Scan) {
        if pending.len() >= max_pending {
            pending.pop_front();
        }
        pending.push_back(scan);
    }

    /// The newest scan whose latency has elapsed by `t_s` (and, on a thread, whose cast has
    /// finished), dropping older delivered ones.
    pub fn deliver(&mut self, t_s: f64) -> Option<Scan> {
        if let Casting::Thread(thread) = &mut self.casting {
            let scans = thread.scans.get_mut().unwrap_or_else(PoisonError::into_inner);
            loop {
                match scans.try_recv() {
                    Ok(scan) => {
                        thread.in_flight -= 1;
                        Self::hold_in(&mut self.pending, self.max_pending, scan);
                    }
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        thread.in_flight = 0;
                        break;
                    }
                }
            }
        }
        let mut newest = None;
        while self.pending.front().is_some_and(|s| s.capture_time_s + self.config.latency_s <= t_s + 1e-9) {
            newest = self.pending.pop_front();
        }
        newest
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Motion, Obstacle, ShapeKind};

    fn wall_world() -> Arc<World> {
        let wall = Obstacle {
            shape: ShapeKind::Box,
            center: [3.0, 0.0, 1.5],
            size: [0.2, 10.0, 4.0],
            rotation_deg: [0.0; 3],
            motion: Motion::None,
        };
        Arc::new(World::new(&[wall], true))
    }

    /// One inline scan now, ignoring the rate.
    fn capture(s: &mut RangeSensor, t_s: f64, position: &Point3<f64>) -> Scan {
        let turn = s.next_azimuth_offset();
        let Casting::Inline(caster) = &mut s.casting else { panic!("the test sensors cast inline") };
        caster.cast(&Capture { t_s, position: *position, attitude: UnitQuaternion::identity(), turn })
    }

    #[test]
    fn ray_grid_matches_the_config() {
        let s =
            RangeSensor::new(&Sensor { horizontal_rays: 8, vertical_rays: 4, ..Default::default() }, 0, wall_world());
        assert_eq!(s.directions_body().len(), 32);
        assert!(s.directions_body().iter().all(|d| (d.norm() - 1.0).abs() < 1e-12));
        // No ray points straight up or down with a 180° vertical field.
        assert!(s.directions_body().iter().all(|d| d.z.abs() < 0.99));
    }

    #[test]
    fn scan_sees_the_wall_at_its_distance_and_noise_is_seeded() {
        let config = Sensor { horizontal_rays: 36, vertical_rays: 9, noise_std_m: 0.02, ..Default::default() };
        let pos = Point3::new(0.0, 0.0, 1.5);
        let mut a = RangeSensor::new(&config, 7, wall_world());
        let mut b = RangeSensor::new(&config, 7, wall_world());
        let sa = capture(&mut a, 0.0, &pos);
        let sb = capture(&mut b, 0.0, &pos);
        assert_eq!(sa.points, sb.points);
        let ahead = sa
            .points
            .iter()
            .filter(|p| p.object_id == Some(0))
            .map(|p| p.position_body_m.x)
            .fold(f64::INFINITY, f64::min);
        assert!((ahead - 2.9).abs() < 0.1, "{ahead}");
        assert!(sa.points.iter().any(|p| p.object_id.is_none()), "the ground is sensed");
    }

    #[test]
    fn latency_holds_scans_back() {
        let config =
            Sensor { horizontal_rays: 4, vertical_rays: 2, rate_hz: 10.0, latency_s: 0.15, ..Default::default() };
        let mut s = RangeSensor::new(&config, 0, wall_world());
        let pos = Point3::new(0.0, 0.0, 1.5);
        let mut delivered = Vec::new();
        for k in 0..40 {
            let t = k as f64 * 0.01;
            s.capture_if_due(t, &pos, &UnitQuaternion::identity());
            if let Some(scan) = s.deliver(t) {
                delivered.push((t, scan.capture_time_s));
            }
        }
        assert_eq!(delivered.first().map(|d| (d.0 * 100.0).round() / 100.0), Some(0.15));
        assert!(delivered.iter().all(|(t, c)| t - c >= 0.15 - 1e-9 && t - c < 0.16));
        assert_eq!(delivered.len(), 3);
    }

    #[test]
    fn an_interleaved_grid_hits_a_pole_between_the_fixed_rays() {
        // 180 rays over 360 degrees lie at odd degrees; a 6 cm pole dead ahead at 4 m spans
        // +-0.43 degrees and falls between them.
        let pole = Obstacle {
            shape: ShapeKind::Cylinder,
            center: [4.0, 0.0, 1.5],
            size: [0.03, 0.0, 4.0],
            rotation_deg: [0.0; 3],
            motion: Motion::None,
        };
        let world = Arc::new(World::new(&[pole], false));
        let hits = |interleave: bool| {
            let config = Sensor { horizontal_rays: 180, vertical_rays: 9, interleave, ..Default::default() };
            let mut s = RangeSensor::new(&config, 0, Arc::clone(&world));
            let pos = Point3::new(0.0, 0.0, 1.5);
            (0..20).filter(|_| !capture(&mut s, 0.0, &pos).points.is_empty()).count()
        };
        assert_eq!(hits(false), 0);
        let interleaved = hits(true);
        // The pole covers 43% of the spacing; golden-ratio offsets spread evenly over it.
        assert!((6..=11).contains(&interleaved), "{interleaved} of 20 scans");
    }

    #[test]
    fn a_threaded_sensor_delivers_the_same_scans_no_earlier_than_the_latency() {
        let config = Sensor {
            horizontal_rays: 90,
            vertical_rays: 30,
            rate_hz: 20.0,
            latency_s: 0.03,
            noise_std_m: 0.01,
            interleave: true,
            ..Default::default()
        };
        let mut inline = RangeSensor::new(&config, 3, wall_world());
        let mut threaded = RangeSensor::new(&config, 3, wall_world()).on_thread().unwrap();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for k in 0..100 {
            let t = k as f64 * 0.01;
            let pos = Point3::new(0.01 * k as f64, 0.0, 1.5);
            for (s, out) in [(&mut inline, &mut a), (&mut threaded, &mut b)] {
                s.capture_if_due(t, &pos, &UnitQuaternion::identity());
                if let Some(scan) = s.deliver(t) {
                    assert!(t - scan.capture_time_s >= 0.03 - 1e-9, "delivered early at {t}");
                    out.push(scan);
                }
            }
            // Give the cast thread its time, as a real control period would.
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        assert_eq!(threaded.scans_skipped(), 0);
        assert!(b.len() >= a.len() - 1 && a.len() >= 18, "{} inline, {} threaded", a.len(), b.len());
        for scan in &b {
            let same = a.iter().find(|s| s.capture_time_s == scan.capture_time_s).expect("the same capture times");
            assert_eq!(same.points, scan.points);
        }
    }

    #[test]
    fn a_busy_cast_thread_skips_captures_instead_of_queueing_them() {
        let config = Sensor { horizontal_rays: 720, vertical_rays: 360, rate_hz: 1000.0, ..Default::default() };
        let mut s = RangeSensor::new(&config, 0, wall_world()).on_thread().unwrap();
        let pos = Point3::new(0.0, 0.0, 1.5);
        // Ten captures due at once, far faster than a 260,000-ray cast.
        for k in 0..10 {
            s.capture_if_due(k as f64 * 0.001, &pos, &UnitQuaternion::identity());
        }
        assert_eq!(s.scans_skipped(), 10 - MAX_IN_FLIGHT as u64);
    }

    #[test]
    fn scans_nobody_takes_do_not_pile_up() {
        let config =
            Sensor { horizontal_rays: 4, vertical_rays: 2, rate_hz: 100.0, latency_s: 0.05, ..Default::default() };
        let mut s = RangeSensor::new(&config, 0, wall_world());
        let pos = Point3::new(0.0, 0.0, 1.5);
        for k in 0..1000 {
            s.capture_if_due(k as f64 * 0.01, &pos, &UnitQuaternion::identity());
        }
        assert_eq!(s.pending.len(), 7);
        // And the one delivered is still the newest due.
        let newest = s.deliver(9.99).unwrap();
        assert!((newest.capture_time_s - 9.94).abs() < 1e-9, "{}", newest.capture_time_s);
    }
}
