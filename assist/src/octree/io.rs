//! OctoMap's map files, as bytes (the caller reads and writes the file):
//!
//! - `.bt`: a text header (`# Octomap OcTree binary file`, `id OcTree`, `size`, `res`, `data`),
//!   then depth-first two bytes per inner node, two bits per child: `01` occupied leaf, `10`
//!   free leaf, `11` inner, `00` absent (children 0-3 in the first byte, low bits first).
//!   Maximum likelihood only: reading sets leaves to the clamping values.
//! - `.ot`: a text header (`# Octomap OcTree file`, ...), then depth-first per node its log-odds
//!   (`f32`, little-endian) and a byte with one bit per existing child.
//!
//! Both are what OctoMap 1.9's `writeBinary` and `write` produce and its readers accept.

use super::{OccupancyOctree, OccupancyParams, DEPTH, NONE};
use crate::AssistError;

/// The tree type OctoMap names in the header.
const TREE_ID: &str = "OcTree";
const BT_HEADER: &str = "# Octomap OcTree binary file";
const OT_HEADER: &str = "# Octomap OcTree file";

fn bad(reason: impl Into<String>) -> AssistError {
    AssistError::MapFile(reason.into())
}

fn header(first: &str, nodes: usize, resolution: f64) -> Vec<u8> {
    format!(
        "{first}\n# (feel free to add / change comments, but leave the first line as it is!)\n#\nid {TREE_ID}\nsize {nodes}\nres {resolution}\ndata\n"
    )
    .into_bytes()
}

/// The header's size and resolution, and where the data starts.
fn parse_header(bytes: &[u8], first: &str) -> Result<(usize, f64, usize), AssistError> {
    if !bytes.starts_with(first.as_bytes()) {
        let seen: String = String::from_utf8_lossy(&bytes[..bytes.len().min(40)]).chars().take(40).collect();
        return Err(bad(format!("the first line is not `{first}` (starts `{}`)", seen.escape_debug())));
    }
    let mut pos = 0;
    let line = |pos: &mut usize| -> Result<String, AssistError> {
        let rest = &bytes[*pos..];
        let end = rest.iter().position(|&b| b == b'\n').ok_or_else(|| bad("the header ends before `data`"))?;
        *pos += end + 1;
        String::from_utf8(rest[..end].to_vec()).map_err(|_| bad("the header is not text"))
    };
    let head = line(&mut pos)?;
    if !head.starts_with(first) {
        return Err(bad(format!(
            "the first line is `{}`, expected `{first}`",
            head.chars().take(60).collect::<String>()
        )));
    }
    let (mut id, mut size, mut res) = (None, None, None);
    loop {
        let l = line(&mut pos)?;
        let l = l.trim();
        if l.starts_with('#') || l.is_empty() {
            continue;
        }
        let (key, value) = l.split_once(' ').unwrap_or((l, ""));
        match key {
            "id" => id = Some(value.trim().to_owned()),
            "size" => size = Some(value.trim().parse::<usize>().map_err(|_| bad(format!("bad size `{value}`")))?),
            "res" => res = Some(value.trim().parse::<f64>().map_err(|_| bad(format!("bad res `{value}`")))?),
            "data" => break,
            other => return Err(bad(format!("unknown header key `{other}`"))),
        }
    }
    match id.as_deref() {
        Some(TREE_ID) => {}
        Some(other) => return Err(bad(format!("tree type `{other}`; only `{TREE_ID}` is supported"))),
        None => return Err(bad("no `id` line")),
    }
    let size = size.ok_or_else(|| bad("no `size` line"))?;
    let res = res.filter(|r| r.is_finite() && *r > 0.0).ok_or_else(|| bad("no positive `res`"))?;
    Ok((size, res, pos))
}

impl OccupancyOctree {
    fn children_of(&self, node: u32) -> Option<[u32; 8]> {
        let block = self.nodes[node as usize].children;
        (block != NONE).then(|| self.blocks[block as usize])
    }

    /// The map as a `.bt` file.
    pub fn to_bt(&self) -> Vec<u8> {
        let mut data = Vec::new();
        let mut nodes = 0;
        if self.root != NONE {
            nodes = 1;
            self.write_bt_node(self.root, &mut data, &mut nodes);
        }
        let mut out = header(BT_HEADER, nodes, self.params.resolution_m);
        out.extend(data);
        out
    }

