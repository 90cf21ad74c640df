//! The log writer: the log's frames, encoded once and written to the MCAP file and the live view
//! (`super::live`), either or both. Foxglove's well-known schemas in protobuf (the schemas and encoders of the
//! `foxglove` crate) and JSON topics, zstd-compressed chunks of 4 MiB written as they fill, so a
//! crash loses at most the chunk in progress. Log time is the vehicle clock.
//!
//! Per control cycle: `/tf`, `/vehicle/pose`, `/cmd/input`, `/cmd/reference`, `/assist/arrows`;
//! `/assist/shells` at 5 Hz; `/link/status` at 10 Hz and whenever the link's state or failsafe changes; `/sensor/points`
//! per scan, in the cycle that received it; `/map/occupied` once a second; `/assist/config` at the
//! start and on each change; `/link/vehicle` when a flight controller's report changes. At the end, the recorder's counts go in as MCAP metadata.
//!
//! The JSON topics carry the JSON schemas their payload types derive, so Foxglove shows typed
//! fields, and every channel carries the payloads' format version (`groundstation.format`), which
//! the reader checks before it reads a message.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use foxglove::Encode;

use super::convert;
use super::live::LiveStream;
use super::{topics, Every};
use crate::flight::record::{
    vector, ConfigJson, CycleRecord, InputJson, ReferenceJson, ScanRecord, StatusJson, VehicleJson, FORMAT_VERSION,
};

/// The channel metadata key that holds the payloads' format version.
pub const FORMAT_KEY: &str = "groundstation.format";

/// Chunk size before compression.
pub const CHUNK_BYTES: u64 = 4 << 20;
/// How often `/link/status` goes out without a change.
const STATUS_EVERY_S: f64 = 0.1;
/// How often the live view broadcasts the vehicle clock. The time goes to each client's
/// control queue, which closes a client that leaves it full (`super::live`), so it is sent at
/// 20 Hz, not per cycle: a client stuck for up to about 12 s stays connected.
const TIME_EVERY_S: f64 = 0.05;
/// How often `/assist/shells` goes out (each is a few thousand triangles).
const SHELLS_EVERY_S: f64 = 0.2;

/// One of the log's channels: its topic, schema and message encoding. The MCAP file and the
/// live stream (`super::live`) both take their channels from [`channel_table`].
pub struct ChannelSpec {
    /// The topic.
    pub topic: &'static str,
    /// The schema, under the name the log gives it.
    pub schema: foxglove::Schema,
    /// `protobuf` or `json`.
    pub encoding: String,
}

