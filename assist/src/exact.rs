//! The exact evaluation of `sepf.rs`, four points at a time in double precision, for SEPFs
//! whose four halves share an exponent of 2 or 4 and whose front and back halves share their
//! width and height (the shape rules of section 3.1 always give the latter).
//!
//! With `q = F^(1/n)` the radius along a point's direction is `R = |p| / q`, so
//! `rho = (|p| - R_o)/(R_o - R_i)` becomes `(q_o - 1) q_i / (q_i - q_o)`: no norm and one
//! division. Inside the inner shell (`q_i <= 1`) that value is at most -1, and on or outside the
//! outer (`q_o >= 1`) at least 0, so clamping to `[-1, 0]` reproduces (3.1.8) without branches.

use wide::{f64x4, CmpGe};

use crate::sepf::PreparedSepf;
use crate::ObstaclePoint;

/// Four points in double precision, and their inverse norms.
#[derive(Debug, Clone, Copy)]
pub struct ExactLanes {
    x: f64x4,
    y: f64x4,
    z: f64x4,
    /// `1/|p|` per lane.
    pub inv_norm: [f64; 4],
}

/// Padding for a short chunk.
const FAR_M: f64 = 1e9;

impl ExactLanes {
    /// Up to four points; missing lanes are padded far away.
    #[cfg(test)]
    pub fn new(chunk: &[ObstaclePoint]) -> Self {
        let mut lanes = Self::unset();
        lanes.set(chunk);
        lanes
    }

    /// No points yet (not a number in every lane): a place to [`Self::set`] them in.
    #[inline(always)]
    pub fn unset() -> Self {
        let nan = f64x4::splat(f64::NAN);
        Self { x: nan, y: nan, z: nan, inv_norm: [f64::NAN; 4] }
    }

    /// Sets up to four points in place, missing lanes padded far away.
    #[inline(always)]
    pub fn set(&mut self, chunk: &[ObstaclePoint]) {
        let lane = |f: fn(&ObstaclePoint) -> f64| f64x4::new(std::array::from_fn(|k| chunk.get(k).map_or(FAR_M, f)));
        let (x, y, z) = (lane(|p| p.offset_m.x), lane(|p| p.offset_m.y), lane(|p| p.offset_m.z));
        self.inv_norm = (f64x4::ONE / (x * x + y * y + z * z).sqrt()).to_array();
        (self.x, self.y, self.z) = (x, y, z);
    }
}

/// One SEPF's results for four points.
#[derive(Debug, Clone, Copy)]
pub struct LaneSamples {
    /// `F` of the outer half each point falls in; `< 1` inside the outer shell.
    pub outer_implicit: [f64; 4],
    /// `F` of the inner half; `<= 1` inside the inner shell.
    pub inner_implicit: [f64; 4],
    /// `rho`, clamped to `[-1, 0]`.
    pub rho: [f64; 4],
}

/// Inverse semi-axes of one shell: length front and back, shared width and height.
#[derive(Debug, Clone, Copy)]
struct Shell {
    inv_a_front: f64x4,
    inv_a_back: f64x4,
    inv_b: f64x4,
    inv_c: f64x4,
}

/// One SEPF prepared for [`ExactLanes`].
#[derive(Debug, Clone, Copy)]
pub struct ExactSepf {
    rows: [[f64x4; 3]; 3],
    outer: Shell,
    inner: Shell,
    exponent: u8,
}

impl ExactSepf {
    /// `None` when the halves' exponents differ or are not 2 or 4, or front and back differ in
    /// width or height.
    pub fn new(sepf: &PreparedSepf) -> Option<Self> {
        let (of, ob) = sepf.outer();
        let (inf, inb) = sepf.inner();
        let exponent = of.small_exponent()?;
        if [ob, inf, inb].iter().any(|h| h.small_exponent() != Some(exponent)) {
            return None;
        }
        let shell = |front: &crate::Prepared, back: &crate::Prepared| {
            let ([fa, fb, fc], [ba, bb, bc]) = (front.inverse_axes(), back.inverse_axes());
            (fb == bb && fc == bc).then(|| Shell {
                inv_a_front: f64x4::splat(fa),
                inv_a_back: f64x4::splat(ba),
                inv_b: f64x4::splat(fb),
                inv_c: f64x4::splat(fc),
            })
        };
        let f = &sepf.frame;
        let row = |v: &nalgebra::Vector3<f64>| [v.x, v.y, v.z].map(f64x4::splat);
        Some(Self { rows: [row(&f.x), row(&f.y), row(&f.z)], outer: shell(of, ob)?, inner: shell(inf, inb)?, exponent })
    }

