//! Scans made ready off the control loop: a thread of its own takes each new scan as the link
//! delivers it and hands back its [`PreparedScan`] (held in the world, digested for the hazard
//! memory), which the cycle then swaps in. What a dense scan costs to prepare (161k returns:
//! several milliseconds) is then the sensor's latency, as a real sensor's processing is, and no
//! cycle's work; the cycle keeps the rest, bounded per cycle ([`super::cycle::MEMORY_SLICE_UNITS`]).
//!
//! Only the console's live loop prepares on the thread: the headless runner, what-if and the
//! pictures prepare in the cycle that takes the scan, so their results do not depend on timing.
//! The log records a scan in the cycle that adopted it, so what-if on a console's log takes
//! every scan in the same cycle the console did.
//!
//! The queue holds [`MAX_IN_FLIGHT`] scans; a scan that finds it full is dropped and counted (a
//! real sensor's driver drops frames it cannot process). The thread also frees what the cycle
//! is done with ([`ScanPreparer::discard`]: the last held scan): freeing a dense scan's
//! megabytes returns their pages to the system, which cost the control loop up to 12 ms a scan
//! here. The memory's finished digests come back to it ([`ScanPreparer::recycle`]) and the next
//! scans' digests are made in their buffers, so a digest costs no allocation and no fresh
//! pages. The thread runs in the background ([`super::run_in_background`]), so it never takes
//! the control loop's CPU; dropping the preparer ends it.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::sync::Arc;

use assist::{MemorySettings, ScanDigest};
use link::Scan;

use super::held::PreparedScan;

/// Scans handed over and not yet taken back before a new one is dropped.
pub const MAX_IN_FLIGHT: usize = 2;

/// Jobs the thread's queue holds: the scans in flight, and discards (about two a scan).
const JOB_QUEUE: usize = 16;

/// What the thread is asked: prepare a scan for a memory with these settings, free something,
/// or keep a finished digest to make a later one in.
enum Job {
    Prepare(Arc<Scan>, Option<MemorySettings>),
    Discard(Box<dyn Send>),
    Recycle(Box<ScanDigest>),
}

/// Finished digests the thread keeps for the scans to come (more are freed): one per scan in
/// flight.
const SPARE_DIGESTS: usize = MAX_IN_FLIGHT;

/// A scan and its preparation.
type Done = (Arc<Scan>, PreparedScan);

/// The preparing thread's two ends (see the module's doc).
pub struct ScanPreparer {
    jobs: SyncSender<Job>,
    done: Receiver<Done>,
    in_flight: usize,
    dropped: u64,
}

impl std::fmt::Debug for ScanPreparer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ScanPreparer").field("in_flight", &self.in_flight).field("dropped", &self.dropped).finish()
    }
}

impl ScanPreparer {
    /// Starts the thread.
    pub fn spawn() -> std::io::Result<Self> {
        // Room for the scans in flight and the discards of a few scans besides: neither waits.
        let (jobs, jobs_rx) = sync_channel::<Job>(JOB_QUEUE);
        let (done_tx, done) = sync_channel::<Done>(MAX_IN_FLIGHT);
        std::thread::Builder::new().name("scan preparer".into()).spawn(move || {
            super::run_in_background("the scan preparer");
            let mut spares: Vec<ScanDigest> = Vec::with_capacity(SPARE_DIGESTS);
            for job in jobs_rx {
                match job {
                    Job::Prepare(scan, memory) => {
                        // A spare only for a digest: without a memory it stays for later.
                        let spare = if memory.is_some() { spares.pop() } else { None };
                        let prepared = PreparedScan::new(&scan, memory.as_ref(), spare);
                        // The cycle went away: nobody wants it.
                        if done_tx.send((scan, prepared)).is_err() {
                            return;
                        }
                    }
                    Job::Discard(gone) => drop(gone),
                    Job::Recycle(digest) if spares.len() < SPARE_DIGESTS => spares.push(*digest),
                    Job::Recycle(gone) => drop(gone),
                }
            }
        })?;
        Ok(Self { jobs, done, in_flight: 0, dropped: 0 })
    }

