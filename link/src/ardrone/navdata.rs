//! Navdata packets (`spec/ardrone.md`): a 16-byte header (magic, state bits, sequence,
//! vision flag), then options `{u16 tag, u16 size, payload}` up to the checksum option (tag
//! 0xFFFF), whose value is the wrapping sum of every byte before it. The decoder checks the
//! magic, every option's size against the packet, and the checksum; it keeps the demo option
//! (tag 0) and skips unknown tags by their size. [`encode`] writes the same format, for the
//! emulator and for tests.

use crate::LinkError;

/// The header's magic number.
pub const MAGIC: u32 = 0x5566_7788;
/// The magic some firmware sends; accepted too.
pub const MAGIC_ALT: u32 = 0x5566_7789;
/// Largest packet.
pub const MAX_PACKET: usize = 4096;
/// Tag of the demo option.
pub const TAG_DEMO: u16 = 0;
/// Tag of the checksum option.
pub const TAG_CHECKSUM: u16 = 0xFFFF;
/// Size of the demo option, header included.
pub const DEMO_SIZE: u16 = 148;

/// State bits the link acts on.
pub mod state {
    /// The drone is flying.
    pub const FLYING: u32 = 1 << 0;
    /// A command was acknowledged (cleared by `AT*CTRL=..,5,0`).
    pub const COMMAND_ACK: u32 = 1 << 6;
    /// Streaming demo navdata.
    pub const NAVDATA_DEMO: u32 = 1 << 10;
    /// Waiting for the navdata configuration.
    pub const BOOTSTRAP: u32 = 1 << 11;
    /// Battery too low to fly.
    pub const BATTERY_LOW: u32 = 1 << 15;
    /// The drone heard no command for 50 ms; answer with `AT*COMWDG`.
    pub const COM_WATCHDOG: u32 = 1 << 30;
    /// Emergency.
    pub const EMERGENCY: u32 = 1 << 31;
}

/// The demo option's fields, in the drone's units and frame (x forward, y right, z down).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Demo {
    /// Control state, major part (`ctrl_state >> 16`): 2 landed, 3 flying, 4 hovering, 6 taking
    /// off, 8 landing, ...
    pub ctrl_state: u32,
    /// Battery, percent.
    pub battery_percent: u32,
    /// Pitch, millidegrees, + nose up.
    pub theta_mdeg: f32,
    /// Roll, millidegrees, + right side down.
    pub phi_mdeg: f32,
    /// Yaw, millidegrees, + clockwise.
    pub psi_mdeg: f32,
    /// Altitude, millimetres (UNCONFIRMED: some sources say centimetres; the link's scale is
    /// configurable).
    pub altitude_mm: i32,
    /// Velocity, mm/s, drone frame.
    pub velocity_mmps: [f32; 3],
}

/// One decoded packet.
#[derive(Debug, Clone, PartialEq)]
pub struct Navdata {
    /// State bits.
    pub state: u32,
    /// Sequence number.
    pub sequence: u32,
    /// The vision flag.
    pub vision_defined: i32,
    /// The demo option, when present.
    pub demo: Option<Demo>,
    /// Tags of options skipped.
    pub skipped_tags: Vec<u16>,
}

impl Navdata {
    /// Whether a state bit is set.
    pub fn has(&self, bit: u32) -> bool {
        self.state & bit != 0
    }
}

fn bad(reason: impl Into<String>) -> LinkError {
    LinkError::Navdata(reason.into())
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_bits(u32_at(b, at))
}

/// Decodes a packet; any malformation is an error naming what, never a panic.
pub fn decode(packet: &[u8]) -> Result<Navdata, LinkError> {
    if packet.len() < 16 {
        return Err(bad(format!("{} bytes, shorter than the 16-byte header", packet.len())));
    }
    if packet.len() > MAX_PACKET {
        return Err(bad(format!("{} bytes, over {MAX_PACKET}", packet.len())));
    }
    let magic = u32_at(packet, 0);
    if magic != MAGIC && magic != MAGIC_ALT {
        return Err(bad(format!("header {magic:#010x}, expected {MAGIC:#010x}")));
    }
    let mut out = Navdata {
        state: u32_at(packet, 4),
        sequence: u32_at(packet, 8),
        vision_defined: u32_at(packet, 12) as i32,
        demo: None,
        skipped_tags: Vec::new(),
    };
    let mut at = 16;
    loop {
        if at + 4 > packet.len() {
            return Err(bad(format!("no checksum option: options end at byte {at} of {}", packet.len())));
        }
        let (tag, size) = (u16_at(packet, at), usize::from(u16_at(packet, at + 2)));
        if size < 4 || at + size > packet.len() {
            return Err(bad(format!("option {tag:#06x} at byte {at} has size {size}, past the packet or under 4")));
        }
        match tag {
            TAG_CHECKSUM => {
                if size != 8 {
                    return Err(bad(format!("checksum option of size {size}, expected 8")));
                }
                let want = u32_at(packet, at + 4);
                let got = packet[..at].iter().fold(0u32, |s, b| s.wrapping_add(u32::from(*b)));
                if want != got {
                    return Err(bad(format!("checksum {want:#x}, the bytes sum to {got:#x}")));
                }
                return Ok(out);
            }
            TAG_DEMO if size >= 40 => {
                let p = at;
                out.demo = Some(Demo {
                    ctrl_state: u32_at(packet, p + 4) >> 16,
                    battery_percent: u32_at(packet, p + 8),
                    theta_mdeg: f32_at(packet, p + 12),
                    phi_mdeg: f32_at(packet, p + 16),
                    psi_mdeg: f32_at(packet, p + 20),
                    altitude_mm: u32_at(packet, p + 24) as i32,
                    velocity_mmps: [f32_at(packet, p + 28), f32_at(packet, p + 32), f32_at(packet, p + 36)],
                });
            }
            TAG_DEMO => return Err(bad(format!("demo option of size {size}, under 40"))),
            other => out.skipped_tags.push(other),
        }
        at += size;
    }
}