    /// `F` of the half each point falls in, for one shell.
    #[inline(always)]
    fn implicit(&self, shell: &Shell, front: f64x4, local: &[f64x4; 3]) -> f64x4 {
        let tx = local[0] * front.blend(shell.inv_a_front, shell.inv_a_back);
        let (ty, tz) = (local[1] * shell.inv_b, local[2] * shell.inv_c);
        let (x2, y2, z2) = (tx * tx, ty * ty, tz * tz);
        if self.exponent == 4 {
            x2 * x2 + y2 * y2 + z2 * z2
        } else {
            x2 + y2 + z2
        }
    }

    /// `F^(1/n)`.
    #[inline(always)]
    fn root(&self, f: f64x4) -> f64x4 {
        if self.exponent == 4 {
            f.sqrt().sqrt()
        } else {
            f.sqrt()
        }
    }

    /// The four points' samples.
    #[inline(always)]
    pub fn evaluate(&self, p: &ExactLanes) -> LaneSamples {
        let local = self.rows.map(|[ax, ay, az]| ax * p.x + ay * p.y + az * p.z);
        let front = local[0].cmp_ge(f64x4::ZERO);
        let f_outer = self.implicit(&self.outer, front, &local);
        let f_inner = self.implicit(&self.inner, front, &local);
        let (q_outer, q_inner) = (self.root(f_outer), self.root(f_inner));
        let rho = ((q_outer - f64x4::ONE) * q_inner / (q_inner - q_outer)).max(f64x4::splat(-1.0)).min(f64x4::ZERO);
        LaneSamples { outer_implicit: f_outer.to_array(), inner_implicit: f_inner.to_array(), rho: rho.to_array() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AssistConfig, SepfFrame, SepfShape};
    use nalgebra::Vector3;

    #[test]
    fn lanes_match_the_scalar_sample() {
        let config = AssistConfig::default();
        let mut inside = 0;
        let cases: [(f64, bool, f64); 4] = [(1.0, true, 4.0), (0.0, false, 4.0), (0.7, true, 2.0), (1.5, true, 3.0)];
        for (speed, commanded, n) in cases {
            let config = AssistConfig { front_exponent: n, back_exponent: n, ..config.clone() };
            let shape = SepfShape::static_case(&config, speed, commanded);
            let sepf = PreparedSepf::new(SepfFrame::along(&Vector3::new(1.0, -0.4, 0.2)), &shape);
            let Some(exact) = ExactSepf::new(&sepf) else {
                assert_eq!(n, 3.0, "only n = 3 falls back to the scalar path");
                continue;
            };
            for i in 0..300 {
                let chunk: [ObstaclePoint; 4] = std::array::from_fn(|k| {
                    let t = (i * 4 + k) as f64;
                    ObstaclePoint::fixed(Vector3::new((t * 0.37).sin() * 3.0, (t * 0.73).cos() * 1.5, (t * 0.11).sin()))
                });
                let lanes = ExactLanes::new(&chunk);
                let got = exact.evaluate(&lanes);
                for (k, p) in chunk.iter().enumerate() {
                    match sepf.sample(&p.offset_m) {
                        Some(s) => {
                            inside += 1;
                            assert!(got.outer_implicit[k] < 1.0);
                            assert_eq!(got.inner_implicit[k] <= 1.0, s.inside_inner);
                            assert!((got.rho[k] - s.rho).abs() < 1e-12, "{} vs {}", got.rho[k], s.rho);
                            assert!((lanes.inv_norm[k] * s.norm_m - 1.0).abs() < 1e-15);
                        }
                        None => assert!(got.outer_implicit[k] >= 1.0 && got.rho[k] == 0.0),
                    }
                }
            }
        }
        assert!(inside > 500, "{inside}");
    }
}
