//! `groundstation replay LOG.mcap`: the console on a flight log. A player thread takes the
//! control loop's place: it drives a [`ReplayLink`] over the log (the log behind the `Link`
//! abstraction) at the chosen speed (0.25x to 8x), seeks where the timeline is clicked, and sends the window the same [`Telemetry`] a live flight does, so
//! the 3-D view, panels and plots are the live ones (a MAVLink flight's vehicle panel and radar
//! too, from `/link/vehicle`). Clouds are fetched through the MCAP index as
//! the newest one changes.
//!
//! What-if: every frame the player flies one [`FlightCycle::fly`] on the replay link with the
//! logged cycle's demand, under the settings in the assist panel (the log's own, plus any
//! `--what-if` overrides); once they differ from the log's, the re-run `V_ref` is drawn beside
//! the logged one (a yellow arrow, a yellow plot line). A cloud the log cannot give back is
//! said on the status bar.

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use assist::VerticalRanges;
use link::replay::{RecordedFlight, ReplayLink};
use link::{Link, LinkStatus, Scene};

use super::input::gate::GateState;
use super::input::pilot::PilotLimits;
use super::input::Pilot;
use super::protocol::{ReplayCommand, ReplayState, Telemetry, ToControl};
use super::remote;
use super::{ConsoleOptions, ExitReport, Vehicle};
use crate::flight::record::{vector, ConfigJson};
use crate::flight::stats::PeriodSummary;
use crate::flight::{FlightCycle, Nearest, PilotDemand};
use crate::log::info::{markers, Marker};
use crate::log::live::{LiveHooks, LiveReport, LiveStream, PlayerState};
use crate::log::reader::{Log, MessageCursor};
use crate::log::whatif;

/// The replay speeds offered.
pub const SPEEDS: [f64; 6] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0];
/// Player period.
const PERIOD: Duration = Duration::from_millis(20);

/// What `replay` was asked to do.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The log.
    pub log: PathBuf,
    /// `--what-if` overrides.
    pub overrides: Vec<(String, String)>,
    /// Window width.
    pub width: u32,
    /// Window height.
    pub height: u32,
    /// Close after this many seconds.
    pub exit_after_s: Option<f64>,
    /// Save the last frame here.
    pub screenshot: Option<PathBuf>,
    /// The usage log and its interval.
    pub stats: Option<(PathBuf, f64)>,
    /// Stream the log live over the Foxglove WebSocket protocol, its playback bar driving the
    /// player.
    pub live: Option<crate::log::live::LiveOptions>,
}

/// A replay streamed live: the log's own messages, as the player passes them.
struct LiveReplay {
    stream: LiveStream,
    cursor: Option<MessageCursor>,
    /// Log time streamed up to, ns.
    published_ns: u64,
    /// The timeline jumped: the latched topics go out again from the new time.
    seeked: bool,
    shared: Arc<remote::SharedPlayer>,
    last_state: Option<PlayerState>,
}

impl LiveReplay {
    /// Streams the log's messages up to `t_ns` and the player's state.
    fn publish(&mut self, log: &Log, t_ns: u64, state: PlayerState) -> anyhow::Result<()> {
        if self.seeked || t_ns < self.published_ns || self.cursor.is_none() {
            for topic in crate::log::live::LATCHED {
                if let Some((at, data)) = log.latest_raw(topic, t_ns)? {
                    self.stream.message(topic, at, &data);
                }
            }
            self.cursor = Some(log.cursor(t_ns.saturating_add(1))?);
            self.seeked = false;
        } else if let Some(cursor) = &mut self.cursor {
            let stream = &self.stream;
            cursor.until(t_ns, |topic, at, data| stream.message(topic, at, data))?;
        }
        self.published_ns = t_ns;
        self.stream.time(t_ns);
        self.shared.set(state);
        if self
            .last_state
            .is_none_or(|s| s.playing != state.playing || s.ended != state.ended || s.speed != state.speed)
        {
            self.stream.player(&state);
        }
        self.last_state = Some(state);
        Ok(())
    }
}

