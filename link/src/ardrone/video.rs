//! The emulator's front camera: pictures of the scene from the emulated drone's pose, encoded
//! to baseline H.264 and served as PaVE on TCP (the drone's 5555), so every test and demo of
//! the AR.Drone client has real pictures of where the drone is.
//!
//! - The emulator's physics loop leaves the drone's pose in a shared slot every step.
//! - A camera thread (background priority) renders from that pose at [`EmulatorCamera::rate_hz`]
//!   through a [`CameraPictures`] the caller gives (the app's is its renderer, off-screen), pads
//!   the picture to whole macroblocks (640 x 360 is coded 640 x 368, as the drone does), encodes
//!   it (an IDR every second, and at once when a client connects) and wraps it in a PaVE header
//!   (`spec/ardrone.md`, "Video"). With no client connected it renders nothing.
//! - A tokio task accepts clients and writes each the frames in order; one too slow to take
//!   them skips the ones it missed (counted) and the next frame is an IDR.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use nalgebra::Isometry3;
use tokio::io::AsyncWriteExt;
use tokio::sync::broadcast;

use crate::video::camera::{CameraModel, CameraPictures};
use crate::video::encode::H264Encoder;
use crate::video::pave::{write_frame, PaveFrameType, PaveHeader, HEADER_LEN};

/// Frames a client may fall behind before it skips.
const CLIENT_BACKLOG: usize = 16;
/// The encoder's target rate, bits per second (the drone streams 360p at 0.25 to 4 Mbit/s).
const BITRATE_BPS: u32 = 2_000_000;

/// The camera the emulator streams.
pub struct EmulatorCamera {
    /// TCP port for PaVE (the drone's 5555; 0 picks a free one).
    pub port: u16,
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
    /// Pictures rendered, encoded and sent.
    pub frames: u64,
    /// Frames clients skipped because they fell behind.
    pub skipped: u64,
    /// Clients that connected.
    pub clients: u64,
    /// Render time per picture, ms, of the last thousand or more, oldest first.
    pub render_ms: Vec<f64>,
    /// Encode time per picture, ms, likewise.
    pub encode_ms: Vec<f64>,
    /// The last picture that could not be rendered or encoded, and why.
    pub last_problem: Option<String>,
}

/// The parts the physics loop, the camera thread and the server share.
pub(crate) struct CameraShared {
    pub(crate) pose: Mutex<Option<(Isometry3<f64>, f64)>>,
    clients: AtomicUsize,
    want_idr: AtomicBool,
    skipped: AtomicU64,
    connected: AtomicU64,
    stop: AtomicBool,
}

impl CameraShared {
    pub(crate) fn new() -> Arc<Self> {
        Arc::new(Self {
            pose: Mutex::new(None),
            clients: AtomicUsize::new(0),
            want_idr: AtomicBool::new(true),
            skipped: AtomicU64::new(0),
            connected: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        })
    }

    pub(crate) fn set_pose(&self, world_from_body: Isometry3<f64>, time_s: f64) {
        *self.pose.lock().unwrap_or_else(PoisonError::into_inner) = Some((world_from_body, time_s));
    }
}

/// The camera thread and its server's listener, running.
pub(crate) struct RunningCamera {
    pub(crate) address: SocketAddr,
    shared: Arc<CameraShared>,
    thread: std::thread::JoinHandle<CameraStats>,
}

