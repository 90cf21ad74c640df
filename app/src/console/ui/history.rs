//! What the console remembers between telemetry messages: the last 20 s of `V_in`, `V_ref` and
//! `v_r` for the plots, the flown path, and the recent scans with their arrival times for the
//! point cloud's decay.

use std::collections::VecDeque;
use std::sync::Arc;

use nalgebra::{Point3, Vector3};

use crate::flight::held::WorldScan;

/// Seconds of plot history.
pub const PLOT_WINDOW_S: f64 = 20.0;
/// Path samples kept (at 10 Hz: about 30 minutes).
const PATH_CAPACITY: usize = 18_000;
/// The most points the decaying cloud holds (about 100 MB): past it the oldest scans go first,
/// whatever the decay time says (the newest always stays).
pub const MAX_CLOUD_POINTS: usize = 4_000_000;

/// One plotted instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotSample {
    /// Vehicle clock.
    pub time_s: f64,
    /// `V_in`.
    pub command_mps: Vector3<f64>,
    /// `V_ref`.
    pub reference_mps: Vector3<f64>,
    /// `v_r`.
    pub velocity_mps: Vector3<f64>,
    /// Replay with changed settings: the re-run `V_ref`.
    pub what_if_mps: Option<Vector3<f64>>,
}

/// The remembered series.
#[derive(Debug, Clone, Default)]
pub struct History {
    /// The plot window.
    pub samples: VecDeque<PlotSample>,
    /// The flown path.
    pub path: VecDeque<Point3<f64>>,
    /// Recent scans, newest last, with their time.
    pub scans: VecDeque<(f64, Arc<WorldScan>)>,
    cloud_points: usize,
}

impl History {
    /// Adds a sample and drops what fell out of the window.
    pub fn push(&mut self, sample: PlotSample) {
        let t = sample.time_s;
        if self.samples.back().is_some_and(|last| last.time_s > t) {
            self.samples.clear();
        }
        self.samples.push_back(sample);
        while self.samples.front().is_some_and(|s| s.time_s < t - PLOT_WINDOW_S) {
            self.samples.pop_front();
        }
    }

    /// Extends the path when the vehicle moved more than 5 cm.
    pub fn visit(&mut self, p: Point3<f64>) {
        if self.path.back().is_none_or(|last| (last - p).norm() > 0.05) {
            self.path.push_back(p);
            if self.path.len() > PATH_CAPACITY {
                self.path.pop_front();
            }
        }
    }

    /// Adds a scan and forgets those older than `decay_s`, and the oldest past
    /// [`MAX_CLOUD_POINTS`].
    pub fn scan(&mut self, time_s: f64, scan: Arc<WorldScan>, decay_s: f64) {
        self.cloud_points += scan.points.len();
        self.scans.push_back((time_s, scan));
        self.forget(time_s, decay_s);
        while self.scans.len() > 1 && self.cloud_points > MAX_CLOUD_POINTS {
            self.pop_scan();
        }
    }

    /// Points in the remembered scans.
    pub fn cloud_points(&self) -> usize {
        self.cloud_points
    }

    fn pop_scan(&mut self) {
        if let Some((_, s)) = self.scans.pop_front() {
            self.cloud_points -= s.points.len();
        }
    }

    /// Forgets scans older than `decay_s` (always keeping the newest).
    pub fn forget(&mut self, now_s: f64, decay_s: f64) {
        while self.scans.len() > 1 && self.scans.front().is_some_and(|(t, _)| *t < now_s - decay_s) {
            self.pop_scan();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64) -> PlotSample {
        PlotSample {
            time_s: t,
            command_mps: Vector3::zeros(),
            reference_mps: Vector3::zeros(),
            velocity_mps: Vector3::zeros(),
            what_if_mps: None,
        }
    }

    #[test]
    fn the_window_slides_and_the_path_thins() {
        let mut h = History::default();
        for i in 0..3000 {
            h.push(sample(i as f64 * 0.01));
            h.visit(Point3::new(i as f64 * 0.001, 0.0, 0.0));
        }
        assert!((h.samples.front().unwrap().time_s - (29.99 - PLOT_WINDOW_S)).abs() < 0.011);
        assert!(h.path.len() < 100, "1 mm steps are thinned to 5 cm: {}", h.path.len());
    }

    #[test]
    fn scans_decay_but_the_newest_stays() {
        let mut h = History::default();
        for i in 0..10 {
            h.scan(
                i as f64 * 0.1,
                Arc::new(WorldScan { origin_m: Point3::origin(), points: vec![Point3::origin()] }),
                0.25,
            );
        }
        assert_eq!(h.scans.len(), 3);
        h.forget(100.0, 0.25);
        assert_eq!(h.scans.len(), 1);
    }

    #[test]
    fn the_cloud_holds_at_most_its_points_oldest_first() {
        let mut h = History::default();
        let big =
            || Arc::new(WorldScan { origin_m: Point3::origin(), points: vec![Point3::origin(); MAX_CLOUD_POINTS / 3] });
        for i in 0..10 {
            h.scan(i as f64 * 0.01, big(), 100.0);
        }
        assert_eq!(h.scans.len(), 3, "the decay alone would keep all ten");
        assert_eq!(h.cloud_points(), 3 * (MAX_CLOUD_POINTS / 3));
        assert!((h.scans.front().unwrap().0 - 0.07).abs() < 1e-9, "the newest three stay");
        h.forget(1000.0, 100.0);
        assert_eq!(h.cloud_points(), MAX_CLOUD_POINTS / 3);
    }
}
