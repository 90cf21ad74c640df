//! Reading a log back. Opening makes one linear pass over the file (streamed, decompressing
//! chunk by chunk) and keeps the small topics: every control cycle (pose from `/tf`, the
//! `/cmd/input` and `/cmd/reference` of the same instant), the link's status, the assist's
//! settings, and the log time of every point cloud. Point clouds themselves are fetched on
//! demand through the MCAP index (the summary's chunk indexes), newest at or before a time, so
//! seeking does not read the file.
//!
//! A log cut short (a crash, a full disk) has no summary: the linear pass keeps what is whole,
//! stops at the first broken record and says what was lost; its clouds are then kept in memory.
//! A file that is not MCAP is refused by its first bytes, and a log whose channels carry another
//! payload format version ([`FORMAT_VERSION`]; none at all means version 1) is refused by name
//! before a message of it is read, so an old log is never misread.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _};
use foxglove::messages::{CompressedVideo, FrameTransforms, PointCloud, SceneUpdate};
use foxglove::Decode;
use link::{Scan, VehicleState};
use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader, IndexedReaderOptions, ReadOrder};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use super::convert::{self, seconds};
use super::topics;
use super::writer::FORMAT_KEY;
use crate::flight::map::Cube;
use crate::flight::record::{vector, ConfigJson, InputJson, ReferenceJson, StatusJson, VehicleJson, FORMAT_VERSION};

/// One logged control cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedCycle {
    /// The vehicle's state (velocity from `/cmd/reference`).
    pub state: VehicleState,
    /// `/cmd/input`.
    pub input: InputJson,
    /// `/cmd/reference`.
    pub reference: ReferenceJson,
}

/// A log, opened.
pub struct Log {
    /// The file.
    pub path: PathBuf,
    /// Every whole control cycle, in time order.
    pub cycles: Vec<LoggedCycle>,
    /// `/link/status`, in time order.
    pub statuses: Vec<(f64, StatusJson)>,
    /// `/link/vehicle`, by time (MAVLink vehicles only).
    pub vehicle: Vec<(f64, VehicleJson)>,
    /// `/assist/config`, in time order.
    pub configs: Vec<(f64, ConfigJson)>,
    /// Log time of every point cloud, in time order.
    pub scan_times: Vec<f64>,
    /// `/map/occupied`: voxel centres and edges, in time order.
    pub maps: Vec<(f64, Vec<Cube>)>,
    /// `/camera/front`: each unit's log time, ns, and whether it holds an IDR, in time order.
    pub video: Vec<(u64, bool)>,
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
    /// The recorder's metadata (absent in a log cut short).
    pub metadata: BTreeMap<String, String>,
    /// What was lost, for a log cut short.
    pub lost: Option<String>,
    summary: Option<mcap::Summary>,
    scans_in_memory: Vec<(f64, Scan)>,
}

#[derive(Default)]
struct Partial {
    pose: Option<(nalgebra::Point3<f64>, nalgebra::UnitQuaternion<f64>)>,
    input: Option<InputJson>,
    reference: Option<ReferenceJson>,
}

/// One of our topics by its name in a log (other topics are not ours to stream).
fn static_topic(name: &str) -> Option<&'static str> {
    topics::OURS.iter().copied().find(|t| *t == name)
}

/// Messages of a log in log-time order from a time on, handed out up to a time at a call
/// ([`Log::cursor`]).
pub struct MessageCursor {
    reader: IndexedReader,
    file: File,
    path: PathBuf,
    topics: BTreeMap<u16, &'static str>,
    buf: Vec<u8>,
    /// The first message past the last call's end: (topic, log time, data).
    pending: Option<(&'static str, u64, Vec<u8>)>,
}

impl MessageCursor {
    /// The `/camera/front` units up to and including `until_ns` not yet handed out, as (log
    /// time, Annex B access unit); messages of other topics are skipped.
    pub fn video_until(&mut self, until_ns: u64) -> anyhow::Result<Vec<(u64, Vec<u8>)>> {
        let mut units = Vec::new();
        self.until(until_ns, |topic, at, data| {
            if topic == topics::CAMERA {
                units.push(video_unit(at, data).map(|unit| (at, unit)));
            }
        })?;
        units.into_iter().collect()
    }

