//! Occupancy maps of the scans, all at one resolution ([`RESOLUTION_M`]) and from one
//! conversion of a scan to the octree's input ([`octree_scan`]).
//!
//! Two kinds, because they answer to different clocks:
//! - [`MapPoints`], the assist's `use_map`, lives inside the flight cycle and takes every scan
//!   in the cycle that received it, so the headless runner, the console and what-if feed the
//!   assist the same voxels (its occupied voxels within the sensor range join the latest scan's
//!   points as static obstacles; they are gathered once per scan and turned into offsets every
//!   cycle).
//! - [`MapWorker`], a map on a thread of its own for the console's view and the recorder's
//!   `/map/occupied`: ray casting a scan costs milliseconds, so it takes scans through a bounded
//!   channel, skips (and counts) those that find it busy, and publishes its occupied cubes after
//!   each scan.

use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;

use assist::octree::{InsertStats, OccupancyOctree, OccupancyParams};
use assist::ObstaclePoint;
use link::Scan;
use nalgebra::{Point3, Vector3};

use super::held::WorldScan;

/// Voxel edge of every map the console keeps: the assist's `use_map`, the view, the log's
/// `/map/occupied`, and `groundstation map`'s default.
pub const RESOLUTION_M: f64 = 0.1;

/// An occupied voxel: centre and edge.
pub type Cube = (Point3<f64>, f64);

/// A scan as the octree takes it: the sensor origin and the returns in the world frame, in
/// single precision.
pub fn octree_scan(scan: &Scan) -> ([f32; 3], Vec<[f32; 3]>) {
    (f32s(scan.world_from_body_position_m), scan.points.iter().map(|p| f32s(scan.world_point(p))).collect())
}