/// The log's video, handed to the console's decoder as the player passes it.
struct ReplayVideo {
    pusher: link::video::FramePusher,
    cursor: Option<MessageCursor>,
    /// Log time handed out up to, ns.
    shown_ns: u64,
    /// The timeline jumped: start again from the IDR at or before the new time.
    seeked: bool,
    number: u64,
}

/// Frames a seek may hand the decoder at once (from the IDR before the seek point to it).
const VIDEO_QUEUE: usize = 256;

impl ReplayVideo {
    /// Hands the decoder the log's units up to `t_ns`; after a seek, from the newest IDR at or
    /// before it, so the picture shown is the one of `t_ns`.
    fn advance(&mut self, log: &Log, t_ns: u64) -> anyhow::Result<()> {
        if self.seeked || t_ns < self.shown_ns || self.cursor.is_none() {
            self.seeked = false;
            self.cursor = log.video_cursor_at(t_ns)?;
            if self.cursor.is_none() {
                self.shown_ns = t_ns;
                return Ok(());
            }
            self.pusher.mark_loss();
        }
        let Some(cursor) = &mut self.cursor else { return Ok(()) };
        for (at, annex_b) in cursor.video_until(t_ns)? {
            self.number += 1;
            self.pusher.push(link::video::EncodedFrame {
                keyframe: link::video::h264::holds_idr(&annex_b),
                after_loss: false,
                show: None,
                capture_s: crate::log::convert::seconds(at),
                received: Instant::now(),
                number: self.number,
                annex_b,
            });
        }
        self.shown_ns = t_ns;
        Ok(())
    }
}

/// A log as the replay link plays it.
pub struct LogFlight {
    /// The log.
    pub log: Log,
    states: Vec<link::VehicleState>,
}

impl LogFlight {
    /// Wraps an opened log.
    pub fn new(log: Log) -> Self {
        let states = log.cycles.iter().map(|c| c.state).collect();
        Self { log, states }
    }
}

impl RecordedFlight for LogFlight {
    fn states(&self) -> &[link::VehicleState] {
        &self.states
    }

    fn scan_time_at(&self, t_s: f64) -> Option<f64> {
        let times = &self.log.scan_times;
        times.partition_point(|t| *t <= t_s).checked_sub(1).map(|i| times[i])
    }

    fn scan_at(&self, t_s: f64) -> Result<Option<(f64, link::Scan)>, link::LinkError> {
        self.log
            .scan_at(t_s)
            .map_err(|e| link::LinkError::Replay { what: format!("the cloud at {t_s:.2} s"), source: Some(e.into()) })
    }

    fn status_at(&self, t_s: f64) -> LinkStatus {
        let s = self.log.statuses.iter().rev().find(|(t, _)| *t <= t_s).map(|(_, s)| s);
        s.map_or(LinkStatus::simulated(), |s| s.status)
    }

    fn ranges_at(&self, index: usize) -> VerticalRanges {
        self.log.cycles.get(index).map(|c| c.reference.ranges()).unwrap_or_default()
    }
}

/// The player.
struct Player {
    link: ReplayLink<LogFlight>,
    markers: Arc<Vec<Marker>>,
    logged: ConfigJson,
    cycle: FlightCycle,
    config_error: Option<String>,
    /// The log's flight-controller reports, by time.
    vehicle: Vec<(f64, Arc<link::mavlink::report::VehicleReport>)>,
    live: Option<LiveReplay>,
    video: Option<ReplayVideo>,
}

impl Player {
    fn new(log: Log, overrides: &[(String, String)]) -> anyhow::Result<Self> {
        let logged = log
            .configs
            .first()
            .map(|(_, c)| c.clone())
            .unwrap_or(ConfigJson { config: assist::AssistConfig::default(), angle: None });
        let cycle = whatif::cycle_for(&logged, overrides)?;
        let name = format!("log {}", log.path.display());
        let vehicle = log.vehicle.iter().map(|(t, v)| (*t, Arc::new(v.report.clone()))).collect();
        Ok(Self {
            vehicle,
            markers: Arc::new(markers(&log)),
            link: ReplayLink::new(LogFlight::new(log), &name)?,
            logged,
            cycle,
            config_error: None,
            live: None,
            video: None,
        })
    }