    /// Hands `visit` every message up to and including `until_ns` not yet handed out.
    pub fn until(&mut self, until_ns: u64, mut visit: impl FnMut(&'static str, u64, &[u8])) -> anyhow::Result<()> {
        if let Some((topic, t, data)) = &self.pending {
            if *t > until_ns {
                return Ok(());
            }
            visit(topic, *t, data);
            self.pending = None;
        }
        while let Some(event) = self.reader.next_event() {
            match event.with_context(|| format!("{}: reading through the index", self.path.display()))? {
                IndexedReadEvent::ReadChunkRequest { offset, length } => {
                    self.file.seek(SeekFrom::Start(offset))?;
                    self.buf.resize(length, 0);
                    self.file.read_exact(&mut self.buf)?;
                    self.reader.insert_chunk_record_data(offset, &self.buf)?;
                }
                IndexedReadEvent::Message { header, data } => {
                    let Some(topic) = self.topics.get(&header.channel_id).copied() else { continue };
                    if header.log_time > until_ns {
                        self.pending = Some((topic, header.log_time, data.to_vec()));
                        return Ok(());
                    }
                    visit(topic, header.log_time, data);
                }
            }
        }
        Ok(())
    }
}

/// The access unit (Annex B) of a `/camera/front` message logged at `at_ns`.
fn video_unit(at_ns: u64, data: &[u8]) -> anyhow::Result<Vec<u8>> {
    let frame = CompressedVideo::decode(data)
        .map_err(|e| anyhow::anyhow!("{} at {:.3} s: {e}", topics::CAMERA, seconds(at_ns)))?;
    Ok(frame.data.to_vec())
}

/// Logs bigger than this show a progress bar while they are read.
const PROGRESS_OVER_BYTES: u64 = 100_000_000;

/// One message as the linear pass hands it out.
struct Message<'a> {
    topic: &'a str,
    log_time_ns: u64,
    data: &'a [u8],
}

/// Streams every whole message of `file` in file order to `visit`; returns the metadata and,
/// for a file cut short, why the pass stopped.
fn stream(
    file: &mut File,
    mut visit: impl FnMut(Message<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<(BTreeMap<String, String>, Option<String>)> {
    let total = file.metadata().map_or(0, |m| m.len());
    // A bar for big logs (indicatif draws nothing when stderr is not a terminal).
    let progress = (total > PROGRESS_OVER_BYTES).then(|| {
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template("reading the log {bar:40} {bytes}/{total_bytes} {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    let result = stream_records(file, &mut visit, progress.as_ref());
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    result
}

/// The longest record (or chunk) the reader takes: far above anything the recorder writes (a
/// 4 MiB chunk, a dense cloud of a few MB, the map's cubes), so a corrupted length field is an
/// error naming the byte, never an allocation of whatever the field says.
const MAX_RECORD_BYTES: usize = 512 << 20;

fn stream_records(
    file: &mut File,
    visit: &mut impl FnMut(Message<'_>) -> anyhow::Result<()>,
    progress: Option<&indicatif::ProgressBar>,
) -> anyhow::Result<(BTreeMap<String, String>, Option<String>)> {
    file.seek(SeekFrom::Start(0))?;
    let mut reader =
        LinearReader::new_with_options(LinearReaderOptions::default().with_record_length_limit(MAX_RECORD_BYTES));
    let mut channels: BTreeMap<u16, String> = BTreeMap::new();
    let mut metadata = BTreeMap::new();
    let mut consumed: u64 = 0;
    let mut footer = false;
    while let Some(event) = reader.next_event() {
        let event = match event {
            Ok(e) => e,
            Err(e) => return Ok((metadata, Some(format!("stopped at byte {consumed}: {e}")))),
        };
        match event {
            LinearReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need))?;
                consumed += n as u64;
                reader.notify_read(n);
                if let Some(bar) = progress {
                    bar.set_position(consumed);
                }
                if n == 0 && !footer {
                    return Ok((metadata, Some(format!("the file ends at byte {consumed} inside a record"))));
                }
            }
            LinearReadEvent::Record { data, opcode } => match mcap::parse_record(opcode, data)? {
                mcap::records::Record::Channel(c) => {
                    check_format(&c.topic, &c.metadata)?;
                    channels.insert(c.id, c.topic);
                }
                mcap::records::Record::Message { header, data } => {
                    if let Some(topic) = channels.get(&header.channel_id) {
                        visit(Message { topic, log_time_ns: header.log_time, data: &data })?;
                    }
                }
                mcap::records::Record::Metadata(m) if m.name == "recorder" => metadata = m.metadata,
                mcap::records::Record::Footer(_) => footer = true,
                _ => {}
            },
        }
    }
    Ok((metadata, (!footer).then(|| format!("no footer after byte {consumed}"))))
}

/// Refuses a channel of ours whose payloads are of another format version.
/// A `/assist/config` payload. Logs written before the hazard memory carry `use_map`, which
/// it replaced: the key is dropped, so those logs still open (their what-if flies the memory).
fn settings_json(data: &[u8]) -> serde_json::Result<ConfigJson> {
    let mut value: serde_json::Value = serde_json::from_slice(data)?;
    if let Some(config) = value.get_mut("config").and_then(serde_json::Value::as_object_mut) {
        config.remove("use_map");
    }
    serde_json::from_value(value)
}

fn check_format(topic: &str, metadata: &BTreeMap<String, String>) -> anyhow::Result<()> {
    if !topics::OURS.contains(&topic) {
        return Ok(());
    }
    let version = metadata.get(FORMAT_KEY).map_or("1", String::as_str);
    if version != FORMAT_VERSION.to_string() {
        bail!(
            "{topic} is in log format {version}, and this groundstation reads format {FORMAT_VERSION} only \
             (format 1 logs came from groundstation builds before December 2026; open them with one of those)"
        );
    }
    Ok(())
}

fn read_summary(file: &mut File) -> anyhow::Result<Option<mcap::Summary>> {
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_record_length_limit(MAX_RECORD_BYTES));
    while let Some(event) = reader.next_event() {
        match event? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need))?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let at = file.seek(to)?;
                reader.notify_seeked(at);
            }
        }
    }
    Ok(reader.finish())
}

