//! The recorder: a thread of its own that owns the [`LogWriter`] (the MCAP file, the live view,
//! or both), fed through a bounded channel so the control loop never waits on the disk or the
//! network. When the writer falls behind, point clouds are
//! dropped first (a cloud is hundreds of kilobytes, a cycle a few hundred bytes): a cloud is
//! only queued while fewer than [`CLOUD_BACKLOG`] entries wait; a cycle is dropped only when the
//! queue is full. Drops are counted, logged as warnings and written into the log's metadata.
//!
//! The recorder also keeps an occupancy map (a [`MapWorker`], at the one map resolution) and
//! writes its occupied voxels to `/map/occupied` once a second of log time. The map is built on
//! a thread of its own from the logged scans, skipping scans while it is busy, so ray casting
//! never slows the writer.
//! Headless runs, which outpace real time, record with `blocking` on and lose nothing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;

use anyhow::Context as _;

use super::live::{LiveReport, LiveStream, LiveView};
use super::writer::LogWriter;
use crate::flight::held::WorldScan;
use crate::flight::map::MapWorker;
use crate::flight::record::{ConfigJson, CycleRecord, CycleSink, ScanRecord, VehicleJson};

/// Queue length.
const QUEUE: usize = 1024;
/// A cloud is queued only while fewer entries than this wait.
pub const CLOUD_BACKLOG: usize = 32;
/// How often the map goes out, seconds of log time.
const MAP_EVERY_S: f64 = 1.0;

enum Entry {
    Cycle(Box<CycleRecord>),
    Scan(Box<ScanRecord>),
    Settings(f64, Box<ConfigJson>),
    Vehicle(f64, Box<VehicleJson>),
    Video(f64, Vec<u8>),
}

/// What the writer thread ends with: the log's path (if any) and the messages written.
type Written = (Option<PathBuf>, u64);

/// What the recorder did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecorderSummary {
    /// The log, when there is one (a live view alone writes none).
    pub path: Option<PathBuf>,
    /// Messages written.
    pub messages: u64,
    /// Point clouds dropped because the writer fell behind.
    pub dropped_clouds: u64,
    /// Cycles dropped (the queue was full).
    pub dropped_cycles: u64,
    /// Video frames dropped because the writer fell behind.
    pub dropped_video: u64,
}

#[derive(Default)]
struct Counters {
    backlog: AtomicUsize,
    dropped_clouds: AtomicU64,
    dropped_cycles: AtomicU64,
    dropped_video: AtomicU64,
}

/// The control side of a recording.
pub struct Recorder {
    tx: Option<SyncSender<Entry>>,
    counters: Arc<Counters>,
    blocking: bool,
    live: Option<LiveView>,
    thread: Option<JoinHandle<anyhow::Result<Written>>>,
}

