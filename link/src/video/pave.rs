//! PaVE, the Parrot Video Encapsulation the AR.Drone 2.0 puts around each H.264 frame on TCP
//! 5555 (`spec/ardrone.md`, "Video"). Every frame is a little-endian header (64 bytes from
//! firmware 2.x on; some versions send 68: the header's own `header_size` says, and the bytes
//! past the fields we read are skipped) followed by `payload_size` bytes of Annex B H.264:
//!
//! | offset | type | field |
//! | --- | --- | --- |
//! | 0 | 4 bytes | signature `PaVE` |
//! | 4 | u8 | version |
//! | 5 | u8 | codec (4: H.264) |
//! | 6 | u16 | header size |
//! | 8 | u32 | payload size |
//! | 12 / 14 | u16 | coded width / height (640 x 368) |
//! | 16 / 18 | u16 | display width / height (640 x 360) |
//! | 20 | u32 | frame number |
//! | 24 | u32 | timestamp, ms |
//! | 28 / 29 | u8 | total chunks / chunk index |
//! | 30 | u8 | frame type (1 IDR, 2 I, 3 P, 4 headers) |
//! | 31 | u8 | control |
//! | 32 / 36 | u32 | stream byte position, low / high word |
//! | 40 | u16 | stream id |
//! | 42 / 43 | u8 | total slices / slice index |
//! | 44 / 45 | u8 | SPS size / PPS size (of an IDR frame's leading parameter sets) |
//! | 48 | u32 | advertised size |
//!
//! [`PaveReader`] takes the TCP stream's bytes as they come, in any cut, and hands out whole
//! frames. A header that fails a check (signature, codec, sizes, dimensions, frame type) is
//! reported once and the reader looks for the next signature, counting the bytes it skipped:
//! a corrupt frame never stops the stream.

use std::fmt;

/// The signature every PaVE header starts with.
pub const SIGNATURE: [u8; 4] = *b"PaVE";
/// The header size this crate writes, and the smallest one it accepts.
pub const HEADER_LEN: usize = 64;
/// The largest header size accepted (firmware sends 64 or 68).
pub const MAX_HEADER_LEN: usize = 256;
/// The largest payload accepted: far above any 720p frame the drone sends, small enough that a
/// corrupt size cannot make the reader buffer without bound.
pub const MAX_PAYLOAD_LEN: usize = 4 << 20;
/// The codec number of H.264 in the header.
pub const CODEC_H264: u8 = 4;

/// A PaVE frame's type (header offset 30).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaveFrameType {
    /// An IDR picture, with its SPS and PPS before it: decoding can start here.
    Idr,
    /// An intra picture that is not an IDR.
    Intra,
    /// A predicted picture.
    Predicted,
    /// Parameter sets only.
    Headers,
}

impl PaveFrameType {
    /// The header's byte for this type.
    pub fn code(self) -> u8 {
        match self {
            Self::Idr => 1,
            Self::Intra => 2,
            Self::Predicted => 3,
            Self::Headers => 4,
        }
    }

    fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            1 => Self::Idr,
            2 => Self::Intra,
            3 => Self::Predicted,
            4 => Self::Headers,
            _ => return None,
        })
    }
}

impl fmt::Display for PaveFrameType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Idr => "IDR",
            Self::Intra => "I",
            Self::Predicted => "P",
            Self::Headers => "headers",
        })
    }
}

/// A PaVE header's fields (the ones a receiver uses; the rest are written as zero).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PaveHeader {
    /// Header version (the drone sends 2 or 3).
    pub version: u8,
    /// The header's size on the wire.
    pub header_len: u16,
    /// The H.264 bytes after the header.
    pub payload_len: u32,
    /// Coded picture size (macroblock multiples: 640 x 368).
    pub coded_width: u16,
    /// See `coded_width`.
    pub coded_height: u16,
    /// The picture to show, cropped from the top left of the coded one (640 x 360).
    pub display_width: u16,
    /// See `display_width`.
    pub display_height: u16,
    /// The frame's number in the stream.
    pub frame_number: u32,
    /// The drone's clock at capture, ms.
    pub timestamp_ms: u32,
    /// Whether decoding can start here.
    pub frame_type: PaveFrameType,
    /// Slices in this frame.
    pub total_slices: u8,
    /// This chunk's slice.
    pub slice_index: u8,
    /// SPS bytes at the start of an IDR payload (0 otherwise).
    pub sps_len: u8,
    /// PPS bytes after the SPS (0 otherwise).
    pub pps_len: u8,
}

