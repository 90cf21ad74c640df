//! The AR.Drone emulator's front camera: an [`EmulatedCamera`] (`crate::video::emulated`)
//! whose pictures are framed as PaVE (`spec/ardrone.md`, "Video"; 640 x 360 coded 640 x 368)
//! and served on TCP (the drone's 5555), so every test and demo of the AR.Drone client has
//! real pictures of where the drone is. A tokio task on the emulator's runtime accepts clients
//! and writes each the frames in order; a client too slow to take them skips the ones it missed
//! (counted) and the next frame is an IDR, as is the first a client gets.

use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use tokio::io::AsyncWriteExt;
use tokio::sync::broadcast;

use crate::video::emulated::{CameraShared, RunningCamera};
pub use crate::video::emulated::{CameraStats, EmulatedCamera};
use crate::video::pave::{write_frame, PaveFrameType, PaveHeader, HEADER_LEN};

/// Frames a client may fall behind before it skips.
const CLIENT_BACKLOG: usize = 16;

/// The camera the AR.Drone emulator streams, and where.
pub struct EmulatorCamera {
    /// TCP port for PaVE (the drone's 5555; 0 picks a free one).
    pub port: u16,
    /// The camera.
    pub camera: EmulatedCamera,
}

/// Starts the camera: binds its TCP port on `runtime` (the emulator's), spawns the server task
/// there and the camera thread beside it; returns the port's address and the thread.
pub(crate) fn start(
    runtime: &tokio::runtime::Runtime,
    bind: std::net::IpAddr,
    video: EmulatorCamera,
    shared: Arc<CameraShared>,
) -> Result<(SocketAddr, RunningCamera), crate::LinkError> {
    let listener = runtime
        .block_on(tokio::net::TcpListener::bind(SocketAddr::new(bind, video.port)))
        .map_err(crate::error::network(&format!("binding the video port {}", video.port)))?;
    let address = listener.local_addr().map_err(crate::error::network("the video port's address"))?;
    let (frames, _) = broadcast::channel::<Arc<Vec<u8>>>(CLIENT_BACKLOG);
    runtime.spawn(serve(listener, frames.clone(), Arc::clone(&shared)));
    let sink = Box::new(move |picture: &crate::video::emulated::CameraPicture| {
        let header = PaveHeader {
            version: 3,
            header_len: HEADER_LEN as u16,
            payload_len: 0,
            coded_width: picture.coded.0 as u16,
            coded_height: picture.coded.1 as u16,
            display_width: picture.shown.0 as u16,
            display_height: picture.shown.1 as u16,
            frame_number: picture.number,
            timestamp_ms: picture.timestamp_ms,
            frame_type: if picture.encoded.idr { PaveFrameType::Idr } else { PaveFrameType::Predicted },
            total_slices: 1,
            slice_index: 0,
            sps_len: 0,
            pps_len: 0,
        };
        let mut bytes = Vec::with_capacity(HEADER_LEN + picture.encoded.annex_b.len());
        write_frame(&header, &picture.encoded.annex_b, &mut bytes);
        // No receiver means every client left since the thread looked: nothing to do.
        frames.send(Arc::new(bytes)).ok();
    });
    Ok((address, RunningCamera::start(video.camera, shared, sink)?))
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
