//! AT commands (`spec/ardrone.md`): `AT*NAME=seq[,arg...]\r`, floats as their IEEE-754 bits read
//! as a signed 32-bit integer, sequence numbers from 1, several commands per datagram, none
//! split across two, at most 1024 bytes a datagram.

/// The REF base value every REF carries (bits 18, 20, 22, 24 and 28).
pub const REF_BASE: u32 = 0x1154_0000;
/// REF bit 9: take off (held every cycle while flying) or, cleared, land.
pub const REF_TAKEOFF: u32 = 1 << 9;
/// REF bit 8: toggles the emergency state.
pub const REF_EMERGENCY: u32 = 1 << 8;
/// Largest datagram the drone accepts.
pub const MAX_DATAGRAM: usize = 1024;

/// One AT command, without its sequence number.
#[derive(Debug, Clone, PartialEq)]
pub enum AtCommand {
    /// `AT*REF`: take off, land, emergency (the full bit field, base included).
    Ref(u32),
    /// `AT*PCMD`: `flag` bit 0 = progressive (0 hovers); the rest are fractions in [-1, 1] of
    /// the configured maxima, in the drone's signs (roll + right, pitch + nose up, gaz + up,
    /// yaw + clockwise).
    Pcmd {
        /// Flags.
        flag: i32,
        /// Roll.
        roll: f32,
        /// Pitch.
        pitch: f32,
        /// Vertical speed.
        gaz: f32,
        /// Yaw rate.
        yaw: f32,
    },
    /// `AT*PCMD_MAG`: PCMD plus the magnetometer heading and its accuracy.
    PcmdMag {
        /// Flags (bit 2: magneto mode).
        flag: i32,
        /// Roll.
        roll: f32,
        /// Pitch.
        pitch: f32,
        /// Vertical speed.
        gaz: f32,
        /// Yaw rate.
        yaw: f32,
        /// Heading.
        psi: f32,
        /// Its accuracy.
        psi_accuracy: f32,
    },
    /// `AT*FTRIM`: flat trim (on the ground only).
    Ftrim,
    /// `AT*CONFIG`: set a configuration key.
    Config {
        /// Key, `section:name`.
        key: String,
        /// Value.
        value: String,
    },
    /// `AT*CONFIG_IDS`: session, user and application ids (8 hex digits each).
    ConfigIds {
        /// Session.
        session: String,
        /// User.
        user: String,
        /// Application.
        application: String,
    },
    /// `AT*COMWDG`: resets the communication watchdog.
    Comwdg,
    /// `AT*CTRL`: `mode` 5 acknowledges a command, 4 asks for the configuration.
    Ctrl {
        /// Mode.
        mode: i32,
    },
}

impl AtCommand {
    /// Land: REF with the base only.
    pub fn land() -> Self {
        Self::Ref(REF_BASE)
    }

    /// Take off (and stay flying): REF with bit 9.
    pub fn takeoff() -> Self {
        Self::Ref(REF_BASE | REF_TAKEOFF)
    }

    /// Toggle emergency: REF with bit 8.
    pub fn emergency() -> Self {
        Self::Ref(REF_BASE | REF_EMERGENCY)
    }

    /// Hover: PCMD with every field zero.
    pub fn hover() -> Self {
        Self::Pcmd { flag: 0, roll: 0.0, pitch: 0.0, gaz: 0.0, yaw: 0.0 }
    }

    /// The command's name after `AT*`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Ref(_) => "REF",
            Self::Pcmd { .. } => "PCMD",
            Self::PcmdMag { .. } => "PCMD_MAG",
            Self::Ftrim => "FTRIM",
            Self::Config { .. } => "CONFIG",
            Self::ConfigIds { .. } => "CONFIG_IDS",
            Self::Comwdg => "COMWDG",
            Self::Ctrl { .. } => "CTRL",
        }
    }

    /// `AT*NAME=seq,...\r`.
    pub fn encode(&self, seq: u32) -> String {
        let f = |v: f32| float_arg(v).to_string();
        let q = |s: &str| format!("\"{}\"", s.replace('"', ""));
        let args: Vec<String> = match self {
            Self::Ref(bits) => vec![bits.to_string()],
            Self::Pcmd { flag, roll, pitch, gaz, yaw } => vec![flag.to_string(), f(*roll), f(*pitch), f(*gaz), f(*yaw)],
            Self::PcmdMag { flag, roll, pitch, gaz, yaw, psi, psi_accuracy } => {
                vec![flag.to_string(), f(*roll), f(*pitch), f(*gaz), f(*yaw), f(*psi), f(*psi_accuracy)]
            }
            Self::Ftrim | Self::Comwdg => vec![],
            Self::Config { key, value } => vec![q(key), q(value)],
            Self::ConfigIds { session, user, application } => vec![q(session), q(user), q(application)],
            Self::Ctrl { mode } => vec![mode.to_string(), "0".into()],
        };
        let mut out = format!("AT*{}={seq}", self.name());
        for a in args {
            out.push(',');
            out.push_str(&a);
        }
        out.push('\r');
        out
    }
}