impl Log {
    /// Opens and indexes `path`.
    pub fn open(path: &Path) -> anyhow::Result<Self> {
        let mut file = File::open(path).with_context(|| format!("{}: cannot open the log", path.display()))?;
        let mut magic = [0u8; 8];
        let n = file.read(&mut magic).with_context(|| format!("{}: reading", path.display()))?;
        if n < magic.len() || magic != mcap::MAGIC {
            bail!("{}: not an MCAP file (it does not start with MCAP's magic bytes)", path.display());
        }
        // A log cut short has no summary; its reader errors or finds none.
        let summary = read_summary(&mut file).ok().flatten();
        let mut log = Self {
            path: path.to_owned(),
            cycles: Vec::new(),
            statuses: Vec::new(),
            vehicle: Vec::new(),
            configs: Vec::new(),
            scan_times: Vec::new(),
            maps: Vec::new(),
            video: Vec::new(),
            counts: BTreeMap::new(),
            metadata: BTreeMap::new(),
            lost: None,
            scans_in_memory: Vec::new(),
            summary: None,
        };
        let keep_scans = summary.is_none();
        let mut partial: BTreeMap<u64, Partial> = BTreeMap::new();
        let (metadata, lost) = stream(&mut file, |m| log.take(m, &mut partial, keep_scans))
            .with_context(|| format!("{}: reading", path.display()))?;
        log.metadata = metadata;
        log.lost = lost;
        log.summary = summary;
        log.assemble(partial);
        Ok(log)
    }