    fn handle(&mut self, message: ToControl) {
        match message {
            ToControl::Replay(ReplayCommand::Seek(t)) => {
                self.link.seek(t);
                if let Some(live) = &mut self.live {
                    live.seeked = true;
                }
                if let Some(video) = &mut self.video {
                    video.seeked = true;
                }
            }
            ToControl::Replay(ReplayCommand::Play(on)) => self.link.play(on),
            ToControl::Replay(ReplayCommand::Speed(s)) => {
                self.link.set_speed(s.clamp(SPEEDS[0], SPEEDS[SPEEDS.len() - 1]))
            }
            ToControl::Config(config) => match self.cycle.reconfigure(*config) {
                Ok(()) => self.config_error = None,
                Err(e) => self.config_error = Some(e.to_string()),
            },
            // A log is not flown: sticks, requests and resets do not apply.
            ToControl::Stick(_)
            | ToControl::Remote(_)
            | ToControl::Request(_)
            | ToControl::Reset
            | ToControl::AssistEnabled(_)
            | ToControl::Quit => {}
        }
    }

    /// The newest flight-controller report at or before `time_s`.
    fn vehicle_at(&self, time_s: f64) -> Option<Arc<link::mavlink::report::VehicleReport>> {
        let after = self.vehicle.partition_point(|(t, _)| *t <= time_s);
        after.checked_sub(1).map(|i| Arc::clone(&self.vehicle[i].1))
    }

    /// Shows the cycle at the playback time, then advances by `dt_s` of wall time.
    fn frame(&mut self, dt_s: f64) -> Telemetry {
        let c = self.link.flight().log.cycles[self.link.index()].clone();
        let flown = self.cycle.fly(&mut self.link, dt_s, |_, _| PilotDemand::logged(&c.input, &c.reference), None);
        // In angle mode the re-run A_ref is shown as its velocity, as the logged V_ref is.
        let edited = *self.cycle.config() != self.logged.config;
        let what_if_mps = edited.then_some(flown.outcome.reference_mps);
        let (start_s, end_s) = self.link.span_s();
        let mut notice =
            flown.command_error.map(|e| e.to_string()).or_else(|| self.link.read_error().map(str::to_owned));
        if let Some(video) = &mut self.video {
            let t_ns = crate::log::convert::nanos(self.link.time_s());
            if let Err(e) = video.advance(&self.link.flight().log, t_ns) {
                notice = Some(format!("video: {e:#}"));
            }
        }
        let live = self.live.as_mut().map(|live| {
            let state = PlayerState {
                playing: self.link.playing(),
                ended: self.link.time_s() >= end_s,
                time_ns: crate::log::convert::nanos(self.link.time_s()),
                speed: self.link.speed(),
            };
            if let Err(e) = live.publish(&self.link.flight().log, state.time_ns, state) {
                notice = Some(format!("live view: {e:#}"));
            }
            let view = live.stream.view();
            LiveReport { url: view.url(), clients: view.clients(), dropped: 0 }
        });
        Telemetry {
            state: flown.state,
            phase: c.reference.phase,
            gate: GateState::Open,
            source: c.input.source,
            teleop_client: None,
            command_mps: vector(&c.input.v_in),
            reference_mps: vector(&c.reference.v_ref),
            assist_enabled: c.reference.assist_enabled,
            intervention: c.reference.intervention,
            nearest: c
                .reference
                .nearest_m
                .map(|distance_m| Nearest { distance_m, time_to_contact_s: c.reference.time_to_contact_s }),
            ranges: c.reference.ranges(),
            // The cycle holds the new scan's points in the world already.
            scan: flown.scan.is_some().then(|| self.cycle.held().world_scan()),
            period: PeriodSummary::default(),
            stick_age: PeriodSummary::default(),
            step_us: flown.outcome.step_us,
            config_error: self.config_error.clone(),
            notice,
            link: self.link.name().to_owned(),
            link_status: flown.link,
            vehicle: self.vehicle_at(c.state.time_s),
            truth: c.reference.truth,
            mode: c.input.mode,
            output: flown.outcome.output,
            replay: Some(ReplayState {
                time_s: flown.state.time_s,
                start_s,
                end_s,
                playing: self.link.playing(),
                speed: self.link.speed(),
                markers: Arc::clone(&self.markers),
                what_if_mps,
                lost: self.link.flight().log.lost.clone(),
            }),
            live,
        }
    }