/// Why a header was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PaveRejection(pub String);

impl fmt::Display for PaveRejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "PaVE header: {}", self.0)
    }
}

fn u16_at(bytes: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([bytes[at], bytes[at + 1]])
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

impl PaveHeader {
    /// Reads and checks a header from the first [`HEADER_LEN`] bytes of `bytes`.
    pub fn parse(bytes: &[u8]) -> Result<Self, PaveRejection> {
        let reject = |why: String| Err(PaveRejection(why));
        if bytes.len() < HEADER_LEN {
            return reject(format!("{} bytes, a header has at least {HEADER_LEN}", bytes.len()));
        }
        if bytes[..4] != SIGNATURE {
            return reject(format!("signature {:02x?}, expected \"PaVE\"", &bytes[..4]));
        }
        let codec = bytes[5];
        if codec != CODEC_H264 {
            return reject(format!("codec {codec}, only H.264 ({CODEC_H264}) is decoded"));
        }
        let header_len = u16_at(bytes, 6);
        if !(HEADER_LEN..=MAX_HEADER_LEN).contains(&usize::from(header_len)) {
            return reject(format!("header_size {header_len}, expected {HEADER_LEN} to {MAX_HEADER_LEN}"));
        }
        let payload_len = u32_at(bytes, 8);
        if payload_len == 0 || payload_len as usize > MAX_PAYLOAD_LEN {
            return reject(format!("payload_size {payload_len}, expected 1 to {MAX_PAYLOAD_LEN}"));
        }
        let (coded_width, coded_height) = (u16_at(bytes, 12), u16_at(bytes, 14));
        let (display_width, display_height) = (u16_at(bytes, 16), u16_at(bytes, 18));
        if coded_width == 0 || coded_height == 0 || coded_width > 4096 || coded_height > 4096 {
            return reject(format!("coded size {coded_width} x {coded_height}, expected 1 to 4096 a side"));
        }
        if display_width == 0 || display_height == 0 || display_width > coded_width || display_height > coded_height {
            return reject(format!(
                "display size {display_width} x {display_height} is not within the coded {coded_width} x {coded_height}"
            ));
        }
        let Some(frame_type) = PaveFrameType::from_code(bytes[30]) else {
            return reject(format!("frame_type {}, expected 1 (IDR), 2 (I), 3 (P) or 4 (headers)", bytes[30]));
        };
        Ok(Self {
            version: bytes[4],
            header_len,
            payload_len,
            coded_width,
            coded_height,
            display_width,
            display_height,
            frame_number: u32_at(bytes, 20),
            timestamp_ms: u32_at(bytes, 24),
            frame_type,
            total_slices: bytes[42],
            slice_index: bytes[43],
            sps_len: bytes[44],
            pps_len: bytes[45],
        })
    }

    /// Appends this header as [`HEADER_LEN`] bytes (the fields not kept here written as zero,
    /// `header_len` as 64 whatever it says) followed by nothing: the payload is the caller's.
    pub fn write(&self, out: &mut Vec<u8>) {
        let start = out.len();
        out.resize(start + HEADER_LEN, 0);
        let h = &mut out[start..];
        h[..4].copy_from_slice(&SIGNATURE);
        h[4] = self.version;
        h[5] = CODEC_H264;
        h[6..8].copy_from_slice(&(HEADER_LEN as u16).to_le_bytes());
        h[8..12].copy_from_slice(&self.payload_len.to_le_bytes());
        h[12..14].copy_from_slice(&self.coded_width.to_le_bytes());
        h[14..16].copy_from_slice(&self.coded_height.to_le_bytes());
        h[16..18].copy_from_slice(&self.display_width.to_le_bytes());
        h[18..20].copy_from_slice(&self.display_height.to_le_bytes());
        h[20..24].copy_from_slice(&self.frame_number.to_le_bytes());
        h[24..28].copy_from_slice(&self.timestamp_ms.to_le_bytes());
        h[28] = 1; // one chunk
        h[29] = 0;
        h[30] = self.frame_type.code();
        h[42] = self.total_slices;
        h[43] = self.slice_index;
        h[44] = self.sps_len;
        h[45] = self.pps_len;
        h[48..52].copy_from_slice(&self.payload_len.to_le_bytes());
    }
}

/// One frame off the stream: its header and its H.264 bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PaveFrame {
    /// The checked header.
    pub header: PaveHeader,
    /// The Annex B access unit.
    pub payload: Vec<u8>,
}