    fn take(&mut self, m: Message<'_>, partial: &mut BTreeMap<u64, Partial>, keep_scans: bool) -> anyhow::Result<()> {
        *self.counts.entry(m.topic.to_owned()).or_default() += 1;
        let t = seconds(m.log_time_ns);
        let what = |e: &dyn std::fmt::Display| anyhow::anyhow!("{} at {t:.3} s: {e}", m.topic);
        match m.topic {
            topics::TF => {
                let tf = FrameTransforms::decode(m.data).map_err(|e| what(&e))?;
                if let Some(f) = tf.transforms.first() {
                    let pose = convert::from_parts(f.translation.as_ref(), f.rotation.as_ref());
                    partial.entry(m.log_time_ns).or_default().pose = Some(pose);
                }
            }
            topics::INPUT => {
                partial.entry(m.log_time_ns).or_default().input =
                    Some(serde_json::from_slice(m.data).map_err(|e| what(&e))?)
            }
            topics::REFERENCE => {
                partial.entry(m.log_time_ns).or_default().reference =
                    Some(serde_json::from_slice(m.data).map_err(|e| what(&e))?)
            }
            topics::STATUS => self.statuses.push((t, serde_json::from_slice(m.data).map_err(|e| what(&e))?)),
            topics::VEHICLE => self.vehicle.push((t, serde_json::from_slice(m.data).map_err(|e| what(&e))?)),
            topics::CONFIG => {
                self.configs.push((t, settings_json(m.data).map_err(|e| what(&e))?));
            }
            topics::MAP => {
                let update = SceneUpdate::decode(m.data).map_err(|e| what(&e))?;
                let voxels = update
                    .entities
                    .iter()
                    .flat_map(|e| &e.cubes)
                    .map(|c| (convert::from_pose(c.pose.as_ref()).0, c.size.as_ref().map_or(0.0, |s| s.x)))
                    .collect();
                self.maps.push((t, voxels));
            }
            topics::CAMERA => {
                let frame = CompressedVideo::decode(m.data).map_err(|e| what(&e))?;
                self.video.push((m.log_time_ns, link::video::h264::holds_idr(&frame.data)));
            }
            topics::POINTS => {
                self.scan_times.push(t);
                if keep_scans {
                    let cloud = PointCloud::decode(m.data).map_err(|e| what(&e))?;
                    let scan = convert::scan(&cloud).ok_or_else(|| what(&"not our point layout"))?;
                    self.scans_in_memory.push((t, scan));
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn assemble(&mut self, partial: BTreeMap<u64, Partial>) {
        for (ns, p) in partial {
            let (Some((position_m, attitude)), Some(input), Some(reference)) = (p.pose, p.input, p.reference) else {
                continue;
            };
            let state =
                VehicleState { time_s: seconds(ns), position_m, attitude, velocity_mps: vector(&reference.v_r) };
            self.cycles.push(LoggedCycle { state, input, reference });
        }
        let by_time = |a: &f64, b: &f64| a.total_cmp(b);
        self.statuses.sort_by(|a, b| by_time(&a.0, &b.0));
        self.vehicle.sort_by(|a, b| by_time(&a.0, &b.0));
        self.configs.sort_by(|a, b| by_time(&a.0, &b.0));
        self.scan_times.sort_by(by_time);
        self.maps.sort_by(|a, b| by_time(&a.0, &b.0));
        self.video.sort_by_key(|(ns, _)| *ns);
        self.scans_in_memory.sort_by(|a, b| by_time(&a.0, &b.0));
    }

    /// First to last cycle, seconds.
    pub fn span_s(&self) -> (f64, f64) {
        match (self.cycles.first(), self.cycles.last()) {
            (Some(a), Some(b)) => (a.state.time_s, b.state.time_s),
            _ => (0.0, 0.0),
        }
    }

    /// The index of the last cycle at or before `t_s` (the first if none is).
    pub fn cycle_at(&self, t_s: f64) -> usize {
        self.cycles.partition_point(|c| c.state.time_s <= t_s).saturating_sub(1)
    }

    /// Whether clouds are fetched through the index (false for a log cut short).
    pub fn indexed(&self) -> bool {
        self.summary.is_some()
    }

    /// The newest point cloud logged at or before `t_s`, with its log time.
    pub fn scan_at(&self, t_s: f64) -> anyhow::Result<Option<(f64, Scan)>> {
        if self.summary.is_none() {
            let i = self.scans_in_memory.partition_point(|(at, _)| *at <= t_s);
            return Ok(i.checked_sub(1).map(|i| self.scans_in_memory[i].clone()));
        }
        let Some((ns, data)) = self.latest_raw(topics::POINTS, convert::nanos(t_s))? else { return Ok(None) };
        let t = seconds(ns);
        let cloud = PointCloud::decode(&data[..]).map_err(|e| anyhow::anyhow!("/sensor/points at {t:.3} s: {e}"))?;
        let scan = convert::scan(&cloud).context("/sensor/points: not our point layout")?;
        Ok(Some((t, scan)))
    }

    /// A cursor over every message from `from_ns` on, in log-time order, read through the
    /// index (a live replay streams the log's own frames with it); a log cut short has no
    /// index, and is refused naming the file.
    pub fn cursor(&self, from_ns: u64) -> anyhow::Result<MessageCursor> {
        self.cursor_over(None, from_ns)
    }

    /// A cursor over `/camera/front` from the newest IDR at or before `t_ns` (what a decoder
    /// needs to show the picture of `t_ns`), or `None` when the video has no IDR by then.
    pub fn video_cursor_at(&self, t_ns: u64) -> anyhow::Result<Option<MessageCursor>> {
        let idr = self.video.iter().rev().find(|(ns, idr)| *idr && *ns <= t_ns).map(|(ns, _)| *ns);
        idr.map(|from_ns| self.cursor_over(Some(topics::CAMERA), from_ns)).transpose()
    }

    fn cursor_over(&self, topic: Option<&'static str>, from_ns: u64) -> anyhow::Result<MessageCursor> {
        let summary = self.summary.as_ref().with_context(|| {
            format!(
                "{}: the log has no index (it was cut short), so it cannot be streamed or seeked",
                self.path.display()
            )
        })?;
        let mut options = IndexedReaderOptions::new()
            .starting_at(from_ns)
            .with_order(ReadOrder::LogTime)
            .with_record_length_limit(MAX_RECORD_BYTES);
        if let Some(topic) = topic {
            options = options.include_topics([topic]);
        }
        let topics = summary.channels.iter().filter_map(|(id, c)| Some((*id, static_topic(&c.topic)?))).collect();
        Ok(MessageCursor {
            reader: IndexedReader::new_with_options(summary, options)?,
            file: File::open(&self.path).with_context(|| format!("{}: cannot open the log", self.path.display()))?,
            path: self.path.clone(),
            topics,
            buf: Vec::new(),
            pending: None,
        })
    }

    /// The newest message on `topic` at or before `t_ns`, raw, through the index (a seek: the
    /// newest cloud, and a live replay's latched topics); `None` for a log without an index.
    pub fn latest_raw(&self, topic: &'static str, t_ns: u64) -> anyhow::Result<Option<(u64, Vec<u8>)>> {
        let Some(summary) = &self.summary else { return Ok(None) };
        let options = IndexedReaderOptions::new()
            .include_topics([topic])
            .ending_at(t_ns.saturating_add(1))
            .with_order(ReadOrder::ReverseLogTime)
            .with_record_length_limit(MAX_RECORD_BYTES);
        let mut reader = IndexedReader::new_with_options(summary, options)?;
        let mut file =
            File::open(&self.path).with_context(|| format!("{}: cannot open the log", self.path.display()))?;
        let mut buf = Vec::new();
        while let Some(event) = reader.next_event() {
            match event? {
                IndexedReadEvent::ReadChunkRequest { offset, length } => {
                    file.seek(SeekFrom::Start(offset))?;
                    buf.resize(length, 0);
                    file.read_exact(&mut buf)?;
                    reader.insert_chunk_record_data(offset, &buf)?;
                }
                IndexedReadEvent::Message { header, data } => return Ok(Some((header.log_time, data.to_vec()))),
            }
        }
        Ok(None)
    }

    /// Every point cloud in time order, streamed one at a time (what-if over a whole log keeps
    /// only the newest in memory). The recorder writes clouds as they arrive, so file order is
    /// time order; a cloud out of order is an error naming its time.
    pub fn for_each_scan(&self, mut visit: impl FnMut(f64, Scan) -> anyhow::Result<()>) -> anyhow::Result<()> {
        if self.summary.is_none() {
            for (t, s) in &self.scans_in_memory {
                visit(*t, s.clone())?;
            }
            return Ok(());
        }
        let mut file = File::open(&self.path)?;
        let mut last = f64::NEG_INFINITY;
        stream(&mut file, |m| {
            if m.topic != topics::POINTS {
                return Ok(());
            }
            let t = seconds(m.log_time_ns);
            anyhow::ensure!(t >= last, "/sensor/points at {t:.3} s comes after one at {last:.3} s");
            last = t;
            let cloud = PointCloud::decode(m.data).map_err(|e| anyhow::anyhow!("/sensor/points at {t:.3} s: {e}"))?;
            let scan = convert::scan(&cloud).with_context(|| format!("/sensor/points at {t:.3} s: not our layout"))?;
            visit(t, scan)
        })?;
        Ok(())
    }
}
