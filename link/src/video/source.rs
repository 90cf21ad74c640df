//! The two network sources. Each runs its socket in a tokio task on a thread of its own (at
//! background priority: a video stream must never take the control loop's core) and hands
//! access units to [`VideoSource::next_frame`] through a queue of [`QUEUE_FRAMES`]. When the
//! queue is full the newest unit is dropped, counted, and the next one that fits is marked
//! [`EncodedFrame::after_loss`], since the pictures after a dropped one cannot be decoded until
//! an IDR.
//!
//! - [`PaveTcpSource`] connects to the drone's TCP 5555 and reads PaVE frames
//!   ([`super::pave::PaveReader`]); a lost or refused connection is tried again every
//!   [`RECONNECT_EVERY`], counted.
//! - [`RtpUdpSource`] binds a UDP port and takes RTP/H.264 from one sender: the address it was
//!   given, or else the first that sends; datagrams from any other address are counted and
//!   dropped before they are parsed ([`super::rtp::RtpH264Receiver`] then holds the stream to
//!   one SSRC and payload type).

use std::net::{IpAddr, SocketAddr};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use tokio::io::AsyncReadExt;
use tokio::sync::watch;

use super::pave::PaveReader;
use super::rtp::RtpH264Receiver;
use super::{h264, EncodedFrame, SourceCounters, VideoSource};
use crate::error::network;
use crate::LinkError;

/// Which source to open: what the command line picks for a vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VideoSourceSpec {
    /// PaVE over TCP from this address (the AR.Drone's `192.168.1.1:5555`).
    Pave(SocketAddr),
    /// RTP/H.264 on this bound UDP address, from `sender` (the first sender when `None`).
    Rtp {
        /// Where to listen (`0.0.0.0:5600`).
        bind: SocketAddr,
        /// The camera's address.
        sender: Option<IpAddr>,
    },
}

impl VideoSourceSpec {
    /// Opens the source (starts its socket's task).
    pub fn open(self) -> Result<Box<dyn VideoSource>, LinkError> {
        Ok(match self {
            Self::Pave(address) => Box::new(PaveTcpSource::connect(address)?),
            Self::Rtp { bind, sender } => Box::new(RtpUdpSource::bind(bind, sender, super::rtp::DEFAULT_PAYLOAD_TYPE)?),
        })
    }
}

impl std::fmt::Display for VideoSourceSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Pave(address) => write!(f, "PaVE tcp://{address}"),
            Self::Rtp { bind, .. } => write!(f, "RTP udp://{bind}"),
        }
    }
}

/// Access units a source holds for the feed before it drops.
pub const QUEUE_FRAMES: usize = 8;
/// How often a lost video connection is tried again.
pub const RECONNECT_EVERY: Duration = Duration::from_millis(500);
/// How long a connection attempt may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);
/// An RTP source counts as connected while packets came within this.
const RTP_LIVE_WITHIN: Duration = Duration::from_secs(1);

/// The part shared between a source's task and its handle.
struct Shared {
    counters: Mutex<SourceCounters>,
}

impl Shared {
    fn update(&self, f: impl FnOnce(&mut SourceCounters)) {
        f(&mut self.counters.lock().unwrap_or_else(PoisonError::into_inner));
    }

    fn snapshot(&self) -> SourceCounters {
        self.counters.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }
}

/// The next frame off a source's queue, waiting at most `timeout`; `what` names the source
/// when its feeding end has gone.
fn receive(
    frames: &Receiver<EncodedFrame>,
    timeout: Duration,
    what: &'static str,
) -> Result<Option<EncodedFrame>, LinkError> {
    match frames.recv_timeout(timeout) {
        Ok(frame) => Ok(Some(frame)),
        Err(RecvTimeoutError::Timeout) => Ok(None),
        Err(RecvTimeoutError::Disconnected) => Err(LinkError::Stopped(what)),
    }
}

/// Hands frames to the queue; remembers a drop so the next frame says so.
struct Outlet {
    queue: SyncSender<EncodedFrame>,
    shared: Arc<Shared>,
    lost_since_last: bool,
}