/// A float as the drone reads it: its bit pattern as a signed 32-bit integer; -0.0 goes as 0,
/// and a non-finite value as 0 (hover) rather than garbage.
pub fn float_arg(v: f32) -> i32 {
    if v == 0.0 || !v.is_finite() {
        0
    } else {
        v.to_bits() as i32
    }
}

/// Numbers commands and packs them into datagrams.
#[derive(Debug, Clone)]
pub struct AtEncoder {
    next_seq: u32,
}

impl Default for AtEncoder {
    fn default() -> Self {
        Self { next_seq: 1 }
    }
}

impl AtEncoder {
    /// The sequence number the next command gets.
    pub fn next_seq(&self) -> u32 {
        self.next_seq
    }

    /// Starts over at 1 (the drone resets its counter when it sees 1).
    pub fn reset(&mut self) {
        self.next_seq = 1;
    }

    /// The commands as datagrams of at most [`MAX_DATAGRAM`] bytes, each command whole.
    pub fn datagrams(&mut self, commands: &[AtCommand]) -> Vec<Vec<u8>> {
        let mut out: Vec<Vec<u8>> = Vec::new();
        for c in commands {
            let text = c.encode(self.next_seq);
            self.next_seq = self.next_seq.wrapping_add(1).max(1);
            match out.last_mut() {
                Some(d) if d.len() + text.len() <= MAX_DATAGRAM => d.extend_from_slice(text.as_bytes()),
                _ => out.push(text.into_bytes()),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_go_as_their_bits() {
        assert_eq!(float_arg(0.75), 1_061_158_912);
        assert_eq!(float_arg(-0.8), -1_085_485_875);
        assert_eq!(float_arg(0.5), 1_056_964_608);
        assert_eq!(float_arg(1.0), 1_065_353_216);
        assert_eq!(float_arg(-1.0), -1_082_130_432);
        assert_eq!(float_arg(-0.0), 0);
        assert_eq!(float_arg(f32::NAN), 0);
    }

    #[test]
    fn ref_values_match_the_spec() {
        assert_eq!(AtCommand::land().encode(1), "AT*REF=1,290717696\r");
        assert_eq!(AtCommand::takeoff().encode(2), "AT*REF=2,290718208\r");
        assert_eq!(AtCommand::emergency().encode(3), "AT*REF=3,290717952\r");
        assert_eq!(AtCommand::hover().encode(4), "AT*PCMD=4,0,0,0,0,0\r");
    }

    #[test]
    fn every_command_encodes() {
        let pcmd = AtCommand::Pcmd { flag: 1, roll: -0.8, pitch: 0.5, gaz: 0.75, yaw: 1.0 };
        assert_eq!(pcmd.encode(7), "AT*PCMD=7,1,-1085485875,1056964608,1061158912,1065353216\r");
        let cfg = AtCommand::Config { key: "general:navdata_demo".into(), value: "TRUE".into() };
        assert_eq!(cfg.encode(8), "AT*CONFIG=8,\"general:navdata_demo\",\"TRUE\"\r");
        assert_eq!(AtCommand::Ctrl { mode: 5 }.encode(9), "AT*CTRL=9,5,0\r");
        assert_eq!(AtCommand::Comwdg.encode(10), "AT*COMWDG=10\r");
        assert_eq!(AtCommand::Ftrim.encode(11), "AT*FTRIM=11\r");
        let ids = AtCommand::ConfigIds {
            session: "0a1b2c3d".into(),
            user: "00000001".into(),
            application: "c0ffee00".into(),
        };
        assert_eq!(ids.encode(12), "AT*CONFIG_IDS=12,\"0a1b2c3d\",\"00000001\",\"c0ffee00\"\r");
        let mag =
            AtCommand::PcmdMag { flag: 5, roll: 0.0, pitch: 0.0, gaz: 0.0, yaw: 0.0, psi: 0.5, psi_accuracy: 1.0 };
        assert_eq!(mag.encode(13), "AT*PCMD_MAG=13,5,0,0,0,0,1056964608,1065353216\r");
    }

    #[test]
    fn datagrams_hold_whole_commands_within_1024_bytes_and_sequences_climb() {
        let mut e = AtEncoder::default();
        let commands: Vec<AtCommand> =
            (0..100).map(|_| AtCommand::Pcmd { flag: 1, roll: -0.8, pitch: 0.5, gaz: 0.75, yaw: 1.0 }).collect();
        let grams = e.datagrams(&commands);
        assert!(grams.len() > 1);
        let mut seqs = Vec::new();
        for g in &grams {
            assert!(g.len() <= MAX_DATAGRAM);
            let text = std::str::from_utf8(g).unwrap();
            assert!(text.ends_with('\r'));
            for c in text.split_terminator('\r') {
                assert!(c.starts_with("AT*PCMD="), "{c}");
                seqs.push(c[8..].split(',').next().unwrap().parse::<u32>().unwrap());
            }
        }
        assert_eq!(seqs, (1..=100).collect::<Vec<_>>());
        assert_eq!(e.next_seq(), 101);
    }
}
