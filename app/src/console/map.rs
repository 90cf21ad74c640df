//! The console's occupancy map on its own thread: the UI hands it each new scan (origin and
//! world points) through a bounded channel and takes back the occupied voxels to draw. Ray
//! casting a scan costs milliseconds, so neither the control loop nor the UI does it; a scan
//! that finds the channel full is dropped and counted, never waited for.

use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;

use assist::octree::{OccupancyOctree, OccupancyParams};
use nalgebra::Point3;
use render::scene::Voxel;

/// One scan in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldScan {
    /// Where the sensor was.
    pub origin_m: Point3<f64>,
    /// The returns.
    pub points: Vec<Point3<f64>>,
}

impl WorldScan {
    /// The points of a held scan, captured from `origin_m`.
    pub fn held(origin_m: Point3<f64>, held: &crate::held::HeldScan) -> Self {
        Self { origin_m, points: held.points().iter().map(|p| p.position_m).collect() }
    }
}

enum Job {
    Scan(Arc<WorldScan>),
    Clear,
}

/// What the map thread publishes after each scan.
#[derive(Debug, Clone, Default)]
pub struct MapSnapshot {
    /// Occupied leaves as voxels (pruned nodes as larger cubes).
    pub voxels: Arc<Vec<Voxel>>,
    /// Scans inserted.
    pub scans: u64,
    /// Bytes the tree holds.
    pub memory_bytes: usize,
    /// Points skipped as non-finite or outside the key range, all scans.
    pub rejected_points: u64,
}

/// The UI's handle on the map thread.
pub struct MapWorker {
    jobs: SyncSender<Job>,
    snapshots: Receiver<MapSnapshot>,
    /// The newest snapshot.
    pub latest: MapSnapshot,
    /// Scans dropped because the map thread was busy.
    pub dropped: u64,
    /// Voxel edge.
    pub resolution_m: f64,
}

impl MapWorker {
    /// Starts the thread with a map of `resolution_m` voxels.
    pub fn start(resolution_m: f64) -> std::io::Result<Self> {
        let (jobs, inbox) = std::sync::mpsc::sync_channel::<Job>(4);
        let (outbox, snapshots) = std::sync::mpsc::sync_channel::<MapSnapshot>(2);
        std::thread::Builder::new().name("map".into()).spawn(move || {
            let mut map = OccupancyOctree::new(OccupancyParams::new(resolution_m));
            let (mut scans, mut rejected) = (0u64, 0u64);
            while let Ok(job) = inbox.recv() {
                match job {
                    Job::Clear => {
                        map.clear();
                        scans = 0;
                    }
                    Job::Scan(scan) => {
                        let points: Vec<[f32; 3]> =
                            scan.points.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
                        let o = scan.origin_m;
                        let stats = map.insert_scan([o.x as f32, o.y as f32, o.z as f32], &points);
                        rejected += (stats.non_finite + stats.out_of_range) as u64;
                        scans += 1;
                    }
                }
                let snapshot = MapSnapshot {
                    voxels: Arc::new(crate::view::map_voxels(&map)),
                    scans,
                    memory_bytes: map.memory_bytes(),
                    rejected_points: rejected,
                };
                if let Err(TrySendError::Disconnected(_)) = outbox.try_send(snapshot) {
                    break;
                }
            }
        })?;
        Ok(Self { jobs, snapshots, latest: MapSnapshot::default(), dropped: 0, resolution_m })
    }

    /// Hands over a scan; drops it if the thread is behind.
    pub fn scan(&mut self, scan: Arc<WorldScan>) {
        if self.jobs.try_send(Job::Scan(scan)).is_err() {
            self.dropped += 1;
        }
    }

    /// Forgets the map.
    pub fn clear(&mut self) {
        let _ = self.jobs.send(Job::Clear);
    }

    /// Takes the newest snapshot, if one came.
    pub fn poll(&mut self) -> bool {
        let mut got = false;
        loop {
            match self.snapshots.try_recv() {
                Ok(s) => {
                    self.latest = s;
                    got = true;
                }
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return got,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scans_come_back_as_voxels_and_clear_empties() {
        let mut m = MapWorker::start(0.1).unwrap();
        let wall: Vec<Point3<f64>> = (0..20).map(|i| Point3::new(2.05, f64::from(i) * 0.1 + 0.05, 1.05)).collect();
        m.scan(Arc::new(WorldScan { origin_m: Point3::new(0.0, 0.0, 1.0), points: wall }));
        let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while m.latest.scans == 0 && std::time::Instant::now() < until {
            m.poll();
        }
        assert_eq!(m.latest.scans, 1);
        assert_eq!(m.latest.voxels.len(), 20);
        m.clear();
        let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while m.latest.scans != 0 && std::time::Instant::now() < until {
            m.poll();
        }
        assert!(m.latest.voxels.is_empty());
    }
}