impl Outlet {
    /// False when the handle is gone (the task should end).
    fn send(&mut self, mut frame: EncodedFrame) -> bool {
        frame.after_loss |= std::mem::replace(&mut self.lost_since_last, false);
        // Counted under the counters' lock, held across the send: the decoder reads the
        // counters after taking a frame, so it never sees a frame it was not yet told of.
        let mut sent = Ok(());
        self.shared.update(|c| {
            sent = self.queue.try_send(frame);
            match sent {
                Ok(()) => c.frames += 1,
                Err(TrySendError::Full(_)) => c.dropped_full += 1,
                Err(TrySendError::Disconnected(_)) => {}
            }
        });
        match sent {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.lost_since_last = true;
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        }
    }
}

/// The handle both sources share: the queue's far end, the counters, the task's thread.
struct Running {
    frames: Receiver<EncodedFrame>,
    shared: Arc<Shared>,
    stop: watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Running {
    fn spawn<F, Fut>(name: &str, task: F) -> Result<Self, LinkError>
    where
        F: FnOnce(Outlet, watch::Receiver<bool>) -> Fut + Send + 'static,
        Fut: std::future::Future<Output = ()>,
    {
        let (queue, frames) = sync_channel(QUEUE_FRAMES);
        let shared = Arc::new(Shared { counters: Mutex::new(SourceCounters::default()) });
        let (stop, stopped) = watch::channel(false);
        let outlet = Outlet { queue, shared: Arc::clone(&shared), lost_since_last: false };
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(network("starting the video source's runtime"))?;
        let thread = std::thread::Builder::new()
            .name(name.to_owned())
            .spawn(move || {
                if let Err(e) = crate::background::run_in_background() {
                    outlet.shared.update(|c| c.last_problem = Some(format!("background priority refused: {e}")));
                }
                runtime.block_on(task(outlet, stopped));
            })
            .map_err(network("starting the video source's thread"))?;
        Ok(Self { frames, shared, stop, thread: Some(thread) })
    }

    fn next_frame(&mut self, timeout: Duration, what: &'static str) -> Result<Option<EncodedFrame>, LinkError> {
        receive(&self.frames, timeout, what)
    }

    fn counters(&self) -> SourceCounters {
        self.shared.snapshot()
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        // The task may already have ended (its receiver gone): nothing to tell then.
        self.stop.send_replace(true);
        if let Some(thread) = self.thread.take() {
            if thread.join().is_err() {
                self.shared.update(|c| c.last_problem = Some("the video source's thread panicked".to_owned()));
            }
        }
    }
}

/// A source the caller feeds (a replay's player hands it a log's frames as it passes them):
/// the same queue and loss rule as the network sources, without a socket.
pub struct PushedSource {
    name: String,
    frames: Receiver<EncodedFrame>,
    shared: Arc<Shared>,
}

/// The feeding end of a [`PushedSource`].
pub struct FramePusher {
    outlet: Outlet,
}

impl FramePusher {
    /// Queues a frame (dropped, counted, when the queue is full); false when the source is gone.
    pub fn push(&mut self, frame: EncodedFrame) -> bool {
        self.outlet.send(frame)
    }

