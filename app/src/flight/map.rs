//! Occupancy maps of the scans, all at one resolution ([`RESOLUTION_M`]) and from one
//! conversion of a scan to the octree's input ([`octree_scan`]).
//!
//! The maps are what the pilot sees and exports; the assist flies on its hazard memory
//! (`assist::HazardMemory`, in the flight cycle), not on a map.
//! - [`MapWorker`] is a map on a thread of its own for the console's view and the recorder's
//!   `/map/occupied`: ray casting a scan costs milliseconds, so it takes scans through a bounded
//!   channel, skips (and counts) those that find it busy, and publishes its occupied cubes when
//!   its owner has taken the last ones (at most every [`SNAPSHOT_EVERY`]), so a map that grows
//!   with the flight costs a cube list only as often as someone looks.
//!
//! A map grows with the ground it covers (free space is mapped too), so a worker's map has a
//! budget ([`MAP_BUDGET_BYTES`]): once its tree holds that much it stops adding scans and says
//! so ([`MapSnapshot::full`], with the scans refused counted), keeping what it has, until it is
//! cleared. The pilot sees it in the view panel and the status bar; the log's map stops growing.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use assist::octree::{InsertStats, OccupancyOctree, OccupancyParams};
use link::Scan;
use nalgebra::Point3;

use super::held::WorldScan;

/// Voxel edge of every map the console keeps: the view, the log's
/// `/map/occupied`, and `groundstation map`'s default.
pub const RESOLUTION_M: f64 = 0.1;

/// The most a worker's map may hold before it stops adding scans: 128 MiB of live tree (as
/// [`OccupancyOctree::memory_bytes`] counts it; the tree's vectors may have up to twice that
/// allocated), about 4 million voxels, free space included.
pub const MAP_BUDGET_BYTES: usize = 128 << 20;

/// The shortest time between two published snapshots.
pub const SNAPSHOT_EVERY: Duration = Duration::from_millis(200);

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
    /// The map reached its budget: it keeps what it has and adds no more scans.
    pub full: bool,
    /// Scans not added because the map was full.
    pub refused_scans: u64,
    /// The budget, bytes.
    pub budget_bytes: usize,
}

/// The handle on a map thread.
pub struct MapWorker {
    jobs: SyncSender<Job>,
    snapshots: Receiver<MapSnapshot>,
    wanted: Arc<AtomicBool>,
    /// The newest snapshot.
    pub latest: MapSnapshot,
    /// Scans skipped because the map thread was busy.
    pub dropped: u64,
    /// Voxel edge.
    pub resolution_m: f64,
}

impl MapWorker {
    /// Starts the thread (named `name`) with a map of [`RESOLUTION_M`] voxels and a budget of
    /// [`MAP_BUDGET_BYTES`].
    pub fn start(name: &str) -> std::io::Result<Self> {
        Self::with_budget(name, MAP_BUDGET_BYTES)
    }

    /// The same with a budget of `budget_bytes`.
    pub fn with_budget(name: &str, budget_bytes: usize) -> std::io::Result<Self> {
        let (jobs, inbox) = std::sync::mpsc::sync_channel::<Job>(4);
        let (outbox, snapshots) = std::sync::mpsc::sync_channel::<MapSnapshot>(1);
        let wanted = Arc::new(AtomicBool::new(true));
        let thread_wants = Arc::clone(&wanted);
        std::thread::Builder::new()
            .name(name.into())
            .spawn(move || map_thread(&inbox, &outbox, &thread_wants, budget_bytes))?;
        let latest = MapSnapshot { budget_bytes, ..MapSnapshot::default() };
        Ok(Self { jobs, snapshots, wanted, latest, dropped: 0, resolution_m: RESOLUTION_M })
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

    /// Takes the newest snapshot, if one came, and asks for the next; whether one came.
    pub fn poll(&mut self) -> bool {
        let mut got = false;
        while let Ok(s) = self.snapshots.try_recv() {
            self.latest = s;
            got = true;
        }
        if got {
            self.wanted.store(true, Ordering::Release);
        }
        got
    }
}

fn map_thread(inbox: &Receiver<Job>, outbox: &SyncSender<MapSnapshot>, wanted: &AtomicBool, budget_bytes: usize) {
    // A busy map skips scans; it must never take the control loop's CPU.
    super::run_in_background("the map thread");
    let mut map = OccupancyOctree::new(OccupancyParams::new(RESOLUTION_M));
    let (mut scans, mut rejected, mut refused) = (0u64, 0u64, 0u64);
    let mut changed = true;
    let mut published: Option<Instant> = None;
    loop {
        // Wake now and then without a job, to publish a change the owner was not ready for.
        match inbox.recv_timeout(SNAPSHOT_EVERY) {
            Ok(Job::Clear) => {
                map.clear();
                (scans, refused) = (0, 0);
                changed = true;
            }
            Ok(Job::Scan(scan)) if map.memory_bytes() >= budget_bytes => {
                refused += 1;
                changed = true;
                drop(scan);
            }
            Ok(Job::Scan(scan)) => {
                let points: Vec<[f32; 3]> = scan.points.iter().copied().map(f32s).collect();
                let stats = map.insert_scan(f32s(scan.origin_m), &points);
                rejected += (stats.non_finite + stats.out_of_range) as u64;
                scans += 1;
                changed = true;
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        let due = published.is_none_or(|at| at.elapsed() >= SNAPSHOT_EVERY);
        if !(changed && due && wanted.load(Ordering::Acquire)) {
            continue;
        }
        let memory_bytes = map.memory_bytes();
        let snapshot = MapSnapshot {
            cubes: Arc::new(cubes(&map)),
            scans,
            memory_bytes,
            rejected_points: rejected,
            full: memory_bytes >= budget_bytes,
            refused_scans: refused,
            budget_bytes,
        };
        wanted.store(false, Ordering::Release);
        (changed, published) = (false, Some(Instant::now()));
        // The owner took the last one (it asked again), so the outbox has room; a gone owner
        // ends the thread.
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

    #[test]
    fn a_full_map_keeps_what_it_has_refuses_more_and_a_clear_restarts_it() {
        // A budget smaller than one scan's tree: the first scan goes in, the rest are refused.
        let mut m = MapWorker::with_budget("test-map", 1).unwrap();
        let wall = |x: f64| -> Arc<WorldScan> {
            let points = (0..20).map(|i| Point3::new(x, f64::from(i) * 0.1 + 0.05, 1.05)).collect();
            Arc::new(WorldScan { origin_m: Point3::new(0.0, 0.0, 1.0), points })
        };
        let settle = |m: &mut MapWorker, done: &dyn Fn(&MapSnapshot) -> bool| {
            let until = Instant::now() + Duration::from_secs(5);
            while !done(&m.latest) && Instant::now() < until {
                m.poll();
                std::thread::sleep(Duration::from_millis(5));
            }
        };
        for x in [2.05, 3.05, 4.05] {
            m.scan(wall(x));
        }
        settle(&mut m, &|s| s.scans + s.refused_scans == 3);
        let s = m.latest.clone();
        assert_eq!((s.scans, s.refused_scans, s.full, s.budget_bytes), (1, 2, true, 1), "{s:?}");
        assert_eq!(s.cubes.len(), 20, "the first wall stays");
        m.clear();
        settle(&mut m, &|s| !s.full);
        m.scan(wall(5.05));
        settle(&mut m, &|s| s.scans == 1);
        assert_eq!((m.latest.scans, m.latest.refused_scans), (1, 0));
        assert!(m.latest.cubes.iter().all(|(c, _)| (c.x - 5.05).abs() < 0.06), "only the new wall");
    }
}
