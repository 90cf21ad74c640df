//! What the video code needs to know of an H.264 bitstream without decoding it: where the NAL
//! units of an Annex B access unit start (ITU-T H.264 annex B: a `00 00 01` or `00 00 00 01`
//! start code before each), and their types (clause 7.4.1, table 7-1), so a receiver can tell
//! an access unit that starts a clean picture (an IDR, with its parameter sets) from one that
//! needs the pictures before it.

/// A NAL unit's type (`nal_unit_type`, the low five bits of its first byte), by the names the
/// receivers and the log use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NalType {
    /// A slice of a picture that refers to earlier ones (type 1).
    Slice,
    /// A slice of an IDR picture: decoding can start here (type 5).
    IdrSlice,
    /// Supplemental enhancement information (type 6).
    Sei,
    /// Sequence parameter set (type 7).
    Sps,
    /// Picture parameter set (type 8).
    Pps,
    /// Access unit delimiter (type 9).
    AccessUnitDelimiter,
    /// Any other type, with its number.
    Other(u8),
}

impl NalType {
    /// The type of a NAL unit from its first byte.
    pub fn of_header(byte: u8) -> Self {
        match byte & 0x1f {
            1 => Self::Slice,
            5 => Self::IdrSlice,
            6 => Self::Sei,
            7 => Self::Sps,
            8 => Self::Pps,
            9 => Self::AccessUnitDelimiter,
            other => Self::Other(other),
        }
    }

    /// Whether the unit carries picture data (a slice).
    pub fn is_slice(self) -> bool {
        matches!(self, Self::Slice | Self::IdrSlice) || matches!(self, Self::Other(2..=4))
    }
}

/// The Annex B start code put before each NAL unit we write.
pub const START_CODE: [u8; 4] = [0, 0, 0, 1];

/// The NAL units of an Annex B byte stream, without their start codes, in order. Bytes before
/// the first start code are not a NAL unit and are skipped; trailing zero bytes of a unit
/// (the next start code's leading zero) are trimmed.
pub fn nal_units(annex_b: &[u8]) -> impl Iterator<Item = &[u8]> {
    let mut rest = match find_start(annex_b, 0) {
        Some((_, after)) => &annex_b[after..],
        None => &annex_b[annex_b.len()..],
    };
    std::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        let (unit, next) = match find_start(rest, 0) {
            Some((at, after)) => (&rest[..at], &rest[after..]),
            None => (rest, &rest[rest.len()..]),
        };
        rest = next;
        let mut end = unit.len();
        while end > 0 && unit[end - 1] == 0 {
            end -= 1;
        }
        Some(&unit[..end])
    })
    .filter(|unit| !unit.is_empty())
}

/// The next `00 00 01` at or after `from`: where it starts and where the unit after it starts.
fn find_start(bytes: &[u8], from: usize) -> Option<(usize, usize)> {
    let mut i = from;
    while i + 3 <= bytes.len() {
        // Skip fast: a start code has a 1 at its third byte, after two zeros.
        if bytes[i + 2] > 1 {
            i += 3;
        } else if bytes[i] == 0 && bytes[i + 1] == 0 && bytes[i + 2] == 1 {
            return Some((i, i + 3));
        } else {
            i += 1;
        }
    }
    None
}

/// Whether an access unit holds an IDR slice: a decoder that lost the stream may start again here.
pub fn holds_idr(annex_b: &[u8]) -> bool {
    nal_units(annex_b).any(|unit| NalType::of_header(unit[0]) == NalType::IdrSlice)
}

/// Whether an access unit holds a slice at all (a parameter-set-only unit does not).
pub fn holds_slice(annex_b: &[u8]) -> bool {
    nal_units(annex_b).any(|unit| NalType::of_header(unit[0]).is_slice())
}

/// Splits an Annex B stream into access units: a new one begins at an access unit delimiter,
/// or at a parameter set, SEI or slice that follows a slice of the current one whose
/// `first_mb_in_slice` is 0 (clause 7.4.1.2.3, enough for streams of one slice per picture
/// and for those that mark their units with delimiters, which is what encoders for drones and
/// our tests write). Each unit is returned in Annex B with four-byte start codes.
pub fn access_units(annex_b: &[u8]) -> Vec<Vec<u8>> {
    let mut units: Vec<Vec<u8>> = Vec::new();
    let mut current: Vec<u8> = Vec::new();
    let mut current_has_slice = false;
    for nal in nal_units(annex_b) {
        let kind = NalType::of_header(nal[0]);
        let starts_picture = kind.is_slice() && nal.len() > 1 && nal[1] & 0x80 != 0; // first_mb_in_slice == 0 (ue(v) "1")
        let begins_unit = match kind {
            NalType::AccessUnitDelimiter => true,
            NalType::Sps | NalType::Pps | NalType::Sei => current_has_slice,
            _ => starts_picture && current_has_slice,
        };
        if begins_unit && !current.is_empty() {
            units.push(std::mem::take(&mut current));
            current_has_slice = false;
        }
        current.extend_from_slice(&START_CODE);
        current.extend_from_slice(nal);
        current_has_slice |= kind.is_slice();
    }
    if !current.is_empty() {
        units.push(current);
    }
    units
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_units_at_three_and_four_byte_start_codes() {
        let stream = [0, 0, 0, 1, 0x67, 1, 2, 0, 0, 1, 0x68, 3, 0, 0, 0, 1, 0x65, 0x88, 0, 0];
        let units: Vec<&[u8]> = nal_units(&stream).collect();
        assert_eq!(units, vec![&[0x67, 1, 2][..], &[0x68, 3][..], &[0x65, 0x88][..]]);
        assert!(holds_idr(&stream));
        assert!(!holds_idr(&[0, 0, 1, 0x41, 0x9a]));
        assert!(holds_slice(&[0, 0, 1, 0x41, 0x9a]));
        assert!(!holds_slice(&[0, 0, 1, 0x67, 0x42]));
        assert_eq!(nal_units(&[1, 2, 3]).count(), 0, "no start code, no unit");
    }

    #[test]
    fn access_units_begin_at_delimiters_and_at_new_pictures() {
        // SPS, PPS, IDR slice (first_mb 0), P slice (first_mb 0), P slice continuing (first_mb != 0).
        let mut stream = Vec::new();
        for nal in [&[0x67, 0x42][..], &[0x68, 0xce], &[0x65, 0x88, 1], &[0x41, 0x9a, 2], &[0x41, 0x40, 3]] {
            stream.extend_from_slice(&START_CODE);
            stream.extend_from_slice(nal);
        }
        let units = access_units(&stream);
        assert_eq!(units.len(), 2, "{units:?}");
        assert!(holds_idr(&units[0]));
        assert_eq!(nal_units(&units[0]).count(), 3);
        assert_eq!(nal_units(&units[1]).count(), 2, "the continuing slice stays in its picture");
        // Delimiters start units whatever follows.
        let aud = [0, 0, 0, 1, 0x09, 0xf0, 0, 0, 0, 1, 0x41, 0x9a, 0, 0, 0, 1, 0x09, 0xf0, 0, 0, 0, 1, 0x41, 0x9a];
        assert_eq!(access_units(&aud).len(), 2);
    }
}