    /// Says that frames before the next one pushed were left out (a seek): the decoder then
    /// waits for an IDR.
    pub fn mark_loss(&mut self) {
        self.outlet.lost_since_last = true;
    }
}

/// A source named `name` that holds up to `capacity` frames pushed into it.
pub fn pushed(name: &str, capacity: usize) -> (PushedSource, FramePusher) {
    let (queue, frames) = sync_channel(capacity);
    let shared =
        Arc::new(Shared { counters: Mutex::new(SourceCounters { connected: true, ..SourceCounters::default() }) });
    let outlet = Outlet { queue, shared: Arc::clone(&shared), lost_since_last: false };
    (PushedSource { name: name.to_owned(), frames, shared }, FramePusher { outlet })
}

impl VideoSource for PushedSource {
    fn describe(&self) -> String {
        self.name.clone()
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Option<EncodedFrame>, LinkError> {
        receive(&self.frames, timeout, "the pushed video source's feeder")
    }

    fn counters(&self) -> SourceCounters {
        self.shared.snapshot()
    }
}

/// Waits `period`, or less if told to stop; true when told to stop.
async fn pause(period: Duration, stop: &mut watch::Receiver<bool>) -> bool {
    tokio::select! {
        _ = tokio::time::sleep(period) => *stop.borrow(),
        _ = stop.changed() => true,
    }
}

/// The AR.Drone's video: PaVE frames over TCP.
pub struct PaveTcpSource {
    address: SocketAddr,
    running: Running,
}

impl PaveTcpSource {
    /// Starts reading from `address` (the drone's `192.168.1.1:5555`), connecting again
    /// whenever the connection is lost.
    pub fn connect(address: SocketAddr) -> Result<Self, LinkError> {
        let running = Running::spawn("video-pave", move |outlet, stop| pave_task(address, outlet, stop))?;
        Ok(Self { address, running })
    }
}

impl VideoSource for PaveTcpSource {
    fn describe(&self) -> String {
        format!("PaVE tcp://{}", self.address)
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Option<EncodedFrame>, LinkError> {
        self.running.next_frame(timeout, "the PaVE video source")
    }

    fn counters(&self) -> SourceCounters {
        self.running.counters()
    }
}

async fn pave_task(address: SocketAddr, mut outlet: Outlet, mut stop: watch::Receiver<bool>) {
    let shared = Arc::clone(&outlet.shared);
    let mut first = true;
    let mut connected_before = false;
    let mut buffer = vec![0u8; 64 * 1024];
    loop {
        if *stop.borrow() {
            return;
        }
        if !first && pause(RECONNECT_EVERY, &mut stop).await {
            return;
        }
        let stream = match tokio::time::timeout(CONNECT_TIMEOUT, tokio::net::TcpStream::connect(address)).await {
            Ok(Ok(stream)) => stream,
            Ok(Err(e)) => {
                shared.update(|c| c.last_problem = Some(format!("connecting to {address}: {e}")));
                first = false;
                continue;
            }
            Err(_) => {
                shared.update(|c| c.last_problem = Some(format!("connecting to {address}: timed out")));
                first = false;
                continue;
            }
        };
        // A reconnect is a connection made after one was lost, not the first that succeeds.
        if connected_before {
            shared.update(|c| c.reconnects += 1);
        }
        connected_before = true;
        first = false;
        // Whatever came before this connection is gone.
        outlet.lost_since_last = true;
        shared.update(|c| c.connected = true);
        let mut stream = stream;
        let mut reader = PaveReader::new();
        let mut rejected_before = 0;
        let mut last_number: Option<u32> = None;
        let ended = loop {
            let read = tokio::select! {
                read = stream.read(&mut buffer) => read,
                _ = stop.changed() => return,
            };
            let n = match read {
                Ok(0) => break "the drone closed the video connection".to_owned(),
                Ok(n) => n,
                Err(e) => break format!("reading video from {address}: {e}"),
            };
            shared.update(|c| c.bytes += n as u64);
            reader.push(&buffer[..n]);
            loop {
                match reader.next_frame() {
                    Ok(Some(frame)) => {
                        let header = frame.header;
                        // The drone numbers its frames one by one: a jump means frames were
                        // lost before they reached the socket.
                        if let Some(last) = last_number {
                            let missing = header.frame_number.wrapping_sub(last).wrapping_sub(1);
                            if missing != 0 && missing < u32::MAX / 2 {
                                outlet.lost_since_last = true;
                                shared.update(|c| c.lost += u64::from(missing));
                            }
                        }
                        last_number = Some(header.frame_number);
                        let keyframe = h264::holds_idr(&frame.payload);
                        let sent = outlet.send(EncodedFrame {
                            keyframe,
                            after_loss: false,
                            show: Some((u32::from(header.display_width), u32::from(header.display_height))),
                            capture_s: f64::from(header.timestamp_ms) / 1000.0,
                            received: Instant::now(),
                            number: u64::from(header.frame_number),
                            annex_b: frame.payload,
                        });
                        if !sent {
                            return;
                        }
                    }
                    Ok(None) => break,
                    Err(rejection) => {
                        // A refused header means a frame is lost.
                        outlet.lost_since_last = true;
                        shared.update(|c| c.last_problem = Some(rejection.to_string()));
                    }
                }
            }
            let rejected = reader.counters().rejected;
            if rejected != rejected_before {
                shared.update(|c| c.rejected += rejected - rejected_before);
                rejected_before = rejected;
            }
        };
        shared.update(|c| {
            c.connected = false;
            c.last_problem = Some(ended);
        });
    }
}

/// RTP/H.264 on a UDP port, from one sender.
pub struct RtpUdpSource {
    local: SocketAddr,
    running: Running,
}

impl RtpUdpSource {
    /// Binds `bind` (`0.0.0.0:5600` for a vehicle's camera; loopback in tests) and takes the
    /// stream of `payload_type` from `sender` (any address's first sender when `None`).
    pub fn bind(bind: SocketAddr, sender: Option<IpAddr>, payload_type: u8) -> Result<Self, LinkError> {
        let socket = std::net::UdpSocket::bind(bind).map_err(network("binding the RTP video port"))?;
        socket.set_nonblocking(true).map_err(network("setting the RTP video port non-blocking"))?;
        let local = socket.local_addr().map_err(network("reading the RTP video port's address"))?;
        let running =
            Running::spawn("video-rtp", move |outlet, stop| rtp_task(socket, sender, payload_type, outlet, stop))?;
        Ok(Self { local, running })
    }

