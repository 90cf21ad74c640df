//! The decoding thread between a [`VideoSource`] and the console: it takes each access unit,
//! keeps a copy for the log (when asked), decodes it and leaves the newest picture where the
//! window takes it. The thread runs at background priority, so a slow decoder costs frames,
//! never control cycles.
//!
//! Loss rule: after a unit marked [`EncodedFrame::after_loss`], or one the decoder refused, the
//! units are skipped (and counted) until one holds an IDR: the pictures in between would refer
//! to ones the decoder never had.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use super::decode::H264Decoder;
use super::{EncodedFrame, Picture, SourceCounters, VideoSource};
use crate::LinkError;

/// Units the log's tap holds between two takes before it drops the oldest.
pub const TAP_FRAMES: usize = 240;
/// Decode times kept for the percentiles.
const TIMES_KEPT: usize = 256;
/// A picture older than this means the stream has stopped ("no video").
pub const STALE_AFTER: Duration = Duration::from_secs(1);

/// The newest picture, with when it was taken, arrived and was decoded.
#[derive(Debug, Clone)]
pub struct FeedPicture {
    /// The pixels.
    pub picture: Picture,
    /// Its number in the stream.
    pub number: u64,
    /// The sender's clock at capture, seconds.
    pub capture_s: f64,
    /// When its unit arrived.
    pub received: Instant,
    /// When its decoding ended.
    pub decoded: Instant,
}

/// What the feed has counted, with its source's counters.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VideoStats {
    /// Where the video comes from.
    pub source: String,
    /// The source's counters.
    pub counters: SourceCounters,
    /// Pictures decoded.
    pub decoded: u64,
    /// Units the decoder refused.
    pub broken: u64,
    /// Units skipped while waiting for an IDR after a loss.
    pub skipped: u64,
    /// Units the decoder took that gave no picture of their own (parameter sets alone, or a
    /// picture still to come).
    pub no_picture: u64,
    /// Units the decoder took from the source: each is decoded, broken, skipped or
    /// `no_picture`, counted under one lock, so the four always add up to it. `counters` is
    /// read from the source after each is taken, so its `frames` is never fewer.
    pub taken: u64,
    /// Units the log's tap dropped because it was not taken in time.
    pub tap_dropped: u64,
    /// Decode time per unit, ms, of the last 256 units, oldest first (the app's statistics take
    /// their percentiles).
    pub decode_ms: Vec<f64>,
    /// Pictures decoded in the last second.
    pub rate_hz: f64,
    /// The decoder's last refusal, or why the feed stopped.
    pub decode_problem: Option<String>,
}

struct Shared {
    latest: Mutex<Option<Arc<FeedPicture>>>,
    stats: Mutex<VideoStats>,
    tap: Option<Mutex<VecDeque<EncodedFrame>>>,
    stop: AtomicBool,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A running decoder of one source.
pub struct VideoFeed {
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl std::fmt::Debug for VideoFeed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoFeed").field("stats", &self.stats()).finish()
    }
}

impl VideoFeed {
    /// Starts decoding `source` on a thread of its own; with `tap`, every unit received is
    /// also kept for [`VideoFeed::take_encoded`] (the recorder's).
    pub fn start(source: Box<dyn VideoSource>, tap: bool) -> Result<Self, LinkError> {
        let decoder = H264Decoder::new()?;
        let shared = Arc::new(Shared {
            latest: Mutex::new(None),
            stats: Mutex::new(VideoStats { source: source.describe(), ..VideoStats::default() }),
            tap: tap.then(|| Mutex::new(VecDeque::with_capacity(TAP_FRAMES))),
            stop: AtomicBool::new(false),
        });
        let inner = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("video-decode".to_owned())
            .spawn(move || decode_loop(source, decoder, &inner))
            .map_err(crate::error::network("starting the video decoder's thread"))?;
        Ok(Self { shared, thread: Some(thread) })
    }

    /// The newest picture, if any has been decoded.
    pub fn latest(&self) -> Option<Arc<FeedPicture>> {
        lock(&self.shared.latest).clone()
    }