impl Recorder {
    /// Creates the log at `path` (if any), streams to `live` (if given) and starts the writer
    /// thread; `link` names the vehicle in `/link/status`.
    pub fn start(path: Option<&Path>, live: Option<LiveStream>, link: &str, blocking: bool) -> anyhow::Result<Self> {
        let (tx, rx) = sync_channel(QUEUE);
        let (created_tx, created) = sync_channel::<anyhow::Result<()>>(1);
        let counters = Arc::new(Counters::default());
        let shared = Arc::clone(&counters);
        let link = link.to_owned();
        let path = path.map(Path::to_owned);
        let view = live.as_ref().map(LiveStream::view);
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                // Encoding clouds must never take the control loop's CPU: a recorder that
                // falls behind drops clouds (counted), never cycles of the vehicle. The writer
                // is made here, after the nice value is raised, because its compressor starts
                // worker threads that inherit it (made on the caller's thread, they would
                // compress at the control loop's priority).
                crate::flight::run_in_background("the recorder");
                let writer = match LogWriter::create(path.as_deref(), live) {
                    Ok(w) => w,
                    Err(e) => {
                        let message = format!("{e:#}");
                        // The caller waits for this answer; it can only be gone if it panicked.
                        created_tx.send(Err(e)).ok();
                        anyhow::bail!("{message}");
                    }
                };
                if created_tx.send(Ok(())).is_err() {
                    anyhow::bail!("the recording's owner went away at its start");
                }
                write_all(writer, rx, &shared, &link)
            })
            .context("starting the recorder thread")?;
        created.recv().map_err(|_| anyhow::anyhow!("the recorder thread stopped at its start"))??;
        Ok(Self { tx: Some(tx), counters, blocking, live: view, thread: Some(thread) })
    }

    fn send(&self, entry: Entry, is_cloud: bool) {
        let dropped = if matches!(entry, Entry::Video(..)) {
            &self.counters.dropped_video
        } else {
            &self.counters.dropped_clouds
        };
        let Some(tx) = &self.tx else { return };
        let c = &self.counters;
        if self.blocking {
            if tx.send(entry).is_ok() {
                c.backlog.fetch_add(1, Ordering::Relaxed);
            }
            return;
        }
        if is_cloud && c.backlog.load(Ordering::Relaxed) >= CLOUD_BACKLOG {
            note_drop(dropped, if matches!(entry, Entry::Video(..)) { "video frame" } else { "point cloud" });
            return;
        }
        match tx.try_send(entry) {
            Ok(()) => {
                c.backlog.fetch_add(1, Ordering::Relaxed);
            }
            Err(TrySendError::Full(_)) => note_drop(if is_cloud { dropped } else { &c.dropped_cycles }, "entry"),
            Err(TrySendError::Disconnected(_)) => {}
        }
    }

    /// The live view's clients and what the recorder dropped, when it streams one.
    pub fn live_report(&self) -> Option<LiveReport> {
        let view = self.live.as_ref()?;
        let c = &self.counters;
        Some(LiveReport {
            url: view.url(),
            clients: view.clients(),
            dropped: c.dropped_clouds.load(Ordering::Relaxed) + c.dropped_cycles.load(Ordering::Relaxed),
        })
    }

    /// Records the settings flown from `time_s`.
    pub fn settings(&self, time_s: f64, settings: &ConfigJson) {
        self.send(Entry::Settings(time_s, Box::new(settings.clone())), false);
    }

    /// Records one access unit of the front camera received at `time_s` (vehicle clock). Like a
    /// cloud, it is dropped (counted) rather than wait when the writer is behind.
    pub fn video(&self, time_s: f64, annex_b: Vec<u8>) {
        self.send(Entry::Video(time_s, annex_b), true);
    }

    /// Records a flight controller's report at `time_s`.
    pub fn vehicle(&self, time_s: f64, report: &link::mavlink::report::VehicleReport) {
        self.send(Entry::Vehicle(time_s, Box::new(VehicleJson { report: report.clone() })), false);
    }

    /// Closes the queue, lets the writer finish and returns what it did.
    pub fn finish(mut self) -> anyhow::Result<RecorderSummary> {
        self.tx = None;
        let thread = self.thread.take().context("the recorder was already finished")?;
        let (path, messages) = thread.join().map_err(|_| anyhow::anyhow!("the recorder thread panicked"))??;
        Ok(RecorderSummary {
            path,
            messages,
            dropped_clouds: self.counters.dropped_clouds.load(Ordering::Relaxed),
            dropped_cycles: self.counters.dropped_cycles.load(Ordering::Relaxed),
            dropped_video: self.counters.dropped_video.load(Ordering::Relaxed),
        })
    }
}

impl CycleSink for Recorder {
    fn cycle(&self, record: CycleRecord) {
        self.send(Entry::Cycle(Box::new(record)), false);
    }

    fn scan(&self, record: ScanRecord) {
        self.send(Entry::Scan(Box::new(record)), true);
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(thread) = self.thread.take() {
            if let Ok(Err(e)) = thread.join() {
                tracing::warn!("recorder: {e:#}");
            }
        }
    }
}

fn note_drop(counter: &AtomicU64, what: &str) {
    let n = counter.fetch_add(1, Ordering::Relaxed) + 1;
    if n.is_power_of_two() {
        tracing::warn!("recorder behind: dropped {n} {what}s so far");
    }
}

fn write_all(mut writer: LogWriter, rx: Receiver<Entry>, counters: &Counters, link: &str) -> anyhow::Result<Written> {
    let mut map = MapWorker::start("recorder-map").context("starting the recorder's map thread")?;
    let mut map_every = super::Every::new(MAP_EVERY_S);
    let mut said_full = false;
    for entry in rx {
        counters.backlog.fetch_sub(1, Ordering::Relaxed);
        match entry {
            Entry::Cycle(r) => {
                writer.cycle(&r, link)?;
                let t = r.state.time_s;
                if map_every.due(t) {
                    map.poll();
                    writer.map(t, &map.latest.cubes)?;
                    if map.latest.full && !said_full {
                        tracing::warn!(
                            "the log's map is full ({} MB): /map/occupied keeps what it has and stops growing",
                            map.latest.budget_bytes >> 20
                        );
                        said_full = true;
                    }
                }
            }
            Entry::Scan(r) => {
                writer.scan(&r)?;
                // The map takes it if it is free; a busy map skips this scan.
                map.scan(Arc::new(WorldScan::of(&r.scan)));
            }
            Entry::Settings(t, settings) => writer.settings(t, &settings)?,
            Entry::Vehicle(t, report) => writer.vehicle(t, &report)?,
            Entry::Video(t, annex_b) => writer.video(t, &annex_b)?,
        }
    }
    let messages = writer.messages;
    let counts = BTreeMap::from([
        ("dropped_clouds".to_owned(), counters.dropped_clouds.load(Ordering::Relaxed).to_string()),
        ("dropped_cycles".to_owned(), counters.dropped_cycles.load(Ordering::Relaxed).to_string()),
        ("dropped_video".to_owned(), counters.dropped_video.load(Ordering::Relaxed).to_string()),
        ("messages".to_owned(), messages.to_string()),
        ("link".to_owned(), link.to_owned()),
    ]);
    Ok((writer.finish(counts)?, messages))
}
