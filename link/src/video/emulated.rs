//! An emulated vehicle camera, shared by our two emulators: a thread (background priority)
//! that takes the vehicle's newest pose from a slot the emulator's physics loop fills, renders
//! the camera's picture through a [`CameraPictures`] the caller gives (the app's is its
//! renderer, off-screen), encodes it to baseline H.264 ([`super::encode`]: an IDR every second,
//! and on request) and hands each picture to a sink: the AR.Drone emulator frames it as PaVE for
//! its TCP clients, the MAVLink emulator packetizes it as RTP to a UDP port. Only while the
//! sink wants pictures (a client is connected) does it render.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use nalgebra::Isometry3;

use super::camera::{CameraModel, CameraPictures};
use super::encode::{EncodedPicture, H264Encoder};
use crate::LinkError;

/// The encoder's target rate, bits per second (the AR.Drone streams 360p at 0.25 to 4 Mbit/s).
const BITRATE_BPS: u32 = 2_000_000;
/// Times kept per kind for the stats.
const TIMES_KEPT: usize = 2000;

/// The camera an emulator streams.
pub struct EmulatedCamera {
    /// Pictures a second.
    pub rate_hz: f64,
    /// The lens and the picture size.
    pub model: CameraModel,
    /// What draws the pictures.
    pub pictures: Box<dyn CameraPictures>,
}

/// What the camera counted, and how long its work took.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraStats {
    /// Pictures rendered, encoded and handed to the sink.
    pub frames: u64,
    /// Pictures clients skipped because they fell behind (the sink's count).
    pub skipped: u64,
    /// Clients that connected (the sink's count).
    pub clients: u64,
    /// Render time per picture, ms, of the last thousand or more, oldest first (the app's
    /// statistics take their percentiles).
    pub render_ms: Vec<f64>,
    /// Encode time per picture, ms, likewise.
    pub encode_ms: Vec<f64>,
    /// The last picture that could not be rendered or encoded, and why.
    pub last_problem: Option<String>,
}

/// What the emulator's loop, the camera thread and the sink share.
pub struct CameraShared {
    pose: Mutex<Option<(Isometry3<f64>, f64)>>,
    /// Clients that want pictures now.
    pub clients: AtomicUsize,
    /// Make the next picture an IDR (a client connected, or fell behind).
    pub want_idr: AtomicBool,
    /// Pictures clients skipped.
    pub skipped: AtomicU64,
    /// Clients that connected.
    pub connected: AtomicU64,
    stop: AtomicBool,
}

impl CameraShared {
    /// A slot with no pose yet and no client.
    pub fn new() -> Arc<Self> {
        Arc::new(Self {
            pose: Mutex::new(None),
            clients: AtomicUsize::new(0),
            want_idr: AtomicBool::new(true),
            skipped: AtomicU64::new(0),
            connected: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        })
    }

    /// The vehicle's state now (the emulator's loop, every step).
    pub fn set_state(&self, state: &crate::VehicleState) {
        *self.pose.lock().unwrap_or_else(PoisonError::into_inner) = Some((state.world_from_body(), state.time_s));
    }
}

/// One encoded picture with what a framing needs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CameraPicture {
    /// The access unit.
    pub encoded: EncodedPicture,
    /// Its number, from 0.
    pub number: u32,
    /// The camera's clock at capture, ms from its start.
    pub timestamp_ms: u32,
    /// The coded size (whole macroblocks).
    pub coded: (u32, u32),
    /// The picture's size.
    pub shown: (u32, u32),
}

/// The camera thread, running.
pub struct RunningCamera {
    shared: Arc<CameraShared>,
    thread: std::thread::JoinHandle<CameraStats>,
}

impl RunningCamera {
    /// Starts the thread: pictures at `camera.rate_hz` while `shared.clients` is above zero,
    /// each handed to `sink`.
    pub fn start(
        camera: EmulatedCamera,
        shared: Arc<CameraShared>,
        mut sink: Box<dyn FnMut(&CameraPicture) + Send>,
    ) -> Result<Self, LinkError> {
        let (w, h) = (camera.model.width, camera.model.height);
        let mut encoder =
            H264Encoder::new(w, h, camera.rate_hz as f32, BITRATE_BPS, camera.rate_hz.round().max(1.0) as u32)?;
        let inner = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("emulated-camera".into())
            .spawn(move || {
                let mut stats = CameraStats::default();
                if let Err(e) = crate::background::run_in_background() {
                    stats.last_problem = Some(format!("background priority refused: {e}"));
                }
                let mut pictures = camera.pictures;
                let period = Duration::from_secs_f64(1.0 / camera.rate_hz.max(0.1));
                let started = Instant::now();
                let mut next = Instant::now();
                let mut number = 0u32;
                while !inner.stop.load(Ordering::Relaxed) {
                    let now = Instant::now();
                    if now < next {
                        std::thread::sleep((next - now).min(Duration::from_millis(50)));
                        continue;
                    }
                    next += period;
                    if next < now {
                        // Fell behind (a slow render): keep the rate from here, never burst.
                        next = now + period;
                    }
                    let pose = *inner.pose.lock().unwrap_or_else(PoisonError::into_inner);
                    let (Some((pose, time_s)), true) = (pose, inner.clients.load(Ordering::Relaxed) > 0) else {
                        continue;
                    };
                    let t0 = Instant::now();
                    let rgba = match pictures.picture(&camera.model, &pose, time_s) {
                        Ok(rgba) => rgba,
                        Err(e) => {
                            stats.last_problem = Some(format!("rendering the camera picture: {e}"));
                            continue;
                        }
                    };
                    let t1 = Instant::now();
                    if inner.want_idr.swap(false, Ordering::Relaxed) {
                        encoder.force_idr();
                    }
                    let encoded = match encoder.encode_rgba(&rgba) {
                        Ok(encoded) => encoded,
                        Err(e) => {
                            stats.last_problem = Some(e.to_string());
                            continue;
                        }
                    };
                    let t2 = Instant::now();
                    for (times, at) in
                        [(&mut stats.render_ms, t1.duration_since(t0)), (&mut stats.encode_ms, t2.duration_since(t1))]
                    {
                        if times.len() >= TIMES_KEPT {
                            times.drain(..TIMES_KEPT / 2);
                        }
                        times.push(at.as_secs_f64() * 1e3);
                    }
                    sink(&CameraPicture {
                        encoded,
                        number,
                        timestamp_ms: started.elapsed().as_millis() as u32,
                        coded: encoder.coded_size(),
                        shown: (w, h),
                    });
                    number = number.wrapping_add(1);
                    stats.frames += 1;
                }
                stats
            })
            .map_err(crate::error::network("starting the emulated camera's thread"))?;
        Ok(Self { shared, thread })
    }

    /// Stops the thread; returns its counts.
    pub fn stop(self) -> CameraStats {
        self.shared.stop.store(true, Ordering::Relaxed);
        let mut stats = self.thread.join().unwrap_or_else(|_| CameraStats {
            last_problem: Some("the camera thread panicked".to_owned()),
            ..CameraStats::default()
        });
        stats.skipped = self.shared.skipped.load(Ordering::Relaxed);
        stats.clients = self.shared.connected.load(Ordering::Relaxed);
        stats
    }
}