    fn run(mut self, inbox: Receiver<ToControl>, outbox: SyncSender<Telemetry>) {
        let mut last = Instant::now();
        loop {
            loop {
                match inbox.try_recv() {
                    Ok(ToControl::Quit) | Err(TryRecvError::Disconnected) => return,
                    Ok(m) => self.handle(m),
                    Err(TryRecvError::Empty) => break,
                }
            }
            let now = Instant::now();
            let telemetry = self.frame((now - last).as_secs_f64());
            last = now;
            match outbox.try_send(telemetry) {
                Ok(()) | Err(TrySendError::Full(_)) => {}
                Err(TrySendError::Disconnected(_)) => return,
            }
            std::thread::sleep(PERIOD);
        }
    }
}

/// Opens the console on the log and runs it until the window closes.
pub fn run(options: ReplayOptions) -> anyhow::Result<ExitReport> {
    let log = Log::open(&options.log)?;
    anyhow::ensure!(!log.cycles.is_empty(), "{}: the log has no whole control cycle", options.log.display());
    if let Some(lost) = &log.lost {
        tracing::warn!("{}: {lost}; replaying what is whole", options.log.display());
    }
    let mut player = Player::new(log, &options.overrides)?;
    let config = player.cycle.config().clone();
    let scene = Scene::parse(
        &format!("name = \"replay\"\n[vehicle]\nradius_m = {}\n", config.vehicle_radius_m),
        std::path::Path::new("(replay)"),
    )?;
    let (to_player, inbox) = std::sync::mpsc::sync_channel(64);
    if let Some(live) = &options.live {
        let (start_s, end_s) = player.link.span_s();
        let shared = Arc::new(remote::SharedPlayer::default());
        let control =
            remote::RemotePlayer::new(to_player.clone(), Arc::clone(&shared), (SPEEDS[0], SPEEDS[SPEEDS.len() - 1]));
        let range = (crate::log::convert::nanos(start_s), crate::log::convert::nanos(end_s));
        let hooks = LiveHooks { player: Some((Arc::new(control), range)), ..LiveHooks::default() };
        let stream = LiveStream::start_announced(live, hooks)?;
        // The cursor is made by the first frame (a seek to where the player stands).
        player.live =
            Some(LiveReplay { stream, cursor: None, published_ns: 0, seeked: true, shared, last_state: None });
    }
    let video = if player.link.flight().log.video.is_empty() {
        None
    } else {
        let (source, pusher) = link::video::pushed(&format!("log {}", crate::log::topics::CAMERA), VIDEO_QUEUE);
        player.video = Some(ReplayVideo { pusher, cursor: None, shown_ns: 0, seeked: true, number: 0 });
        Some(Arc::new(link::video::VideoFeed::start(Box::new(source), false)?))
    };
    let video_feed = video.clone();
    let (outbox, telemetry) = std::sync::mpsc::sync_channel(8);
    let handle = std::thread::Builder::new()
        .name("replay".into())
        .spawn(move || player.run(inbox, outbox))
        .context("starting the replay thread")?;
    let console = ConsoleOptions {
        vehicle: Vehicle::Simulator,
        mode: crate::flight::CommandMode::Velocity,
        on_collision: link::sim::OnCollision::Pass,
        assist: config,
        scene,
        script: None,
        exit_after_s: options.exit_after_s,
        screenshot: options.screenshot,
        stats: options.stats,
        width: options.width,
        height: options.height,
        record: None,
        live: None,
        live_teleop: false,
        video: None,
    };
    let limits = PilotLimits { max_speed_mps: 1.0, max_climb_mps: 1.0, max_yaw_rate_rps: 1.0 };
    let mut app = super::window::ConsoleApp::new(
        console,
        Pilot::new(limits),
        to_player.clone(),
        telemetry,
        Instant::now(),
        video,
    )?;
    let ran = super::window::run(&mut app);
    // The player may have stopped already (the window closing ends it too).
    to_player.send(ToControl::Quit).ok();
    handle.join().map_err(|_| anyhow::anyhow!("the replay thread panicked"))?;
    ran?;
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    let mut report = app.report.take().unwrap_or_default();
    report.video = video_feed.as_deref().map(|feed| super::VideoReport::of(feed, &app));
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::writer::LogWriter;
    use link::video::encode::H264Encoder;
    use link::video::VideoSource as _;

    /// A log of 30 pictures at 10 Hz with an IDR every 10 (at 0.0, 1.0 and 2.0 s).
    fn video_log(path: &std::path::Path) -> Log {
        let mut writer = LogWriter::create(Some(path), None).unwrap();
        let mut encoder = H264Encoder::new(64, 48, 10.0, 200_000, 10).unwrap();
        for i in 0..30u8 {
            let rgba: Vec<u8> = (0..64 * 48).flat_map(|p| [(p as u8).wrapping_add(i * 8), i * 8, 90, 255]).collect();
            let unit = encoder.encode_rgba(&rgba).unwrap();
            writer.video(f64::from(i) * 0.1, &unit.annex_b).unwrap();
        }
        writer.finish(std::collections::BTreeMap::new()).unwrap();
        Log::open(path).unwrap()
    }

    #[test]
    fn a_seek_hands_the_decoder_the_units_from_the_idr_before_it() {
        let path = std::env::temp_dir().join(format!("groundstation-replay-video-{}.mcap", std::process::id()));
        let log = video_log(&path);
        assert_eq!(log.video.len(), 30);
        assert_eq!(log.video.iter().filter(|(_, idr)| *idr).count(), 3, "{:?}", log.video);
        let (mut source, pusher) = link::video::pushed("test", VIDEO_QUEUE);
        let mut video = ReplayVideo { pusher, cursor: None, shown_ns: 0, seeked: true, number: 0 };
        let take = |source: &mut link::video::PushedSource| {
            let mut frames = Vec::new();
            while let Some(f) = source.next_frame(Duration::from_millis(1)).unwrap() {
                frames.push(f);
            }
            frames
        };
        // A seek to 1.45 s: the IDR at 1.0 s and the four after it, 1.1 to 1.4 s.
        video.advance(&log, crate::log::convert::nanos(1.45)).unwrap();
        let frames = take(&mut source);
        let times: Vec<f64> = frames.iter().map(|f| f.capture_s).collect();
        assert_eq!(frames.len(), 5, "{times:?}");
        assert!(frames[0].keyframe && frames[0].after_loss, "from the IDR, the decoder told to wait for it");
        assert!((times[0] - 1.0).abs() < 1e-6 && (times[4] - 1.4).abs() < 1e-6, "{times:?}");
        // Playing on: only what is new.
        video.advance(&log, crate::log::convert::nanos(1.65)).unwrap();
        let frames = take(&mut source);
        assert_eq!(frames.len(), 2);
        assert!(!frames[0].after_loss && !frames[0].keyframe);
        // Back to 0.25 s: from the first IDR again.
        video.advance(&log, crate::log::convert::nanos(0.25)).unwrap();
        let frames = take(&mut source);
        assert_eq!(frames.len(), 3);
        assert!(frames[0].keyframe && frames[0].after_loss);
        std::fs::remove_file(&path).ok();
    }
}
