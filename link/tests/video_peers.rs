//! Our video receivers against a stream no one here wrote: Debian's `ffmpeg` (libx264) encodes
//! a test pattern to baseline H.264, and its own decoder gives the reference pictures.
//!
//! - PaVE: the test wraps each of ffmpeg's access units in a PaVE header (640 x 368 coded,
//!   640 x 360 shown, as the drone sends) and serves them on a loopback TCP port; our
//!   [`PaveTcpSource`] reads them and every one decodes to ffmpeg's picture, cropped.
//! - RTP: `ffmpeg -f rtp` sends the same stream to our [`RtpUdpSource`] on loopback; every
//!   picture arrives and matches.
//! - Loss: one picture cut from the PaVE stream, and the [`VideoFeed`] skips the units after it
//!   up to the next IDR, counted.
//!
//! The threshold: both decoders are conformant, so the pictures should be bit-exact; the test
//! asks for a luma PSNR of at least [`MIN_PSNR_DB`] on every picture and prints the lowest.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use std::io::Write;
use std::net::{Ipv4Addr, SocketAddr, TcpListener};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use link::video::decode::H264Decoder;
use link::video::pave::{write_frame, PaveFrameType, PaveHeader, HEADER_LEN};
use link::video::{h264, rtp, EncodedFrame, PaveTcpSource, RtpUdpSource, VideoFeed, VideoSource};

const WIDTH: usize = 640;
const CODED_HEIGHT: usize = 368;
const SHOWN_HEIGHT: usize = 360;
const FRAMES: usize = 60;
/// Lowest luma PSNR accepted for any picture, dB.
const MIN_PSNR_DB: f64 = 50.0;

fn ffmpeg() -> &'static str {
    let found = Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success());
    assert!(found, "these tests need Debian's ffmpeg: sudo apt-get install ffmpeg");
    "ffmpeg"
}

struct Pattern {
    dir: PathBuf,
    units: Vec<Vec<u8>>,
    /// ffmpeg's own decode: I420 pictures of the coded size.
    reference: Vec<Vec<u8>>,
}