/// Every channel the log has, in one table.
pub fn channel_table() -> anyhow::Result<Vec<ChannelSpec>> {
    use foxglove::messages::{CompressedVideo, FrameTransforms, PointCloud, PoseInFrame, SceneUpdate};
    let schemas: [(&'static str, Option<foxglove::Schema>, String); 13] = [
        (topics::TF, FrameTransforms::get_schema(), FrameTransforms::get_message_encoding()),
        (topics::POSE, PoseInFrame::get_schema(), PoseInFrame::get_message_encoding()),
        (topics::POINTS, PointCloud::get_schema(), PointCloud::get_message_encoding()),
        (topics::MAP, SceneUpdate::get_schema(), SceneUpdate::get_message_encoding()),
        (topics::ARROWS, SceneUpdate::get_schema(), SceneUpdate::get_message_encoding()),
        (topics::RANGES, SceneUpdate::get_schema(), SceneUpdate::get_message_encoding()),
        (topics::SHELLS, SceneUpdate::get_schema(), SceneUpdate::get_message_encoding()),
        (topics::INPUT, InputJson::get_schema(), InputJson::get_message_encoding()),
        (topics::REFERENCE, ReferenceJson::get_schema(), ReferenceJson::get_message_encoding()),
        (topics::STATUS, StatusJson::get_schema(), StatusJson::get_message_encoding()),
        (topics::CONFIG, ConfigJson::get_schema(), ConfigJson::get_message_encoding()),
        (topics::VEHICLE, VehicleJson::get_schema(), VehicleJson::get_message_encoding()),
        (topics::CAMERA, CompressedVideo::get_schema(), CompressedVideo::get_message_encoding()),
    ];
    schemas
        .into_iter()
        .map(|(topic, schema, encoding)| {
            let mut schema = schema.with_context(|| format!("{topic}: no schema"))?;
            // Our own JSON types go by the project's name, not Rust's module path.
            if let Some((_, short)) = schema.name.rsplit_once("::") {
                schema.name = format!("groundstation.{short}");
            }
            Ok(ChannelSpec { topic, schema, encoding })
        })
        .collect()
}

/// Every channel's metadata: the payloads' format version.
pub fn format_metadata() -> BTreeMap<String, String> {
    BTreeMap::from([(FORMAT_KEY.to_owned(), FORMAT_VERSION.to_string())])
}

/// The MCAP file a log goes to.
struct LogFile {
    path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
}

impl LogFile {
    /// Creates `path` (and its folder) and writes the header and channels.
    fn create(path: &Path) -> anyhow::Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("{}: creating the log folder", dir.display()))?;
        }
        let file = File::create(path).with_context(|| format!("{}: creating the log", path.display()))?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_BYTES))
            // zstd's fastest level: point coordinates compress little whatever the level.
            .compression_level(1)
            .profile("")
            .library(format!("groundstation {}", env!("CARGO_PKG_VERSION")));
        let mut mcap =
            options.create(BufWriter::new(file)).with_context(|| format!("{}: MCAP header", path.display()))?;
        let metadata = format_metadata();
        let mut channels = BTreeMap::new();
        for spec in channel_table()? {
            let id = mcap.add_schema(&spec.schema.name, &spec.schema.encoding, &spec.schema.data)?;
            channels.insert(spec.topic, mcap.add_channel(id, spec.topic, &spec.encoding, &metadata)?);
        }
        Ok(Self { path: path.to_owned(), mcap, channels, sequence: 0 })
    }

    fn write(&mut self, topic: &'static str, ns: u64, data: &[u8]) -> anyhow::Result<()> {
        let channel_id = *self.channels.get(topic).with_context(|| format!("{topic}: no such channel"))?;
        self.sequence = self.sequence.wrapping_add(1);
        let header =
            mcap::records::MessageHeader { channel_id, sequence: self.sequence, log_time: ns, publish_time: ns };
        self.mcap
            .write_to_known_channel(&header, data)
            .with_context(|| format!("{}: writing {topic}", self.path.display()))
    }
}

/// The log's frames, encoded once and written to the MCAP file, the live view, or both.
pub struct LogWriter {
    file: Option<LogFile>,
    live: Option<LiveStream>,
    status_every: Every,
    last_status: Option<(link::LinkState, link::Failsafe)>,
    shells_every: Every,
    time_every: Every,
    buf: Vec<u8>,
    /// Messages written.
    pub messages: u64,
}

impl LogWriter {
    /// Creates the log at `path` (and its folder), if one is asked for, and streams to `live`,
    /// if given.
    pub fn create(path: Option<&Path>, live: Option<LiveStream>) -> anyhow::Result<Self> {
        let file = path.map(LogFile::create).transpose()?;
        Ok(Self {
            file,
            live,
            status_every: Every::new(STATUS_EVERY_S),
            last_status: None,
            shells_every: Every::new(SHELLS_EVERY_S),
            time_every: Every::new(TIME_EVERY_S),
            buf: Vec::new(),
            messages: 0,
        })
    }

    fn raw(&mut self, topic: &'static str, time_s: f64, data: &[u8]) -> anyhow::Result<()> {
        let ns = convert::nanos(time_s);
        if let Some(file) = &mut self.file {
            file.write(topic, ns, data)?;
        }
        if let Some(live) = &self.live {
            live.message(topic, ns, data);
        }
        self.messages += 1;
        Ok(())
    }

