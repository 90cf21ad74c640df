//! H.264 over RTP (RFC 3550, RFC 6184), as PX4 and ArduPilot camera companions stream it to UDP
//! 5600 (GStreamer's `rtph264pay`, `ffmpeg -f rtp`). Parsing the packets and undoing the three
//! payload forms (single NAL unit, STAP-A aggregates, FU-A fragments) is the `rtp` crate's
//! (webrtc-rs); this module adds what a receiver of one vehicle's camera needs around it:
//!
//! - **Whose packets.** The payload type must be the one the stream was set up with (96 unless
//!   told). The first packet's SSRC is the stream's; packets of another SSRC are counted and
//!   dropped, unless [`RELOCK_AFTER`] of them arrive in a row with none of ours (the sender
//!   restarted, which picks a new SSRC).
//! - **Order and loss.** Sequence numbers are compared in wrapping arithmetic: a packet at or
//!   behind the last one is late or a duplicate and is dropped; a gap means packets were lost.
//!   The access unit being assembled is then broken: it is dropped, the depacketizer starts
//!   afresh, and the next unit handed out says so ([`RtpAccessUnit::after_loss`]), so the
//!   decoder waits for an IDR. An FU-A fragment without its start is broken the same way (the
//!   crate would glue it to nothing).
//! - **Where a picture ends.** At the marker bit, or when the timestamp changes (the marker
//!   packet was lost).

use bytes::Bytes;
use rtp::codecs::h264::H264Packet;
use rtp::packetizer::Depacketizer;
use webrtc_util::Unmarshal;

/// The dynamic payload type H.264 streams use when nothing else was agreed.
pub const DEFAULT_PAYLOAD_TYPE: u8 = 96;
/// H.264's RTP clock, Hz.
pub const CLOCK_HZ: u32 = 90_000;
/// Packets of one new SSRC in a row, with none of the stream's, after which the new one is
/// taken as the sender's restart.
pub const RELOCK_AFTER: u32 = 32;
/// The largest access unit assembled: a corrupt stream cannot grow it without bound.
pub const MAX_UNIT_LEN: usize = 4 << 20;

/// One picture's NAL units, in Annex B.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtpAccessUnit {
    /// The units with start codes.
    pub annex_b: Vec<u8>,
    /// The RTP timestamp, extended past its 32-bit wrap, in [`CLOCK_HZ`] ticks from the first
    /// packet.
    pub ticks: u64,
    /// Whether packets (or whole pictures) before this one were lost since the last unit
    /// handed out: a decoder must wait for an IDR.
    pub after_loss: bool,
}

/// What the receiver counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtpCounters {
    /// Packets taken into the stream.
    pub packets: u64,
    /// Datagrams that are not RTP, or whose H.264 payload could not be read.
    pub malformed: u64,
    /// Packets of another payload type or SSRC.
    pub foreign: u64,
    /// Packets at or behind the last sequence number.
    pub late: u64,
    /// Packets missing from the sequence.
    pub lost: u64,
    /// Access units dropped because a packet of theirs was lost or unreadable.
    pub broken_units: u64,
    /// Access units handed out.
    pub units: u64,
    /// Times the stream's SSRC changed (the sender restarted).
    pub ssrc_changes: u64,
}

/// Why a datagram was not taken.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtpRejection(pub String);

impl std::fmt::Display for RtpRejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "RTP packet: {}", self.0)
    }
}

/// Reassembles one H.264 stream's access units from its RTP packets.
#[derive(Debug)]
pub struct RtpH264Receiver {
    payload_type: u8,
    ssrc: Option<u32>,
    candidate: Option<(u32, u32)>,
    last_sequence: Option<u16>,
    depacketizer: H264Packet,
    in_fragment: bool,
    unit: Vec<u8>,
    unit_timestamp: Option<u32>,
    unit_ticks: u64,
    unit_broken: bool,
    loss_pending: bool,
    first_timestamp: Option<u32>,
    extended: u64,
    last_timestamp: u32,
    counters: RtpCounters,
}