    /// The bound address (its port when bound to 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }
}

impl VideoSource for RtpUdpSource {
    fn describe(&self) -> String {
        format!("RTP udp://{}", self.local)
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Option<EncodedFrame>, LinkError> {
        self.running.next_frame(timeout, "the RTP video source")
    }

    fn counters(&self) -> SourceCounters {
        self.running.counters()
    }
}

async fn rtp_task(
    socket: std::net::UdpSocket,
    sender: Option<IpAddr>,
    payload_type: u8,
    mut outlet: Outlet,
    mut stop: watch::Receiver<bool>,
) {
    let shared = Arc::clone(&outlet.shared);
    let socket = match tokio::net::UdpSocket::from_std(socket) {
        Ok(socket) => socket,
        Err(e) => {
            shared.update(|c| c.last_problem = Some(format!("the RTP video port: {e}")));
            return;
        }
    };
    let mut sender = sender;
    let mut receiver = RtpH264Receiver::new(payload_type);
    let mut units = Vec::new();
    let mut buffer = vec![0u8; 65_536];
    let mut last_packet: Option<Instant> = None;
    let mut strays = 0u64;
    let mut number = 0u64;
    loop {
        let received = tokio::select! {
            received = socket.recv_from(&mut buffer) => Some(received),
            _ = tokio::time::sleep(RTP_LIVE_WITHIN) => None,
            _ = stop.changed() => return,
        };
        let Some(received) = received else {
            if last_packet.is_some_and(|at| at.elapsed() >= RTP_LIVE_WITHIN) {
                shared.update(|c| c.connected = false);
            }
            continue;
        };
        let (n, from) = match received {
            Ok(received) => received,
            Err(e) => {
                shared.update(|c| c.last_problem = Some(format!("receiving RTP: {e}")));
                continue;
            }
        };
        let ours = *sender.get_or_insert(from.ip());
        if from.ip() != ours {
            strays += 1;
            shared.update(|c| {
                c.rejected += 1;
                c.last_problem = Some(format!("a datagram from {from}, not the camera's {ours}"));
            });
            continue;
        }
        last_packet = Some(Instant::now());
        shared.update(|c| {
            c.bytes += n as u64;
            c.connected = true;
        });
        if let Err(rejection) = receiver.push(&buffer[..n], &mut units) {
            shared.update(|c| c.last_problem = Some(rejection.to_string()));
        }
        let now = receiver.counters();
        shared.update(|c| {
            c.rejected = strays + now.malformed + now.foreign + now.late;
            c.lost = now.lost + now.broken_units;
            c.reconnects = now.ssrc_changes;
        });
        for unit in units.drain(..) {
            number += 1;
            let frame = EncodedFrame {
                keyframe: h264::holds_idr(&unit.annex_b),
                after_loss: unit.after_loss,
                show: None,
                capture_s: unit.ticks as f64 / f64::from(super::rtp::CLOCK_HZ),
                received: Instant::now(),
                number,
                annex_b: unit.annex_b,
            };
            if !outlet.send(frame) {
                return;
            }
        }
    }
}