    /// Hands `scan` over, to be prepared for a memory with `memory` settings; `false` when it
    /// was dropped (the queue full, or the thread gone).
    pub fn submit(&mut self, scan: Arc<Scan>, memory: Option<MemorySettings>) -> bool {
        if self.in_flight >= MAX_IN_FLIGHT {
            self.dropped += 1;
            return false;
        }
        if self.jobs.try_send(Job::Prepare(scan, memory)).is_err() {
            self.dropped += 1;
            return false;
        }
        self.in_flight += 1;
        true
    }

    /// Frees `gone` on the thread, not the caller's (if the queue is full or the thread gone,
    /// here: the job comes back inside the error and is freed with it).
    pub fn discard(&self, gone: Box<dyn Send>) {
        if self.jobs.try_send(Job::Discard(gone)).is_err() {
            tracing::debug!("the scan preparer's queue is full: freed on the control thread");
        }
    }

    /// Hands a digest the memory finished with back to the thread, which makes a later scan's
    /// digest in its buffers (if the queue is full or the thread gone, it is freed here).
    pub fn recycle(&self, digest: ScanDigest) {
        if self.jobs.try_send(Job::Recycle(Box::new(digest))).is_err() {
            tracing::debug!("the scan preparer's queue is full: a digest freed on the control thread");
        }
    }

    /// The oldest scan prepared and not yet taken, if any.
    pub fn take(&mut self) -> Option<Done> {
        match self.done.try_recv() {
            Ok(done) => {
                self.in_flight -= 1;
                Some(done)
            }
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => None,
        }
    }

    /// Waits for every scan handed over and returns them, oldest first (for the tests: a live
    /// cycle only takes what is ready).
    #[cfg(test)]
    fn drain(&mut self) -> Vec<Done> {
        let mut all = Vec::with_capacity(self.in_flight);
        while self.in_flight > 0 {
            match self.done.recv() {
                Ok(done) => {
                    self.in_flight -= 1;
                    all.push(done);
                }
                Err(_) => break,
            }
        }
        all
    }

    /// Scans dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use assist::AssistConfig;
    use link::ScanPoint;
    use nalgebra::{Point3, UnitQuaternion, Vector3};

    fn scan(t: f64) -> Arc<Scan> {
        Arc::new(Scan {
            capture_time_s: t,
            world_from_body_position_m: Point3::new(0.0, 0.0, 1.0),
            world_from_body_rotation: UnitQuaternion::identity(),
            points: (0..100)
                .map(|i| ScanPoint {
                    position_body_m: Vector3::new(3.0, f64::from(i) * 0.02, 0.0),
                    velocity_world_mps: Vector3::zeros(),
                    object_id: None,
                })
                .collect(),
        })
    }

    #[test]
    fn scans_come_back_prepared_in_order_and_a_full_queue_drops() {
        let settings = MemorySettings::of(&AssistConfig::default());
        let mut p = ScanPreparer::spawn().unwrap();
        assert!(p.submit(scan(0.0), Some(settings)));
        assert!(p.submit(scan(0.05), None));
        assert!(!p.submit(scan(0.1), Some(settings)), "two in flight: the third is dropped");
        assert_eq!(p.dropped(), 1);
        let done = p.drain();
        assert_eq!(done.iter().map(|(s, _)| s.capture_time_s).collect::<Vec<_>>(), [0.0, 0.05]);
        let (_, first) = &done[0];
        assert_eq!(first.held.world_scan().points.len(), 100);
        // 100 returns 2 cm apart along 2 m: one update per 5 cm voxel.
        assert_eq!(first.digest.as_ref().map(assist::ScanDigest::voxel_updates), Some(40));
        assert!(done[1].1.digest.is_none(), "no memory, no digest");
        assert!(p.take().is_none());
        assert!(p.submit(scan(0.15), Some(settings)), "room again once taken");
        // A finished digest comes back and the next one is made in it: the same digest.
        let mut done = done;
        let (_, first) = done.remove(0);
        p.recycle(first.digest.expect("digested"));
        let again = p.drain();
        assert_eq!(again[0].1.digest.as_ref().map(assist::ScanDigest::voxel_updates), Some(40));
        assert!(p.submit(scan(0.2), Some(settings)));
        let last = p.drain();
        assert_eq!(last[0].1.digest.as_ref().map(assist::ScanDigest::voxel_updates), Some(40));
    }
}
