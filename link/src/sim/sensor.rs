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

use std::collections::VecDeque;

use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::frame::{Scan, ScanPoint};
use crate::scene::Sensor;
use crate::sim::world::World;

/// The sensor with its pending (captured, not yet delivered) scans.
#[derive(Debug, Clone)]
pub struct RangeSensor {
    config: Sensor,
    directions_body: Vec<Vector3<f64>>,
    period_s: f64,
    next_capture_s: f64,
    scans_captured: u64,
    pending: VecDeque<Scan>,
    rng: ChaCha8Rng,
    noise: Option<Normal<f64>>,
}

fn cell_centres(fov_deg: f64, count: u32) -> impl Iterator<Item = f64> {
    let fov = fov_deg.to_radians();
    (0..count).map(move |i| -fov / 2.0 + (i as f64 + 0.5) * fov / count as f64)
}

impl RangeSensor {
    /// A sensor per the scene's `[sensor]` table; `seed` drives its noise.
    pub fn new(config: &Sensor, seed: u64) -> Self {
        let mut directions_body = Vec::with_capacity((config.horizontal_rays * config.vertical_rays) as usize);
        for elevation in cell_centres(config.vertical_fov_deg, config.vertical_rays) {
            for azimuth in cell_centres(config.horizontal_fov_deg, config.horizontal_rays) {
                let (se, ce) = elevation.sin_cos();
                let (sa, ca) = azimuth.sin_cos();
                directions_body.push(Vector3::new(ce * ca, ce * sa, se));
            }
        }
        let noise = (config.noise_std_m > 0.0).then(|| Normal::new(0.0, config.noise_std_m)).and_then(Result::ok);
        Self {
            config: config.clone(),
            directions_body,
            period_s: 1.0 / config.rate_hz,
            next_capture_s: 0.0,
            scans_captured: 0,
            pending: VecDeque::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise,
        }
    }

    /// Unit ray directions in the body frame.
    pub fn directions_body(&self) -> &[Vector3<f64>] {
        &self.directions_body
    }

    /// Captures a scan if one is due at `t_s`, with the vehicle at `position` and `attitude`
    /// (`world_from_body`).
    pub fn capture_if_due(&mut self, world: &World, t_s: f64, position: &Point3<f64>, attitude: &UnitQuaternion<f64>) {
        if t_s + 1e-9 < self.next_capture_s {
            return;
        }
        self.next_capture_s += self.period_s;
        let scan = self.capture(world, t_s, position, attitude);
        self.pending.push_back(scan);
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

    /// One scan now, ignoring the rate.
    pub fn capture(&mut self, world: &World, t_s: f64, position: &Point3<f64>, attitude: &UnitQuaternion<f64>) -> Scan {
        let at = world.at(t_s);
        let range = self.config.range_m;
        let turn = self.next_azimuth_offset();
        let mut points = Vec::new();
        for dir_grid in &self.directions_body {
            let dir_body = turn * dir_grid;
            let dir_world = attitude * dir_body;
            let Some(hit) = at.cast(position, &dir_world, range) else { continue };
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
        Scan { capture_time_s: t_s, world_from_body_position_m: *position, world_from_body_rotation: *attitude, points }
    }

    /// The newest scan whose latency has elapsed by `t_s`, dropping older delivered ones.
    pub fn deliver(&mut self, t_s: f64) -> Option<Scan> {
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

    fn wall_world() -> World {
        let wall = Obstacle {
            shape: ShapeKind::Box,
            center: [3.0, 0.0, 1.5],
            size: [0.2, 10.0, 4.0],
            rotation_deg: [0.0; 3],
            motion: Motion::None,
        };
        World::new(&[wall], true)
    }

    #[test]
    fn ray_grid_matches_the_config() {
        let s = RangeSensor::new(&Sensor { horizontal_rays: 8, vertical_rays: 4, ..Default::default() }, 0);
        assert_eq!(s.directions_body().len(), 32);
        assert!(s.directions_body().iter().all(|d| (d.norm() - 1.0).abs() < 1e-12));
        // No ray points straight up or down with a 180° vertical field.
        assert!(s.directions_body().iter().all(|d| d.z.abs() < 0.99));
    }

    #[test]
    fn scan_sees_the_wall_at_its_distance_and_noise_is_seeded() {
        let config = Sensor { horizontal_rays: 36, vertical_rays: 9, noise_std_m: 0.02, ..Default::default() };
        let world = wall_world();
        let pos = Point3::new(0.0, 0.0, 1.5);
        let mut a = RangeSensor::new(&config, 7);
        let mut b = RangeSensor::new(&config, 7);
        let sa = a.capture(&world, 0.0, &pos, &UnitQuaternion::identity());
        let sb = b.capture(&world, 0.0, &pos, &UnitQuaternion::identity());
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
        let mut s = RangeSensor::new(&config, 0);
        let world = wall_world();
        let pos = Point3::new(0.0, 0.0, 1.5);
        let mut delivered = Vec::new();
        for k in 0..40 {
            let t = k as f64 * 0.01;
            s.capture_if_due(&world, t, &pos, &UnitQuaternion::identity());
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
        let world = World::new(&[pole], false);
        let hits = |interleave: bool| {
            let config = Sensor { horizontal_rays: 180, vertical_rays: 9, interleave, ..Default::default() };
            let mut s = RangeSensor::new(&config, 0);
            let pos = Point3::new(0.0, 0.0, 1.5);
            (0..20).filter(|_| !s.capture(&world, 0.0, &pos, &UnitQuaternion::identity()).points.is_empty()).count()
        };
        assert_eq!(hits(false), 0);
        let interleaved = hits(true);
        // The pole covers 43% of the spacing; golden-ratio offsets spread evenly over it.
        assert!((6..=11).contains(&interleaved), "{interleaved} of 20 scans");
    }
}