    fn write_bt_node(&self, node: u32, out: &mut Vec<u8>, count: &mut usize) {
        let Some(children) = self.children_of(node) else { return };
        let mut bits = 0u16;
        for (i, &c) in children.iter().enumerate() {
            if c == NONE {
                continue;
            }
            *count += 1;
            let code = if self.nodes[c as usize].children != NONE {
                0b11
            } else if self.nodes[c as usize].log_odds >= self.params.occupied_log_odds {
                0b10 // bit 2i+1 set: "01" in OctoMap's (bit 2i, bit 2i+1) order
            } else {
                0b01
            };
            bits |= code << (2 * i);
        }
        out.extend_from_slice(&[bits as u8, (bits >> 8) as u8]);
        for &c in &children {
            if c != NONE && self.nodes[c as usize].children != NONE {
                self.write_bt_node(c, out, count);
            }
        }
    }

    /// Reads a `.bt` file with OctoMap's default sensor model.
    pub fn from_bt(bytes: &[u8]) -> Result<Self, AssistError> {
        let (size, res, start) = parse_header(bytes, BT_HEADER)?;
        let mut tree = Self::new(OccupancyParams::new(res));
        if size == 0 {
            return Ok(tree);
        }
        tree.root = tree.new_node(0.0);
        let mut pos = start;
        tree.read_bt_node(tree.root, bytes, &mut pos, 0)?;
        tree.check_size(size)?;
        Ok(tree)
    }

    fn read_bt_node(&mut self, node: u32, bytes: &[u8], pos: &mut usize, depth: u32) -> Result<(), AssistError> {
        if depth >= DEPTH {
            return Err(bad("inner node at the leaf depth"));
        }
        let pair = bytes.get(*pos..*pos + 2).ok_or_else(|| bad("truncated: the node data ends early"))?;
        let bits = u16::from(pair[0]) | (u16::from(pair[1]) << 8);
        *pos += 2;
        let block = self.new_block();
        self.nodes[node as usize].children = block;
        let mut inner = Vec::new();
        for i in 0..8 {
            let value = match (bits >> (2 * i)) & 0b11 {
                0b00 => continue,
                0b10 => self.params.clamp_max_log_odds,
                0b01 => self.params.clamp_min_log_odds,
                _ => 0.0,
            };
            let c = self.new_node(value);
            self.blocks[block as usize][i] = c;
            if (bits >> (2 * i)) & 0b11 == 0b11 {
                inner.push(c);
            }
        }
        for c in inner {
            self.read_bt_node(c, bytes, pos, depth + 1)?;
        }
        self.set_max_of_children(node);
        Ok(())
    }

    fn check_size(&self, size: usize) -> Result<(), AssistError> {
        let read = self.node_count();
        if read != size {
            return Err(bad(format!("the header says {size} nodes, the data holds {read}")));
        }
        Ok(())
    }

    /// The map as an `.ot` file (full log-odds).
    pub fn to_ot(&self) -> Vec<u8> {
        let mut data = Vec::new();
        let mut nodes = 0;
        if self.root != NONE {
            self.write_ot_node(self.root, &mut data, &mut nodes);
        }
        let mut out = header(OT_HEADER, nodes, self.params.resolution_m);
        out.extend(data);
        out
    }

    fn write_ot_node(&self, node: u32, out: &mut Vec<u8>, count: &mut usize) {
        *count += 1;
        out.extend_from_slice(&self.nodes[node as usize].log_odds.to_le_bytes());
        let children = self.children_of(node).unwrap_or([NONE; 8]);
        let bits = children.iter().enumerate().filter(|(_, &c)| c != NONE).fold(0u8, |b, (i, _)| b | (1 << i));
        out.push(bits);
        for &c in &children {
            if c != NONE {
                self.write_ot_node(c, out, count);
            }
        }
    }

    /// Reads an `.ot` file with OctoMap's default sensor model.
    pub fn from_ot(bytes: &[u8]) -> Result<Self, AssistError> {
        let (size, res, start) = parse_header(bytes, OT_HEADER)?;
        let mut tree = Self::new(OccupancyParams::new(res));
        if size == 0 {
            return Ok(tree);
        }
        let mut pos = start;
        tree.root = tree.read_ot_node(bytes, &mut pos, 0)?;
        tree.check_size(size)?;
        Ok(tree)
    }

