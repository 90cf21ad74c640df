//! A four-wide test of which points may lie inside an SEPF's outer shell, so the exact
//! per-point evaluation in `sepf.rs` (in f64) runs only for those.
//!
//! Most of a scan lies outside the narrow shells, and for those points the whole cost is this
//! test: the point in the SEPF frame and the implicit function of the outer half it falls in.
//! It runs on four points at a time in `wide::f32x4` (one SSE register; `wide` is nalgebra's
//! own SIMD backend). Single precision is enough for a filter: the mask is a superset of the
//! points the exact test accepts (a slack of 1e-4 on `F < 1` covers the rounding, which is
//! about 1e-6 for points within the sensor's range), and the exact test decides.

use nalgebra::Vector3;
use wide::{f32x4, CmpEq, CmpGe, CmpLt};

use crate::sepf::PreparedSepf;
use crate::ObstaclePoint;

/// Slack on `F < 1` so the mask never drops a point the exact test would keep.
const SLACK: f32 = 1e-4;
/// Padding for a short chunk: far outside any shell.
const FAR_M: f32 = 1e9;

/// Four points' coordinates in single precision, one lane each.
#[derive(Debug, Clone, Copy)]
pub struct Lanes {
    x: f32x4,
    y: f32x4,
    z: f32x4,
}

impl Lanes {
    /// Up to four points; missing lanes are padded far away.
    #[inline(always)]
    pub fn new(chunk: &[ObstaclePoint]) -> Self {
        if let [a, b, c, d] = chunk {
            let (a, b, c, d) = (&a.offset_m, &b.offset_m, &c.offset_m, &d.offset_m);
            let lane = |f: fn(&Vector3<f64>) -> f64| f32x4::new([f(a) as f32, f(b) as f32, f(c) as f32, f(d) as f32]);
            return Self { x: lane(|p| p.x), y: lane(|p| p.y), z: lane(|p| p.z) };
        }
        let lane = |f: fn(&Vector3<f64>) -> f64| {
            f32x4::new(std::array::from_fn(|k| chunk.get(k).map_or(FAR_M, |p| f(&p.offset_m) as f32)))
        };
        Self { x: lane(|p| p.x), y: lane(|p| p.y), z: lane(|p| p.z) }
    }

    /// The lanes' x, y and z.
    #[inline(always)]
    pub fn xyz(&self) -> (f32x4, f32x4, f32x4) {
        (self.x, self.y, self.z)
    }

    /// Bit `i` set when lane `i` is certainly finite and off the vehicle's centre. A clear
    /// bit only means "check exactly": single precision overflows and underflows sooner.
    #[inline(always)]
    pub fn plainly_valid(&self) -> i32 {
        // `0 v` is 0 for finite `v` and NaN for infinite or NaN `v`.
        let zero = f32x4::ZERO;
        let finite = (self.x * zero + self.y * zero + self.z * zero).cmp_eq(zero);
        let off_centre = (self.x * self.x + self.y * self.y + self.z * self.z).cmp_ge(f32x4::splat(1e-12));
        (finite & off_centre).move_mask()
    }
}

/// The outer-shell test of one SEPF, prepared for lanes. The outer halves share their width
/// and height (`b_fo = b_bo`, `c_fo = c_bo`), so the y and z rows of the rotation are scaled
/// by them once and only the length differs between front and back.
#[derive(Debug, Clone, Copy)]
pub struct OuterTest {
    x_row: [f32x4; 3],
    y_row_scaled: [f32x4; 3],
    z_row_scaled: [f32x4; 3],
    front_inv_a: f32x4,
    back_inv_a: f32x4,
    exponent: u8,
}

