//! OctoMap's voxel keys: 16 bits per axis, `floor(coord / res) + 32768`, so the tree spans
//! about +-3276.8 m at 0.1 m. Coordinates go through single precision first, as OctoMap's
//! `point3d` does, and the scale is applied in double precision with its `resolution_factor`,
//! so a point on a voxel face lands in the same voxel OctoMap puts it in.

/// The key offset (`tree_max_val`).
pub const KEY_OFFSET: i32 = 32768;

/// One voxel's key at the leaf depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct OcKey(pub [u16; 3]);

impl OcKey {
    /// The key packed into one integer (x in the low bits), for hashing and sorting.
    pub fn packed(self) -> u64 {
        u64::from(self.0[0]) | (u64::from(self.0[1]) << 16) | (u64::from(self.0[2]) << 32)
    }

    /// The key of a packed integer.
    pub fn unpacked(p: u64) -> Self {
        Self([p as u16, (p >> 16) as u16, (p >> 32) as u16])
    }

    /// Which of a node's eight children holds this key at `level` (15 = just below the root,
    /// 0 = the leaves' parent): bit 0 from x, 1 from y, 2 from z, as OctoMap's
    /// `computeChildIdx`.
    pub fn child_index(self, level: u32) -> usize {
        let bit = |k: u16| usize::from((k >> level) & 1);
        bit(self.0[0]) | (bit(self.0[1]) << 1) | (bit(self.0[2]) << 2)
    }
}

/// Key conversions at one resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyFrame {
    resolution: f64,
    factor: f64,
}

impl KeyFrame {
    /// Keys for voxels of edge `resolution_m`.
    pub fn new(resolution_m: f64) -> Self {
        Self { resolution: resolution_m, factor: 1.0 / resolution_m }
    }

    /// Voxel edge.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// One axis: `None` outside the key range (never wrapped) or for non-finite input.
    pub fn axis_key(&self, coord: f32) -> Option<u16> {
        let scaled = (self.factor * f64::from(coord)).floor();
        if !scaled.is_finite() {
            return None;
        }
        let k = scaled + f64::from(KEY_OFFSET);
        (k >= 0.0 && k < 2.0 * f64::from(KEY_OFFSET)).then_some(k as u16)
    }

    /// The key of a point, or `None` outside the key range.
    pub fn key(&self, p: [f32; 3]) -> Option<OcKey> {
        Some(OcKey([self.axis_key(p[0])?, self.axis_key(p[1])?, self.axis_key(p[2])?]))
    }

    /// Centre of a key's voxel along one axis (OctoMap's `keyToCoord`).
    pub fn axis_centre(&self, k: u16) -> f64 {
        (f64::from(i32::from(k) - KEY_OFFSET) + 0.5) * self.resolution
    }

    /// Centre of a key's voxel.
    pub fn centre(&self, k: OcKey) -> [f64; 3] {
        k.0.map(|a| self.axis_centre(a))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip_and_refuse_out_of_range() {
        let f = KeyFrame::new(0.1);
        assert_eq!(f.axis_key(0.0), Some(32768));
        assert_eq!(f.axis_key(-0.01), Some(32767));
        assert_eq!(f.axis_key(0.25), Some(32770));
        let k = f.key([1.23, -4.56, 0.05]).unwrap();
        let c = f.centre(k);
        assert!((c[0] - 1.25).abs() < 1e-9 && (c[1] + 4.55).abs() < 1e-9 && (c[2] - 0.05).abs() < 1e-9, "{c:?}");
        assert_eq!(f.axis_key(3276.9), None, "beyond +3276.8 m at 0.1 m");
        assert_eq!(f.axis_key(-3276.9), None);
        assert_eq!(f.axis_key(f32::NAN), None);
        assert_eq!(OcKey::unpacked(k.packed()), k);
    }

    #[test]
    fn child_index_takes_one_bit_per_axis() {
        let k = OcKey([0b10, 0b01, 0b11]);
        assert_eq!(k.child_index(0), 0b110);
        assert_eq!(k.child_index(1), 0b101);
    }
}