/// Writes one frame (header and payload) as the drone sends it.
pub fn write_frame(header: &PaveHeader, payload: &[u8], out: &mut Vec<u8>) {
    let header = PaveHeader { payload_len: payload.len() as u32, ..*header };
    header.write(out);
    out.extend_from_slice(payload);
}

/// What came out of [`PaveReader::next_frame`] besides frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PaveCounters {
    /// Frames handed out.
    pub frames: u64,
    /// Headers refused.
    pub rejected: u64,
    /// Bytes skipped looking for a signature after a refusal (or before the first frame).
    pub skipped_bytes: u64,
}

/// Reassembles PaVE frames from a byte stream cut anywhere.
#[derive(Debug, Default)]
pub struct PaveReader {
    buffer: Vec<u8>,
    start: usize,
    counters: PaveCounters,
}

impl PaveReader {
    /// An empty reader.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends bytes received.
    pub fn push(&mut self, bytes: &[u8]) {
        // Keep the buffer from growing: drop what was consumed once it is most of it.
        if self.start > 0 && self.start * 2 >= self.buffer.len() {
            self.buffer.drain(..self.start);
            self.start = 0;
        }
        self.buffer.extend_from_slice(bytes);
    }

    /// What the reader has counted.
    pub fn counters(&self) -> PaveCounters {
        self.counters
    }

    /// Bytes held and not yet handed out.
    pub fn buffered_len(&self) -> usize {
        self.buffer.len() - self.start
    }