/// Encodes a packet (demo option when given, then the checksum).
pub fn encode(state: u32, sequence: u32, demo: Option<&Demo>) -> Vec<u8> {
    let mut b = Vec::with_capacity(16 + usize::from(DEMO_SIZE) + 8);
    for v in [MAGIC, state, sequence, 0] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    if let Some(d) = demo {
        let start = b.len();
        b.extend_from_slice(&TAG_DEMO.to_le_bytes());
        b.extend_from_slice(&DEMO_SIZE.to_le_bytes());
        b.extend_from_slice(&(d.ctrl_state << 16).to_le_bytes());
        b.extend_from_slice(&d.battery_percent.to_le_bytes());
        for f in [d.theta_mdeg, d.phi_mdeg, d.psi_mdeg] {
            b.extend_from_slice(&f.to_le_bytes());
        }
        b.extend_from_slice(&d.altitude_mm.to_le_bytes());
        for f in d.velocity_mmps {
            b.extend_from_slice(&f.to_le_bytes());
        }
        b.resize(start + usize::from(DEMO_SIZE), 0);
    }
    let sum = b.iter().fold(0u32, |s, x| s.wrapping_add(u32::from(*x)));
    b.extend_from_slice(&TAG_CHECKSUM.to_le_bytes());
    b.extend_from_slice(&8u16.to_le_bytes());
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A real bootstrap packet from the spec.
    const BOOTSTRAP: [u8; 24] = [
        0x88, 0x77, 0x66, 0x55, 0x10, 0x0c, 0x80, 0x4f, 0x01, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff, 0x08, 0x00, 0xa6, 0x02,
        0, 0,
    ];

    #[test]
    fn the_real_bootstrap_packet_decodes() {
        let n = decode(&BOOTSTRAP).unwrap();
        assert_eq!(n.state, 0x4F80_0C10);
        assert_eq!(n.sequence, 1);
        assert!(n.has(state::BOOTSTRAP) && !n.has(state::COMMAND_ACK) && n.demo.is_none());
        assert_eq!(encode(0x4F80_0C10, 1, None), BOOTSTRAP.to_vec(), "and our encoder writes it byte for byte");
    }

    #[test]
    fn demo_round_trips_and_unknown_options_are_skipped() {
        let d = Demo {
            ctrl_state: 4,
            battery_percent: 87,
            theta_mdeg: -1500.0,
            phi_mdeg: 250.5,
            psi_mdeg: 90_000.0,
            altitude_mm: 1234,
            velocity_mmps: [500.0, -20.0, 3.0],
        };
        let mut p = encode(0x4F80_0C50 | state::FLYING, 42, Some(&d));
        assert_eq!(decode(&p).unwrap().demo, Some(d));
        // Insert an unknown option before the checksum and fix the checksum.
        let cks_at = p.len() - 8;
        p.splice(cks_at..cks_at, [0x10, 0x00, 0x08, 0x00, 1, 2, 3, 4]);
        let cks_at = p.len() - 8;
        let sum = p[..cks_at].iter().fold(0u32, |s, b| s.wrapping_add(u32::from(*b)));
        p[cks_at + 4..].copy_from_slice(&sum.to_le_bytes());
        let n = decode(&p).unwrap();
        assert_eq!(n.skipped_tags, vec![0x10]);
        assert_eq!(n.demo, Some(d));
    }

    #[test]
    fn malformed_packets_say_what_is_wrong() {
        let mut bad_sum = BOOTSTRAP;
        bad_sum[20] ^= 1;
        assert!(decode(&bad_sum).unwrap_err().to_string().contains("checksum"));
        let mut bad_magic = BOOTSTRAP;
        bad_magic[0] = 0;
        assert!(decode(&bad_magic).unwrap_err().to_string().contains("header"));
        assert!(decode(&BOOTSTRAP[..16]).unwrap_err().to_string().contains("no checksum option"));
        assert!(decode(&BOOTSTRAP[..20]).unwrap_err().to_string().contains("past the packet"));
        let mut bad_size = BOOTSTRAP;
        bad_size[18] = 2;
        assert!(decode(&bad_size).unwrap_err().to_string().contains("size"));
        assert!(decode(&[1, 0, 0, 0]).is_err());
        let mut alt = BOOTSTRAP;
        alt[0] = 0x89;
        alt[20] = 0xa7;
        assert!(decode(&alt).is_ok(), "the alternative magic is accepted");
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
            // Any answer is fine; only a panic fails.
            decode(&bytes).ok();
        }

        #[test]
        fn arbitrary_options_after_a_valid_header_never_panic(tail in prop::collection::vec(any::<u8>(), 0..300)) {
            let mut p = BOOTSTRAP[..16].to_vec();
            p.extend(tail);
            // Any answer is fine; only a panic fails.
            decode(&p).ok();
        }
    }
}