fn f32s(p: Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// Inserts a scan into a map: its points in the world frame, seen from where it was taken.
pub fn insert_scan(map: &mut OccupancyOctree, scan: &Scan) -> InsertStats {
    let (origin, points) = octree_scan(scan);
    map.insert_scan(origin, &points)
}

/// A map's occupied leaves (a pruned node as one larger cube).
pub fn cubes(map: &OccupancyOctree) -> Vec<Cube> {
    map.occupied_cubes().into_iter().map(|(c, edge)| (Point3::from(c), edge)).collect()
}

/// The assist's map and the voxels near the vehicle.
#[derive(Debug, Clone)]
pub struct MapPoints {
    map: OccupancyOctree,
    range_m: f64,
    near: Vec<Point3<f64>>,
}

impl MapPoints {
    /// An empty map; voxels within `range_m` of the vehicle count.
    pub fn new(range_m: f64) -> Self {
        Self { map: OccupancyOctree::new(OccupancyParams::new(RESOLUTION_M)), range_m, near: Vec::new() }
    }

    /// Adds a scan and gathers the occupied voxels within range of where it was taken.
    pub fn scan(&mut self, scan: &Scan) {
        insert_scan(&mut self.map, scan);
        let o = scan.world_from_body_position_m;
        self.near = self.map.occupied_within([o.x, o.y, o.z], self.range_m).into_iter().map(Point3::from).collect();
    }

    /// Appends the gathered voxels as static points relative to `vehicle_m`.
    pub fn append_offsets(&self, vehicle_m: &Point3<f64>, out: &mut Vec<ObstaclePoint>) {
        out.extend(self.near.iter().map(|p| ObstaclePoint {
            offset_m: p - vehicle_m,
            velocity_mps: Some(Vector3::zeros()),
            object_id: None,
        }));
    }

    /// The map.
    pub fn map(&self) -> &OccupancyOctree {
        &self.map
    }

    /// Sets the range within which voxels count (the assist's sensor range).
    pub fn set_range(&mut self, range_m: f64) {
        self.range_m = range_m;
    }
}

enum Job {
    Scan(Arc<WorldScan>),
    Clear,
}

/// What the map thread publishes after each scan.
#[derive(Debug, Clone, Default)]
pub struct MapSnapshot {
    /// Occupied leaves (pruned nodes as larger cubes).
    pub cubes: Arc<Vec<Cube>>,
    /// Scans inserted.
    pub scans: u64,
    /// Bytes the tree holds.
    pub memory_bytes: usize,
    /// Points skipped as non-finite or outside the key range, all scans.
    pub rejected_points: u64,
}

/// The handle on a map thread.
pub struct MapWorker {
    jobs: SyncSender<Job>,
    snapshots: Receiver<MapSnapshot>,
    /// The newest snapshot.
    pub latest: MapSnapshot,
    /// Scans skipped because the map thread was busy.
    pub dropped: u64,
    /// Voxel edge.
    pub resolution_m: f64,
}

impl MapWorker {
    /// Starts the thread (named `name`) with a map of [`RESOLUTION_M`] voxels.
    pub fn start(name: &str) -> std::io::Result<Self> {
        let (jobs, inbox) = std::sync::mpsc::sync_channel::<Job>(4);
        let (outbox, snapshots) = std::sync::mpsc::sync_channel::<MapSnapshot>(2);
        std::thread::Builder::new().name(name.into()).spawn(move || map_thread(&inbox, &outbox))?;
        Ok(Self { jobs, snapshots, latest: MapSnapshot::default(), dropped: 0, resolution_m: RESOLUTION_M })
    }

    /// Hands over a scan; skips it if the thread is behind.
    pub fn scan(&mut self, scan: Arc<WorldScan>) {
        if self.jobs.try_send(Job::Scan(scan)).is_err() {
            self.dropped += 1;
        }
    }

    /// Forgets the map. Waits for room in the queue: a clear must not be skipped.
    pub fn clear(&mut self) {
        if self.jobs.send(Job::Clear).is_err() {
            tracing::warn!("the map thread has stopped; nothing to clear");
        }
    }

    /// Takes the newest snapshot, if one came; whether one did.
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

fn map_thread(inbox: &Receiver<Job>, outbox: &SyncSender<MapSnapshot>) {
    let mut map = OccupancyOctree::new(OccupancyParams::new(RESOLUTION_M));
    let (mut scans, mut rejected) = (0u64, 0u64);
    while let Ok(job) = inbox.recv() {
        match job {
            Job::Clear => {
                map.clear();
                scans = 0;
            }
            Job::Scan(scan) => {
                let points: Vec<[f32; 3]> = scan.points.iter().copied().map(f32s).collect();
                let stats = map.insert_scan(f32s(scan.origin_m), &points);
                rejected += (stats.non_finite + stats.out_of_range) as u64;
                scans += 1;
            }
        }
        let snapshot = MapSnapshot {
            cubes: Arc::new(cubes(&map)),
            scans,
            memory_bytes: map.memory_bytes(),
            rejected_points: rejected,
        };
        // A full outbox means the owner has not taken the last one: this one replaces it next
        // time. A gone owner ends the thread.
        if let Err(TrySendError::Disconnected(_)) = outbox.try_send(snapshot) {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scans_come_back_as_cubes_and_clear_empties() {
        let mut m = MapWorker::start("test-map").unwrap();
        let wall: Vec<Point3<f64>> = (0..20).map(|i| Point3::new(2.05, f64::from(i) * 0.1 + 0.05, 1.05)).collect();
        m.scan(Arc::new(WorldScan { origin_m: Point3::new(0.0, 0.0, 1.0), points: wall }));
        let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while m.latest.scans == 0 && std::time::Instant::now() < until {
            m.poll();
        }
        assert_eq!(m.latest.scans, 1);
        assert_eq!(m.latest.cubes.len(), 20);
        m.clear();
        let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while m.latest.scans != 0 && std::time::Instant::now() < until {
            m.poll();
        }
        assert!(m.latest.cubes.is_empty());
    }
}