impl OuterTest {
    /// `None` when the outer halves do not share an exponent of 2 or 4 and their width and
    /// height; callers then test every point exactly.
    pub fn new(sepf: &PreparedSepf) -> Option<Self> {
        let (front, back) = sepf.outer();
        let exponent = front.small_exponent().filter(|&n| back.small_exponent() == Some(n))?;
        let [fa, fb, fc] = front.inverse_axes();
        let [ba, bb, bc] = back.inverse_axes();
        if fb != bb || fc != bc {
            return None;
        }
        let f = &sepf.frame;
        let row = |v: &Vector3<f64>, scale: f64| [v.x, v.y, v.z].map(|c| f32x4::splat((c * scale) as f32));
        Some(Self {
            x_row: row(&f.x, 1.0),
            y_row_scaled: row(&f.y, fb),
            z_row_scaled: row(&f.z, fc),
            front_inv_a: f32x4::splat(fa as f32),
            back_inv_a: f32x4::splat(ba as f32),
            exponent,
        })
    }

    /// Bit `i` is set when point `i` may lie inside the outer shell.
    #[inline(always)]
    pub fn mask(&self, p: &Lanes) -> i32 {
        let dot = |[ax, ay, az]: [f32x4; 3]| ax * p.x + ay * p.y + az * p.z;
        let x = dot(self.x_row);
        let front = x.cmp_ge(f32x4::ZERO);
        let tx = x * front.blend(self.front_inv_a, self.back_inv_a);
        let (ty, tz) = (dot(self.y_row_scaled), dot(self.z_row_scaled));
        // Even powers: no absolute value needed.
        let (x2, y2, z2) = (tx * tx, ty * ty, tz * tz);
        let f = if self.exponent == 4 { x2 * x2 + y2 * y2 + z2 * z2 } else { x2 + y2 + z2 };
        f.cmp_lt(f32x4::splat(1.0 + SLACK)).move_mask()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AssistConfig, SepfFrame, SepfShape};

    #[test]
    fn mask_agrees_with_the_exact_test() {
        let config = AssistConfig::default();
        let mut seen = [0usize; 2];
        for (speed, commanded) in [(1.0, true), (0.0, false), (2.5, true)] {
            let shape = SepfShape::static_case(&config, speed, commanded);
            let sepf = PreparedSepf::new(SepfFrame::along(&Vector3::new(1.0, -0.4, 0.2)), &shape);
            let test = OuterTest::new(&sepf).unwrap();
            for i in 0..400 {
                let chunk: [ObstaclePoint; 4] = std::array::from_fn(|k| {
                    let t = (i * 4 + k) as f64;
                    ObstaclePoint::fixed(Vector3::new(
                        (t * 0.37).sin() * 5.0,
                        (t * 0.73).cos() * 2.0,
                        (t * 0.11).sin() * 1.2,
                    ))
                });
                let lanes = Lanes::new(&chunk);
                assert_eq!(lanes.plainly_valid(), 0b1111);
                let mask = test.mask(&lanes);
                for (k, p) in chunk.iter().enumerate() {
                    let inside = sepf.sample(&p.offset_m).is_some();
                    assert!(mask & (1 << k) != 0 || !inside, "dropped {}", p.offset_m);
                    seen[usize::from(inside)] += 1;
                }
            }
        }
        assert!(seen[0] > 300 && seen[1] > 300, "both sides exercised: {seen:?}");
    }

    #[test]
    fn padding_and_bad_lanes_are_flagged() {
        let chunk = [
            ObstaclePoint::fixed(Vector3::new(1.0, 0.0, 0.0)),
            ObstaclePoint::fixed(Vector3::new(f64::NAN, 0.0, 0.0)),
            ObstaclePoint::fixed(Vector3::zeros()),
        ];
        let lanes = Lanes::new(&chunk);
        assert_eq!(lanes.plainly_valid(), 0b1001, "lane 3 is padding: valid but far");
        let sepf = PreparedSepf::new(
            SepfFrame::along(&Vector3::x()),
            &SepfShape::static_case(&AssistConfig::default(), 1.0, true),
        );
        assert_eq!(OuterTest::new(&sepf).unwrap().mask(&lanes) & 0b1000, 0, "padding is outside");
    }
}
