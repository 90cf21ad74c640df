//! Video from the vehicle's camera, behind one [`VideoSource`] trait as vehicles are behind
//! [`crate::Link`]:
//!
//! - sources: the AR.Drone 2.0's PaVE-framed H.264 on TCP 5555 ([`pave`], [`source::PaveTcpSource`])
//!   and RTP/H.264 on a UDP port, as PX4 and ArduPilot companions send it to 5600 ([`rtp`],
//!   [`source::RtpUdpSource`]); their sockets run in a tokio task on a thread of their own;
//! - [`feed::VideoFeed`]: a thread that takes a source's access units, decodes them
//!   ([`decode`], OpenH264), keeps the newest picture for the screen and the encoded units for
//!   the log; a unit that arrives after a loss, or that fails to decode, makes it wait for the
//!   next IDR, and every such unit is counted;
//! - [`encode`]: baseline H.264 for our emulators' cameras, and [`emulated`]: the camera thread
//!   both emulators share (render, encode, hand to the framing);
//! - [`h264`]: the little of the bitstream the receivers read (NAL units, IDR or not).
//!
//! Nothing here waits on the control loop or makes it wait: a source's queue and the log's tap
//! drop the oldest work when full, and say how much.

pub mod camera;
pub mod decode;
pub mod emulated;
pub mod encode;
pub mod feed;
pub mod h264;
pub mod pave;
pub mod rtp;
pub mod source;

use std::time::{Duration, Instant};

pub use feed::{VideoFeed, VideoStats};
pub use source::{pushed, FramePusher, PaveTcpSource, PushedSource, RtpUdpSource, VideoSourceSpec};

/// One access unit off the wire, in Annex B, with what the receiver knows of it.
#[derive(Debug, Clone, PartialEq)]
pub struct EncodedFrame {
    /// The NAL units with start codes.
    pub annex_b: Vec<u8>,
    /// Whether it holds an IDR (decoding can start here).
    pub keyframe: bool,
    /// Whether frames before it were lost (dropped on a full queue, broken, or across a
    /// reconnect): the decoder must wait for an IDR.
    pub after_loss: bool,
    /// The part of the coded picture to show (width, height from the top left), where the
    /// stream says (PaVE's display size).
    pub show: Option<(u32, u32)>,
    /// The sender's clock at capture, seconds (PaVE's timestamp, RTP's 90 kHz ticks from the
    /// stream's first packet).
    pub capture_s: f64,
    /// When its last byte arrived here.
    pub received: Instant,
    /// Its number in the stream (PaVE's frame number, or counted).
    pub number: u64,
}

/// A decoded picture: I420 planes and RGBA, both of the shown size.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Picture {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Luma, `width * height`.
    pub y: Vec<u8>,
    /// Chroma (Cb), half size each way rounded up.
    pub u: Vec<u8>,
    /// Chroma (Cr).
    pub v: Vec<u8>,
    /// Straight RGBA, 8 bits a channel, `width * height * 4`.
    pub rgba: Vec<u8>,
}

/// What a source has counted.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SourceCounters {
    /// Access units handed to the feed.
    pub frames: u64,
    /// Bytes received.
    pub bytes: u64,
    /// Frames dropped because the feed's queue was full.
    pub dropped_full: u64,
    /// Headers, packets or datagrams refused (not the stream's, malformed).
    pub rejected: u64,
    /// Packets lost in transit (RTP sequence gaps) and units dropped for it.
    pub lost: u64,
    /// Connections lost and made again (PaVE), or sender restarts (RTP).
    pub reconnects: u64,
    /// Whether the source has its stream now (connected; or packets within the last second).
    pub connected: bool,
    /// The last thing that went wrong, for the status line.
    pub last_problem: Option<String>,
}

/// A camera stream: where access units come from.
pub trait VideoSource: Send {
    /// Where it reads, as the status bar says it (`PaVE tcp://192.168.1.1:5555`).
    fn describe(&self) -> String;
    /// The next access unit, waiting at most `timeout`; `Ok(None)` when none came.
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<EncodedFrame>, crate::LinkError>;
    /// What it has counted so far.
    fn counters(&self) -> SourceCounters;
}