    /// The next whole frame, `Ok(None)` when more bytes are needed, or the reason a header was
    /// refused (the reader has then moved past it; call again).
    pub fn next_frame(&mut self) -> Result<Option<PaveFrame>, PaveRejection> {
        let pending = &self.buffer[self.start..];
        // Look for the signature first: bytes before it are not a frame.
        let Some(at) = pending.windows(4).position(|w| w == SIGNATURE) else {
            // Keep the last three bytes: they may be the start of a signature cut short.
            let keep = pending.len().min(3);
            let skip = pending.len() - keep;
            self.counters.skipped_bytes += skip as u64;
            self.start += skip;
            return Ok(None);
        };
        self.counters.skipped_bytes += at as u64;
        self.start += at;
        let pending = &self.buffer[self.start..];
        if pending.len() < HEADER_LEN {
            return Ok(None);
        }
        let header = match PaveHeader::parse(pending) {
            Ok(header) => header,
            Err(rejection) => {
                self.counters.rejected += 1;
                // Past this signature; the next search finds the next one.
                self.start += 1;
                self.counters.skipped_bytes += 1;
                return Err(rejection);
            }
        };
        let total = usize::from(header.header_len) + header.payload_len as usize;
        if pending.len() < total {
            return Ok(None);
        }
        let payload = pending[usize::from(header.header_len)..total].to_vec();
        self.start += total;
        self.counters.frames += 1;
        Ok(Some(PaveFrame { header, payload }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(frame_number: u32, frame_type: PaveFrameType) -> PaveHeader {
        PaveHeader {
            version: 3,
            header_len: HEADER_LEN as u16,
            payload_len: 0,
            coded_width: 640,
            coded_height: 368,
            display_width: 640,
            display_height: 360,
            frame_number,
            timestamp_ms: 1000 + frame_number * 33,
            frame_type,
            total_slices: 1,
            slice_index: 0,
            sps_len: 0,
            pps_len: 0,
        }
    }

    #[test]
    fn a_frame_written_reads_back_in_any_cut() {
        let mut stream = Vec::new();
        let payloads: Vec<Vec<u8>> = (0..5u8).map(|i| vec![0, 0, 0, 1, 0x41, i, i, i]).collect();
        for (i, payload) in payloads.iter().enumerate() {
            let kind = if i == 0 { PaveFrameType::Idr } else { PaveFrameType::Predicted };
            write_frame(&header(i as u32, kind), payload, &mut stream);
        }
        for cut in [1, 3, 7, 64, 65, 1000] {
            let mut reader = PaveReader::new();
            let mut frames = Vec::new();
            for chunk in stream.chunks(cut) {
                reader.push(chunk);
                while let Some(frame) = reader.next_frame().unwrap() {
                    frames.push(frame);
                }
            }
            assert_eq!(frames.len(), 5, "cut {cut}");
            for (i, frame) in frames.iter().enumerate() {
                assert_eq!(frame.payload, payloads[i]);
                assert_eq!(frame.header.frame_number, i as u32);
                assert_eq!(frame.header.payload_len as usize, payloads[i].len());
                assert_eq!((frame.header.display_width, frame.header.display_height), (640, 360));
            }
            assert_eq!(frames[0].header.frame_type, PaveFrameType::Idr);
            assert_eq!(reader.counters().skipped_bytes, 0);
            assert_eq!(reader.buffered_len(), 0);
        }
    }

    #[test]
    fn a_68_byte_header_is_skipped_by_its_own_size() {
        let mut stream = Vec::new();
        header(7, PaveFrameType::Idr).write(&mut stream);
        stream[6..8].copy_from_slice(&68u16.to_le_bytes());
        stream[8..12].copy_from_slice(&3u32.to_le_bytes());
        stream.extend_from_slice(&[0xee; 4]); // the four extra header bytes
        stream.extend_from_slice(&[1, 2, 3]);
        let mut reader = PaveReader::new();
        reader.push(&stream);
        let frame = reader.next_frame().unwrap().unwrap();
        assert_eq!(frame.payload, vec![1, 2, 3]);
    }

    #[test]
    fn garbage_and_bad_headers_are_skipped_and_counted() {
        let mut stream = b"junk".to_vec();
        let mut bad = Vec::new();
        write_frame(&header(1, PaveFrameType::Idr), &[9; 10], &mut bad);
        bad[5] = 3; // MPEG-4: refused
        stream.extend_from_slice(&bad);
        write_frame(&header(2, PaveFrameType::Predicted), &[8; 10], &mut stream);
        let mut reader = PaveReader::new();
        reader.push(&stream);
        let rejection = reader.next_frame().unwrap_err();
        assert!(rejection.to_string().contains("codec 3"), "{rejection}");
        let frame = reader.next_frame().unwrap().unwrap();
        assert_eq!(frame.header.frame_number, 2);
        assert_eq!(reader.counters().rejected, 1);
        assert_eq!(reader.counters().skipped_bytes, 4 + 1 + (bad.len() as u64 - 1));
    }

    #[test]
    fn each_check_names_its_field() {
        let mut good = Vec::new();
        write_frame(&header(1, PaveFrameType::Idr), &[1], &mut good);
        let cases: [(usize, &[u8], &str); 6] = [
            (6, &[10, 0], "header_size 10"),
            (8, &[0, 0, 0, 0], "payload_size 0"),
            (8, &[0, 0, 0, 0x7f], "payload_size"),
            (12, &[0, 0], "coded size 0"),
            (16, &[0x90, 2], "display size 656"),
            (30, &[9], "frame_type 9"),
        ];
        for (at, bytes, expected) in cases {
            let mut frame = good.clone();
            frame[at..at + bytes.len()].copy_from_slice(bytes);
            let why = PaveHeader::parse(&frame).unwrap_err().to_string();
            assert!(why.contains(expected), "{why} lacks {expected}");
        }
        assert!(PaveHeader::parse(&good[..63]).is_err());
    }
}