    /// Whether a picture came within [`STALE_AFTER`].
    pub fn live(&self) -> bool {
        self.latest().is_some_and(|p| p.decoded.elapsed() < STALE_AFTER)
    }

    /// The counters now.
    pub fn stats(&self) -> VideoStats {
        lock(&self.shared.stats).clone()
    }

    /// Moves the units received since the last take into `out` (nothing without a tap).
    pub fn take_encoded(&self, out: &mut Vec<EncodedFrame>) {
        if let Some(tap) = &self.shared.tap {
            out.extend(lock(tap).drain(..));
        }
    }
}

impl Drop for VideoFeed {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            if thread.join().is_err() {
                lock(&self.shared.stats).decode_problem = Some("the video decoder's thread panicked".to_owned());
            }
        }
    }
}

/// Counts a unit the decoder took, with the source's counters read after it was taken (so they
/// count it too); the caller counts its outcome under the same lock.
fn took<'a>(source: &dyn VideoSource, shared: &'a Shared) -> std::sync::MutexGuard<'a, VideoStats> {
    let counters = source.counters();
    let mut stats = lock(&shared.stats);
    stats.counters = counters;
    stats.taken += 1;
    stats
}

fn decode_loop(mut source: Box<dyn VideoSource>, mut decoder: H264Decoder, shared: &Shared) {
    if let Err(e) = crate::background::run_in_background() {
        lock(&shared.stats).decode_problem = Some(format!("background priority refused: {e}"));
    }
    let mut waiting_for_idr = true;
    let mut decoded_at: VecDeque<Instant> = VecDeque::new();
    while !shared.stop.load(Ordering::Relaxed) {
        let frame = match source.next_frame(Duration::from_millis(100)) {
            Ok(Some(frame)) => frame,
            Ok(None) => {
                let counters = source.counters();
                let now = Instant::now();
                decoded_at.retain(|t| now.duration_since(*t) < Duration::from_secs(1));
                let mut stats = lock(&shared.stats);
                stats.counters = counters;
                stats.rate_hz = decoded_at.len() as f64;
                continue;
            }
            Err(e) => {
                lock(&shared.stats).decode_problem = Some(e.to_string());
                return;
            }
        };
        if let Some(tap) = &shared.tap {
            let mut tap = lock(tap);
            if tap.len() >= TAP_FRAMES {
                tap.pop_front();
                lock(&shared.stats).tap_dropped += 1;
            }
            tap.push_back(frame.clone());
        }
        waiting_for_idr |= frame.after_loss;
        if waiting_for_idr && !frame.keyframe {
            took(source.as_ref(), shared).skipped += 1;
            continue;
        }
        let start = Instant::now();
        let result = decoder.decode(&frame.annex_b, frame.show);
        let end = Instant::now();
        let mut stats = took(source.as_ref(), shared);
        if stats.decode_ms.len() == TIMES_KEPT {
            stats.decode_ms.remove(0);
        }
        stats.decode_ms.push(end.duration_since(start).as_secs_f64() * 1e3);
        match result {
            Ok(Some(picture)) => {
                waiting_for_idr = false;
                stats.decoded += 1;
                decoded_at.push_back(end);
                decoded_at.retain(|t| end.duration_since(*t) < Duration::from_secs(1));
                stats.rate_hz = decoded_at.len() as f64;
                drop(stats);
                let picture = FeedPicture {
                    picture,
                    number: frame.number,
                    capture_s: frame.capture_s,
                    received: frame.received,
                    decoded: end,
                };
                *lock(&shared.latest) = Some(Arc::new(picture));
            }
            Ok(None) => {
                // A parameter-set-only unit, or a picture still to come.
                stats.no_picture += 1;
                waiting_for_idr &= !frame.keyframe;
            }
            Err(e) => {
                stats.broken += 1;
                stats.decode_problem = Some(e.to_string());
                waiting_for_idr = true;
            }
        }
    }
}