    fn read_ot_node(&mut self, bytes: &[u8], pos: &mut usize, depth: u32) -> Result<u32, AssistError> {
        let raw = bytes.get(*pos..*pos + 5).ok_or_else(|| bad("truncated: the node data ends early"))?;
        let value = f32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]);
        if !value.is_finite() {
            return Err(bad("a node's log-odds is not finite"));
        }
        let bits = raw[4];
        *pos += 5;
        let node = self.new_node(value);
        if bits != 0 {
            if depth >= DEPTH {
                return Err(bad("children below the leaf depth"));
            }
            let block = self.new_block();
            self.nodes[node as usize].children = block;
            for i in 0..8 {
                if bits & (1 << i) != 0 {
                    let c = self.read_ot_node(bytes, pos, depth + 1)?;
                    self.blocks[block as usize][i] = c;
                }
            }
        }
        Ok(node)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// Any bytes, or a valid header followed by any bytes (and a node count that may lie):
        /// an error or a map, never a panic; what is built is bounded by the bytes read.
        #[test]
        fn any_bytes_read_as_an_error_or_a_map(
            body in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..400),
            nodes in 0usize..1_000_000,
        ) {
            for read in [OccupancyOctree::from_bt(&body), OccupancyOctree::from_ot(&body)] {
                if let Err(e) = read {
                    proptest::prop_assert!(!e.to_string().is_empty());
                }
            }
            for h in [BT_HEADER, OT_HEADER] {
                let mut bytes = header(h, nodes, 0.1);
                bytes.extend_from_slice(&body);
                let read = if h == BT_HEADER { OccupancyOctree::from_bt(&bytes) } else { OccupancyOctree::from_ot(&bytes) };
                match read {
                    Ok(tree) => proptest::prop_assert!(tree.node_count() <= 1 + 8 * body.len()),
                    Err(e) => proptest::prop_assert!(!e.to_string().is_empty()),
                }
            }
        }
    }

    fn sample() -> OccupancyOctree {
        let mut t = OccupancyOctree::new(OccupancyParams::new(0.1));
        let wall: Vec<[f32; 3]> =
            (-10..=10).flat_map(|i| (0..10).map(move |j| [2.0, i as f32 * 0.1, j as f32 * 0.1])).collect();
        for _ in 0..3 {
            t.insert_scan([0.0, 0.0, 0.5], &wall);
        }
        t
    }

    #[test]
    fn ot_round_trips_exactly() {
        let t = sample();
        let back = OccupancyOctree::from_ot(&t.to_ot()).unwrap();
        assert_eq!(back.leaves(), t.leaves());
    }

    #[test]
    fn bt_round_trips_the_occupancy() {
        let t = sample();
        let bytes = t.to_bt();
        assert!(bytes.starts_with(b"# Octomap OcTree binary file\n"));
        let back = OccupancyOctree::from_bt(&bytes).unwrap();
        assert_eq!(back.occupied_voxels(), t.occupied_voxels());
        let free =
            |t: &OccupancyOctree| t.leaves().iter().filter(|l| l.2 < 0.0).map(|l| (l.0, l.1)).collect::<Vec<_>>();
        assert_eq!(free(&back), free(&t));
    }

    #[test]
    fn truncated_and_foreign_files_say_why() {
        let bytes = sample().to_bt();
        let cut = &bytes[..bytes.len() - 3];
        assert!(OccupancyOctree::from_bt(cut).unwrap_err().to_string().contains("truncated"));
        let ot = sample().to_ot();
        assert!(OccupancyOctree::from_ot(&ot[..ot.len() / 2]).unwrap_err().to_string().contains("truncated"));
        assert!(OccupancyOctree::from_bt(b"PNG\x89 not a map").unwrap_err().to_string().contains("first line"));
        assert!(OccupancyOctree::from_bt(&ot).is_err(), "an .ot is not a .bt");
        let color = String::from_utf8_lossy(&bytes).replacen("id OcTree", "id ColorOcTree", 1);
        assert!(OccupancyOctree::from_bt(color.as_bytes()).unwrap_err().to_string().contains("ColorOcTree"));
        assert!(OccupancyOctree::from_bt(b"# Octomap OcTree binary file\nid OcTree\n").is_err());
    }
}