impl RtpH264Receiver {
    /// A receiver for the stream of `payload_type`.
    pub fn new(payload_type: u8) -> Self {
        Self {
            payload_type,
            ssrc: None,
            candidate: None,
            last_sequence: None,
            depacketizer: H264Packet::default(),
            in_fragment: false,
            unit: Vec::new(),
            unit_timestamp: None,
            unit_ticks: 0,
            unit_broken: false,
            loss_pending: false,
            first_timestamp: None,
            extended: 0,
            last_timestamp: 0,
            counters: RtpCounters::default(),
        }
    }

    /// What it has counted.
    pub fn counters(&self) -> RtpCounters {
        self.counters
    }

    /// Takes one datagram; access units it completes are appended to `out`.
    pub fn push(&mut self, datagram: &[u8], out: &mut Vec<RtpAccessUnit>) -> Result<(), RtpRejection> {
        let mut raw = Bytes::copy_from_slice(datagram);
        let packet = match rtp::packet::Packet::unmarshal(&mut raw) {
            Ok(packet) if packet.header.version == 2 => packet,
            Ok(packet) => {
                self.counters.malformed += 1;
                return Err(RtpRejection(format!("version {}, expected 2", packet.header.version)));
            }
            Err(e) => {
                self.counters.malformed += 1;
                return Err(RtpRejection(format!("{} bytes: {e}", datagram.len())));
            }
        };
        let header = &packet.header;
        if header.payload_type != self.payload_type {
            self.counters.foreign += 1;
            return Err(RtpRejection(format!(
                "payload type {}, the stream's is {}",
                header.payload_type, self.payload_type
            )));
        }
        match self.ssrc {
            None => self.ssrc = Some(header.ssrc),
            Some(ours) if ours == header.ssrc => self.candidate = None,
            Some(ours) => {
                let seen = match self.candidate {
                    Some((ssrc, seen)) if ssrc == header.ssrc => seen + 1,
                    _ => 1,
                };
                self.candidate = Some((header.ssrc, seen));
                if seen < RELOCK_AFTER {
                    self.counters.foreign += 1;
                    return Err(RtpRejection(format!("SSRC {:#010x}, the stream's is {ours:#010x}", header.ssrc)));
                }
                // The sender restarted: a new stream, whose first packet this is.
                self.counters.ssrc_changes += 1;
                self.ssrc = Some(header.ssrc);
                self.candidate = None;
                self.last_sequence = None;
                self.first_timestamp = None;
                self.break_unit();
            }
        }
        if let Some(last) = self.last_sequence {
            let step = header.sequence_number.wrapping_sub(last) as i16;
            if step <= 0 {
                self.counters.late += 1;
                return Err(RtpRejection(format!(
                    "sequence {} at or behind {last}: late or duplicated",
                    header.sequence_number
                )));
            }
            if step > 1 {
                self.counters.lost += u64::from(step as u16 - 1);
                self.break_unit();
            }
        }
        self.last_sequence = Some(header.sequence_number);
        self.counters.packets += 1;
        let ticks = self.extend(header.timestamp);

        if self.unit_timestamp.is_some_and(|t| t != header.timestamp) {
            // The last unit's marker packet never came.
            self.finish(out);
        }
        self.unit_timestamp = Some(header.timestamp);
        self.unit_ticks = ticks;

        let payload = &packet.payload;
        if payload.len() >= 2 && payload[0] & 0x1f == rtp::codecs::h264::FUA_NALU_TYPE {
            let start = payload[1] & 0x80 != 0;
            if start {
                if self.in_fragment {
                    // A new fragment began before the last one ended.
                    self.break_unit();
                }
                self.in_fragment = true;
            } else if !self.in_fragment {
                self.break_unit();
                return Ok(());
            }
            if payload[1] & 0x40 != 0 {
                self.in_fragment = false;
            }
        } else if self.in_fragment {
            // A whole NAL unit in the middle of a fragmented one: its end was lost.
            self.break_unit();
        }
        if !self.unit_broken {
            match self.depacketizer.depacketize(payload) {
                Ok(bytes) => {
                    if self.unit.len() + bytes.len() > MAX_UNIT_LEN {
                        self.counters.malformed += 1;
                        self.break_unit();
                    } else {
                        self.unit.extend_from_slice(&bytes);
                    }
                }
                Err(e) => {
                    self.counters.malformed += 1;
                    self.break_unit();
                    if header.marker {
                        self.finish(out);
                    }
                    return Err(RtpRejection(format!("sequence {}: H.264 payload: {e}", header.sequence_number)));
                }
            }
        }
        if header.marker {
            self.finish(out);
        }
        Ok(())
    }