    /// One message of a type that encodes itself (protobuf, or JSON with its schema).
    fn encoded(&mut self, topic: &'static str, time_s: f64, message: &impl Encode) -> anyhow::Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        message.encode(&mut buf).map_err(|e| anyhow::anyhow!("{topic}: encoding: {e}"))?;
        let written = self.raw(topic, time_s, &buf);
        self.buf = buf;
        written
    }

    /// One control cycle's topics.
    pub fn cycle(&mut self, r: &CycleRecord, link_name: &str) -> anyhow::Result<()> {
        let t = r.state.time_s;
        if let (Some(live), true) = (&self.live, self.time_every.due(t)) {
            live.time(convert::nanos(t));
        }
        self.encoded(topics::TF, t, &convert::transforms(&r.state))?;
        self.encoded(topics::POSE, t, &convert::vehicle_pose(&r.state))?;
        self.encoded(topics::INPUT, t, &r.input)?;
        self.encoded(topics::REFERENCE, t, &r.reference)?;
        let (v_in, v_ref) = (vector(&r.input.v_in), vector(&r.reference.v_ref));
        self.encoded(topics::ARROWS, t, &convert::arrows(&r.state, &v_in, &v_ref))?;
        self.encoded(topics::RANGES, t, &convert::ranges(&r.state, &r.reference.ranges()))?;
        if self.shells_every.due(t) {
            self.encoded(topics::SHELLS, t, &convert::shells(&r.state, &r.shells))?;
        }
        // On the clock, and at once when the link's state or failsafe changes.
        let now = Some((r.link.state, r.link.failsafe));
        let changed = now != self.last_status;
        if self.status_every.due_or(t, changed) {
            self.last_status = now;
            self.encoded(topics::STATUS, t, &StatusJson { link: link_name.to_owned(), status: r.link })?;
        }
        Ok(())
    }

    /// A flight controller's report.
    pub fn vehicle(&mut self, time_s: f64, report: &VehicleJson) -> anyhow::Result<()> {
        self.encoded(topics::VEHICLE, time_s, report)
    }

    /// One scan.
    pub fn scan(&mut self, r: &ScanRecord) -> anyhow::Result<()> {
        self.encoded(topics::POINTS, r.received_s, &convert::point_cloud(&r.scan))
    }

    /// The occupied voxels now.
    pub fn map(&mut self, time_s: f64, voxels: &[crate::flight::map::Cube]) -> anyhow::Result<()> {
        self.encoded(topics::MAP, time_s, &convert::occupied(time_s, voxels))
    }

    /// One access unit of the front camera, received at `time_s` (vehicle clock).
    pub fn video(&mut self, time_s: f64, annex_b: &[u8]) -> anyhow::Result<()> {
        let message = foxglove::messages::CompressedVideo {
            timestamp: Some(convert::timestamp(time_s)),
            frame_id: topics::CAMERA_FRAME.to_owned(),
            data: bytes::Bytes::copy_from_slice(annex_b),
            format: "h264".to_owned(),
        };
        self.encoded(topics::CAMERA, time_s, &message)
    }

    /// The settings flown.
    pub fn settings(&mut self, time_s: f64, settings: &ConfigJson) -> anyhow::Result<()> {
        self.encoded(topics::CONFIG, time_s, settings)
    }

    /// Writes the recorder's counts as metadata, the summary and the footer; returns the log's
    /// path, if there is a log. The live view closes with it.
    pub fn finish(self, counts: BTreeMap<String, String>) -> anyhow::Result<Option<PathBuf>> {
        let Some(mut file) = self.file else { return Ok(None) };
        file.mcap.write_metadata(&mcap::records::Metadata { name: "recorder".into(), metadata: counts })?;
        file.mcap.finish().with_context(|| format!("{}: finishing the log", file.path.display()))?;
        Ok(Some(file.path))
    }
}