impl RunningCamera {
    /// Stops the camera thread; returns its counts.
    pub(crate) fn stop(self) -> CameraStats {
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

/// Starts the camera: binds its TCP port on `runtime` (the emulator's), spawns the server task
/// there and the camera thread beside it.
pub(crate) fn start(
    runtime: &tokio::runtime::Runtime,
    bind: std::net::IpAddr,
    camera: EmulatorCamera,
    shared: Arc<CameraShared>,
) -> Result<RunningCamera, crate::LinkError> {
    let listener = runtime
        .block_on(tokio::net::TcpListener::bind(SocketAddr::new(bind, camera.port)))
        .map_err(crate::error::network(&format!("binding the video port {}", camera.port)))?;
    let address = listener.local_addr().map_err(crate::error::network("the video port's address"))?;
    let (frames, _) = broadcast::channel::<Arc<Vec<u8>>>(CLIENT_BACKLOG);
    runtime.spawn(serve(listener, frames.clone(), Arc::clone(&shared)));
    let mut encoder = H264Encoder::new(
        camera.model.width,
        camera.model.height,
        camera.rate_hz as f32,
        BITRATE_BPS,
        camera.rate_hz.round().max(1.0) as u32,
    )?;
    let inner = Arc::clone(&shared);
    let thread = std::thread::Builder::new()
        .name("ardrone-camera".into())
        .spawn(move || {
            let mut stats = CameraStats::default();
            if let Err(e) = crate::background::run_in_background() {
                stats.last_problem = Some(format!("background priority refused: {e}"));
            }
            let mut pictures = camera.pictures;
            let period = Duration::from_secs_f64(1.0 / camera.rate_hz.max(0.1));
            let started = Instant::now();
            let (mut render_ms, mut encode_ms) = (Vec::new(), Vec::new());
            let mut next = Instant::now();
            let mut number = 0u32;
            let mut bytes = Vec::new();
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
                render_ms.push(t1.duration_since(t0).as_secs_f64() * 1e3);
                encode_ms.push(t2.duration_since(t1).as_secs_f64() * 1e3);
                let (coded_width, coded_height) = encoder.coded_size();
                let header = PaveHeader {
                    version: 3,
                    header_len: HEADER_LEN as u16,
                    payload_len: 0,
                    coded_width: coded_width as u16,
                    coded_height: coded_height as u16,
                    display_width: camera.model.width as u16,
                    display_height: camera.model.height as u16,
                    frame_number: number,
                    timestamp_ms: started.elapsed().as_millis() as u32,
                    frame_type: if encoded.idr { PaveFrameType::Idr } else { PaveFrameType::Predicted },
                    total_slices: 1,
                    slice_index: 0,
                    sps_len: 0,
                    pps_len: 0,
                };
                number = number.wrapping_add(1);
                bytes.clear();
                write_frame(&header, &encoded.annex_b, &mut bytes);
                // No receiver means every client left since the check: nothing to do.
                if frames.send(Arc::new(bytes.clone())).is_ok() {
                    stats.frames += 1;
                }
                // Keep the time lists bounded: the percentiles are of the last thousand.
                for times in [&mut render_ms, &mut encode_ms] {
                    if times.len() > 2000 {
                        times.drain(..1000);
                    }
                }
            }
            stats.render_ms = render_ms;
            stats.encode_ms = encode_ms;
            stats
        })
        .map_err(crate::error::network("starting the camera thread"))?;
    Ok(RunningCamera { address, shared, thread })
}

/// Accepts video clients for ever (the runtime's end stops it).
async fn serve(listener: tokio::net::TcpListener, frames: broadcast::Sender<Arc<Vec<u8>>>, shared: Arc<CameraShared>) {
    loop {
        let Ok((mut stream, _)) = listener.accept().await else {
            continue;
        };
        stream.set_nodelay(true).ok();
        let mut receiver = frames.subscribe();
        let shared = Arc::clone(&shared);
        shared.clients.fetch_add(1, Ordering::Relaxed);
        shared.connected.fetch_add(1, Ordering::Relaxed);
        shared.want_idr.store(true, Ordering::Relaxed);
        tokio::spawn(async move {
            loop {
                match receiver.recv().await {
                    Ok(frame) => {
                        if stream.write_all(&frame).await.is_err() {
                            break;
                        }
                    }
                    Err(broadcast::error::RecvError::Lagged(missed)) => {
                        shared.skipped.fetch_add(missed, Ordering::Relaxed);
                        shared.want_idr.store(true, Ordering::Relaxed);
                    }
                    Err(broadcast::error::RecvError::Closed) => break,
                }
            }
            shared.clients.fetch_sub(1, Ordering::Relaxed);
        });
    }
}