    /// The RTP timestamp in ticks from the stream's first packet, past 32-bit wraps.
    fn extend(&mut self, timestamp: u32) -> u64 {
        if self.first_timestamp.is_none() {
            self.first_timestamp = Some(timestamp);
            self.last_timestamp = timestamp;
            self.extended = 0;
            return 0;
        }
        let step = timestamp.wrapping_sub(self.last_timestamp) as i32;
        // A step backwards (B-frames, reordering) is kept relative; forwards accumulates.
        self.extended = self.extended.saturating_add_signed(i64::from(step));
        self.last_timestamp = timestamp;
        self.extended
    }

    /// Drops the unit being assembled: a packet of it is missing or unreadable.
    fn break_unit(&mut self) {
        if !self.unit.is_empty() || self.in_fragment {
            self.unit_broken = true;
        }
        self.loss_pending = true;
        self.in_fragment = false;
        self.depacketizer = H264Packet::default();
    }

    fn finish(&mut self, out: &mut Vec<RtpAccessUnit>) {
        let unit = std::mem::take(&mut self.unit);
        let broken = std::mem::replace(&mut self.unit_broken, false);
        self.in_fragment = false;
        self.unit_timestamp = None;
        if broken {
            self.counters.broken_units += 1;
            self.loss_pending = true;
            return;
        }
        if unit.is_empty() {
            return;
        }
        self.counters.units += 1;
        out.push(RtpAccessUnit {
            annex_b: unit,
            ticks: self.unit_ticks,
            after_loss: std::mem::replace(&mut self.loss_pending, false),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::video::h264;
    use rtp::codecs::h264::H264Payloader;
    use rtp::packetizer::Packetizer;
    use webrtc_util::Marshal;

    /// SPS, PPS and an IDR slice of 3,000 bytes (fragmented), then two P slices.
    fn pictures() -> Vec<Vec<u8>> {
        let idr: Vec<u8> = [0x65, 0x88].into_iter().chain((0..3000).map(|i| (i % 251 + 1) as u8)).collect();
        let mut first = Vec::new();
        for nal in [&[0x67, 0x42, 0xc0, 0x1e][..], &[0x68, 0xce, 0x38, 0x80], &idr] {
            first.extend_from_slice(&h264::START_CODE);
            first.extend_from_slice(nal);
        }
        let p = |i: u8| vec![0, 0, 0, 1, 0x41, 0x9a, i, i + 1];
        vec![first, p(1), p(2)]
    }

    fn packets(ssrc: u32, pictures: &[Vec<u8>]) -> Vec<Vec<u8>> {
        let mut packetizer = rtp::packetizer::new_packetizer(
            1200,
            DEFAULT_PAYLOAD_TYPE,
            ssrc,
            Box::<H264Payloader>::default(),
            Box::new(rtp::sequence::new_random_sequencer()),
            CLOCK_HZ,
        );
        pictures
            .iter()
            .flat_map(|p| packetizer.packetize(&Bytes::copy_from_slice(p), 3000).unwrap())
            .map(|p| p.marshal().unwrap().to_vec())
            .collect()
    }

    fn receive(receiver: &mut RtpH264Receiver, datagrams: &[Vec<u8>]) -> Vec<RtpAccessUnit> {
        let mut out = Vec::new();
        for d in datagrams {
            receiver.push(d, &mut out).ok();
        }
        out
    }

    #[test]
    fn pictures_sent_by_the_crate_come_back_whole() {
        let sent = pictures();
        let datagrams = packets(0x1234, &sent);
        assert!(datagrams.len() >= 5, "SPS+PPS as STAP-A, the IDR in FU-A fragments, two P");
        let mut receiver = RtpH264Receiver::new(DEFAULT_PAYLOAD_TYPE);
        let units = receive(&mut receiver, &datagrams);
        assert_eq!(units.len(), 3);
        for (unit, picture) in units.iter().zip(&sent) {
            let got: Vec<&[u8]> = h264::nal_units(&unit.annex_b).collect();
            let want: Vec<&[u8]> = h264::nal_units(picture).collect();
            assert_eq!(got, want);
            assert!(!unit.after_loss);
        }
        assert!(h264::holds_idr(&units[0].annex_b));
        assert_eq!(units[1].ticks - units[0].ticks, 3000);
        assert_eq!(receiver.counters().lost, 0);
    }

    #[test]
    fn a_lost_fragment_breaks_its_picture_and_flags_the_next() {
        let sent = pictures();
        let mut datagrams = packets(7, &sent);
        datagrams.remove(2); // a middle fragment of the IDR
        let mut receiver = RtpH264Receiver::new(DEFAULT_PAYLOAD_TYPE);
        let units = receive(&mut receiver, &datagrams);
        assert_eq!(units.len(), 2, "the IDR is dropped, the P pictures come");
        assert!(units[0].after_loss, "the decoder must wait for an IDR");
        assert!(!units[1].after_loss);
        assert_eq!(receiver.counters().lost, 1);
        assert_eq!(receiver.counters().broken_units, 1);
    }

    #[test]
    fn strays_duplicates_and_other_payload_types_are_dropped() {
        let sent = pictures();
        let ours = packets(1, &sent);
        let stray = packets(2, &sent);
        let mut receiver = RtpH264Receiver::new(DEFAULT_PAYLOAD_TYPE);
        let mut out = Vec::new();
        receiver.push(&ours[0], &mut out).unwrap();
        let why = receiver.push(&stray[1], &mut out).unwrap_err();
        assert!(why.0.contains("SSRC"), "{why}");
        let why = receiver.push(&ours[0], &mut out).unwrap_err();
        assert!(why.0.contains("late or duplicated"), "{why}");
        let mut other_type = ours[1].clone();
        other_type[1] = (other_type[1] & 0x80) | 97;
        assert!(receiver.push(&other_type, &mut out).unwrap_err().0.contains("payload type 97"));
        assert!(receiver.push(b"hello", &mut out).is_err());
        for d in &ours[1..] {
            receiver.push(d, &mut out).unwrap();
        }
        assert_eq!(out.len(), 3);
        let c = receiver.counters();
        assert_eq!((c.foreign, c.late, c.malformed, c.lost), (2, 1, 1, 0));
    }

    #[test]
    fn a_restarted_sender_is_followed_after_a_run_of_its_packets() {
        let sent: Vec<Vec<u8>> = (0..40u8).map(|i| vec![0, 0, 0, 1, 0x41, 0x9a, i, 1]).collect();
        let mut receiver = RtpH264Receiver::new(DEFAULT_PAYLOAD_TYPE);
        let first = receive(&mut receiver, &packets(10, &sent[..3]));
        assert_eq!(first.len(), 3);
        let after = receive(&mut receiver, &packets(11, &sent));
        assert_eq!(receiver.counters().ssrc_changes, 1);
        assert_eq!(after.len(), sent.len() - (RELOCK_AFTER as usize - 1));
    }

    #[test]
    fn a_missing_marker_ends_the_picture_at_the_next_timestamp() {
        let sent = pictures();
        let mut datagrams = packets(3, &sent);
        // Clear the marker bit of the first P picture's packet.
        let i = datagrams.len() - 2;
        datagrams[i][1] &= 0x7f;
        let mut receiver = RtpH264Receiver::new(DEFAULT_PAYLOAD_TYPE);
        let units = receive(&mut receiver, &datagrams);
        assert_eq!(units.len(), 3);
        assert_eq!(h264::nal_units(&units[1].annex_b).count(), 1);
    }
}