/// ffmpeg encodes `FRAMES` pictures of its moving test pattern (an IDR every 30) and decodes
/// them back.
fn pattern(name: &str) -> Pattern {
    let dir = std::env::temp_dir().join(format!("groundstation-video-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stream = dir.join("pattern.h264");
    let run = |args: &[&str]| {
        let out = Command::new(ffmpeg()).args(["-v", "error", "-y"]).args(args).output().unwrap();
        assert!(out.status.success(), "ffmpeg {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    };
    let size = format!("testsrc2=size={WIDTH}x{CODED_HEIGHT}:rate=30");
    let frames = FRAMES.to_string();
    run(&[
        "-f",
        "lavfi",
        "-i",
        &size,
        "-frames:v",
        &frames,
        "-pix_fmt",
        "yuv420p",
        "-c:v",
        "libx264",
        "-profile:v",
        "baseline",
        "-x264-params",
        "keyint=30:min-keyint=30:scenecut=0:aud=1",
        "-bsf:v",
        "h264_mp4toannexb",
        "-f",
        "h264",
        stream.to_str().unwrap(),
    ]);
    let raw = dir.join("reference.yuv");
    run(&["-i", stream.to_str().unwrap(), "-f", "rawvideo", "-pix_fmt", "yuv420p", raw.to_str().unwrap()]);
    let bytes = std::fs::read(&stream).unwrap();
    let units = h264::access_units(&bytes);
    assert_eq!(units.len(), FRAMES, "one access unit per picture (ffmpeg wrote delimiters)");
    let picture_len = WIDTH * CODED_HEIGHT * 3 / 2;
    let reference: Vec<Vec<u8>> = std::fs::read(&raw).unwrap().chunks(picture_len).map(<[u8]>::to_vec).collect();
    assert_eq!(reference.len(), FRAMES);
    Pattern { dir, units, reference }
}

/// Luma PSNR of our picture against ffmpeg's, over the rows we show.
fn luma_psnr_db(ours: &link::video::Picture, reference: &[u8]) -> f64 {
    assert_eq!(ours.width as usize, WIDTH);
    let rows = ours.height as usize;
    let mut squared = 0.0;
    for row in 0..rows {
        for col in 0..WIDTH {
            let d = f64::from(ours.y[row * WIDTH + col]) - f64::from(reference[row * WIDTH + col]);
            squared += d * d;
        }
    }
    let mse = squared / (rows * WIDTH) as f64;
    if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0 * 255.0 / mse).log10()
    }
}

/// Serves `units` as PaVE on a loopback port, one every `period`, leaving out `skip`.
fn serve_pave(units: Vec<Vec<u8>>, period: Duration, skip: Option<usize>) -> (SocketAddr, std::thread::JoinHandle<()>) {
    let listener = TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();
    let address = listener.local_addr().unwrap();
    let server = std::thread::spawn(move || {
        let (mut stream, _) = listener.accept().unwrap();
        for (i, unit) in units.iter().enumerate() {
            if Some(i) == skip {
                continue;
            }
            let header = PaveHeader {
                version: 3,
                header_len: HEADER_LEN as u16,
                payload_len: 0,
                coded_width: WIDTH as u16,
                coded_height: CODED_HEIGHT as u16,
                display_width: WIDTH as u16,
                display_height: SHOWN_HEIGHT as u16,
                frame_number: i as u32,
                timestamp_ms: (i * 33) as u32,
                frame_type: if h264::holds_idr(unit) { PaveFrameType::Idr } else { PaveFrameType::Predicted },
                total_slices: 1,
                slice_index: 0,
                sps_len: 0,
                pps_len: 0,
            };
            let mut bytes = Vec::new();
            write_frame(&header, unit, &mut bytes);
            stream.write_all(&bytes).unwrap();
            std::thread::sleep(period);
        }
        // Hold the connection until the client has read everything.
        std::thread::sleep(Duration::from_millis(500));
    });
    (address, server)
}

fn collect(source: &mut dyn VideoSource, count: usize, within: Duration) -> Vec<EncodedFrame> {
    let deadline = Instant::now() + within;
    let mut frames = Vec::new();
    while frames.len() < count && Instant::now() < deadline {
        if let Some(frame) = source.next_frame(Duration::from_millis(50)).unwrap() {
            frames.push(frame);
        }
    }
    frames
}

fn check_decodes(frames: &[EncodedFrame], reference: &[Vec<u8>], shown_height: usize) -> f64 {
    let mut decoder = H264Decoder::new().unwrap();
    let mut lowest = f64::INFINITY;
    let mut times = Vec::new();
    for (i, frame) in frames.iter().enumerate() {
        let start = Instant::now();
        let picture =
            decoder.decode(&frame.annex_b, frame.show).unwrap().unwrap_or_else(|| panic!("unit {i} gave no picture"));
        times.push(start.elapsed().as_secs_f64() * 1e3);
        assert_eq!((picture.width as usize, picture.height as usize), (WIDTH, shown_height), "unit {i}");
        let psnr = luma_psnr_db(&picture, &reference[i]);
        assert!(psnr >= MIN_PSNR_DB, "unit {i}: luma PSNR {psnr:.1} dB against ffmpeg's picture");
        lowest = lowest.min(psnr);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "decode per {WIDTH}x{shown_height} picture: p50 {:.2} ms, p99 {:.2} ms (this build)",
        times[times.len() / 2],
        times[(times.len() * 99).div_ceil(100) - 1]
    );
    lowest
}

#[test]
fn ffmpeg_stream_in_pave_over_tcp_decodes_to_ffmpeg_pictures() {
    let pattern = pattern("pave");
    let (address, server) = serve_pave(pattern.units.clone(), Duration::from_millis(5), None);
    let mut source = PaveTcpSource::connect(address).unwrap();
    let frames = collect(&mut source, FRAMES, Duration::from_secs(20));
    server.join().unwrap();
    assert_eq!(frames.len(), FRAMES, "every frame arrives: {:?}", source.counters());
    assert!(frames[0].keyframe && frames[30].keyframe && !frames[1].keyframe);
    assert_eq!(frames[0].show, Some((WIDTH as u32, SHOWN_HEIGHT as u32)));
    assert_eq!(frames[59].number, 59);
    assert!((frames[10].capture_s - 0.33).abs() < 1e-9);
    let lowest = check_decodes(&frames, &pattern.reference, SHOWN_HEIGHT);
    println!("PaVE: {FRAMES} of {FRAMES} pictures decoded, lowest luma PSNR against ffmpeg {lowest:.1} dB");
    let counters = source.counters();
    assert_eq!((counters.rejected, counters.dropped_full), (0, 0), "{counters:?}");
    std::fs::remove_dir_all(&pattern.dir).ok();
}

#[test]
fn ffmpeg_rtp_sender_reaches_our_receiver_whole() {
    let pattern = pattern("rtp");
    let mut source =
        RtpUdpSource::bind(SocketAddr::from((Ipv4Addr::LOCALHOST, 0)), None, rtp::DEFAULT_PAYLOAD_TYPE).unwrap();
    let target = format!("rtp://{}", source.local_addr());
    let stream = pattern.dir.join("pattern.h264");
    let mut sender = Command::new(ffmpeg())
        .args(["-v", "error", "-re", "-framerate", "30", "-i"])
        .arg(&stream)
        .args(["-c:v", "copy", "-f", "rtp", "-payload_type", "96", &target])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let frames = collect(&mut source, FRAMES, Duration::from_secs(20));
    let status = sender.wait().unwrap();
    assert!(status.success(), "ffmpeg -f rtp failed");
    let counters = source.counters();
    assert_eq!(frames.len(), FRAMES, "every picture arrives: {counters:?}");
    assert_eq!((counters.lost, counters.rejected), (0, 0), "{counters:?}");
    assert!(frames.iter().all(|f| f.show.is_none()));
    // 30 pictures a second: 3,000 ticks of 90 kHz apart.
    let step = frames[1].capture_s - frames[0].capture_s;
    assert!((step - 1.0 / 30.0).abs() < 1e-3, "{step}");
    let lowest = check_decodes(&frames, &pattern.reference, CODED_HEIGHT);
    println!(
        "RTP: {} of {FRAMES} pictures ({} bytes of RTP), lowest luma PSNR against ffmpeg {lowest:.1} dB",
        counters.frames, counters.bytes
    );
    std::fs::remove_dir_all(&pattern.dir).ok();
}

#[test]
fn after_a_lost_picture_the_feed_waits_for_the_next_idr() {
    let pattern = pattern("loss");
    // Picture 10 never comes: 11..29 refer to it; 30 is the next IDR.
    let (address, server) = serve_pave(pattern.units.clone(), Duration::from_millis(15), Some(10));
    let source = PaveTcpSource::connect(address).unwrap();
    let feed = VideoFeed::start(Box::new(source), true).unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut taken = Vec::new();
    while feed.stats().decoded + feed.stats().skipped + feed.stats().broken < (FRAMES - 1) as u64
        && Instant::now() < deadline
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    server.join().unwrap();
    feed.take_encoded(&mut taken);
    let stats = feed.stats();
    println!("{stats:?}");
    assert_eq!(taken.len(), FRAMES - 1, "the log's tap keeps every unit received");
    // The frame numbers jump from 9 to 11: 11 to 29 are skipped, none reaches the decoder.
    assert_eq!(stats.decoded, (FRAMES - 1 - 19) as u64, "{stats:?}");
    assert_eq!((stats.skipped, stats.broken), (19, 0), "{stats:?}");
    assert_eq!(stats.counters.lost, 1, "{stats:?}");
    let latest = feed.latest().unwrap();
    assert_eq!(latest.number, 59);
    assert_eq!(luma_psnr_db(&latest.picture, &pattern.reference[59]).min(99.0), 99.0, "the last picture is exact");
    assert_eq!(stats.decode_ms.len(), stats.decoded as usize, "one time per unit decoded");
    assert!(stats.decode_ms.iter().all(|&ms| ms > 0.0));
    std::fs::remove_dir_all(&pattern.dir).ok();
}
