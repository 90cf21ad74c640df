//! The MAVLink emulator's camera: an [`EmulatedCamera`] (`crate::video::emulated`) whose
//! pictures go out as RTP/H.264 (RFC 6184, packetized by the `rtp` crate: SPS and PPS as a
//! STAP-A, slices whole or as FU-A fragments, payload type 96, 90 kHz clock) to a UDP address,
//! as a PX4 or ArduPilot camera companion sends to a ground station's 5600. A camera streams
//! whether anyone listens or not, so it renders from the start. The datagrams leave from a
//! tokio task on the emulator's runtime.

use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use bytes::Bytes;
use rtp::codecs::h264::H264Payloader;
use rtp::packetizer::Packetizer as _;
use webrtc_util::Marshal as _;

use crate::video::emulated::{CameraPicture, CameraShared, RunningCamera};
pub use crate::video::emulated::{CameraStats, EmulatedCamera};
use crate::video::rtp::{CLOCK_HZ, DEFAULT_PAYLOAD_TYPE};

/// Largest datagram sent (payload and RTP header), below a typical 1500-byte Ethernet MTU.
const MTU: usize = 1200;
/// Pictures waiting for the sending task before the camera drops them.
const QUEUE: usize = 8;

/// The camera the MAVLink emulator streams, and where to.
pub struct MavlinkCamera {
    /// Where the RTP goes (`127.0.0.1:5600`).
    pub to: SocketAddr,
    /// The camera.
    pub camera: EmulatedCamera,
}

/// Starts the sending task on `runtime` (the emulator's) and the camera thread beside it.
pub(crate) fn start(
    runtime: &tokio::runtime::Runtime,
    video: MavlinkCamera,
    shared: Arc<CameraShared>,
) -> Result<RunningCamera, crate::LinkError> {
    let local: SocketAddr =
        if video.to.ip().is_loopback() { ([127, 0, 0, 1], 0).into() } else { ([0, 0, 0, 0], 0).into() };
    let socket = runtime
        .block_on(tokio::net::UdpSocket::bind(local))
        .map_err(crate::error::network("binding the RTP video socket"))?;
    let (queue, mut pictures) = tokio::sync::mpsc::channel::<(Vec<u8>, u32)>(QUEUE);
    let samples = (f64::from(CLOCK_HZ) / video.camera.rate_hz.max(0.1)).round() as u32;
    let to = video.to;
    let skipped = Arc::clone(&shared);
    runtime.spawn(async move {
        let mut packetizer = rtp::packetizer::new_packetizer(
            MTU,
            DEFAULT_PAYLOAD_TYPE,
            rand::random::<u32>(),
            Box::<H264Payloader>::default(),
            Box::new(rtp::sequence::new_random_sequencer()),
            CLOCK_HZ,
        );
        while let Some((annex_b, samples)) = pictures.recv().await {
            let Ok(packets) = packetizer.packetize(&Bytes::from(annex_b), samples) else {
                skipped.skipped.fetch_add(1, Ordering::Relaxed);
                continue;
            };
            for packet in packets {
                let Ok(datagram) = packet.marshal() else { continue };
                // UDP to a ground station that may not be there: a refused send is no news.
                socket.send_to(&datagram, to).await.ok();
            }
        }
    });
    // A camera streams to its address whether or not anyone listens.
    shared.clients.store(1, Ordering::Relaxed);
    shared.connected.store(1, Ordering::Relaxed);
    let counter = Arc::clone(&shared);
    let sink = Box::new(move |picture: &CameraPicture| {
        if queue.try_send((picture.encoded.annex_b.clone(), samples)).is_err() {
            counter.skipped.fetch_add(1, Ordering::Relaxed);
            counter.want_idr.store(true, Ordering::Relaxed);
        }
    });
    RunningCamera::start(video.camera, shared, sink)
}
