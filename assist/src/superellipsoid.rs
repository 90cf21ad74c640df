//! One half of a super-ellipsoid: semi-axes `(a, b, c)` along the local x, y, z axes and an
//! exponent `n`.
//!
//! Its radius along a unit direction `u` is the corrected (3.1.6) of `spec/sepf.md`,
//! `R(u) = (|u_x/a|^n + |u_y/b|^n + |u_z/c|^n)^(-1/n)`. The same sum evaluated on a point `p`
//! instead of a unit vector is the implicit function `F(p) = |p|^n S(u)`: `p` lies inside the
//! surface exactly when `F(p) < 1`, and `R(u) = |p| F(p)^(-1/n)`. The hot path uses that form so
//! points outside the shell cost a few multiplications and no root. The exponents 2 and 4 are
//! evaluated with multiplications; any other exponent falls back to `powf`.

use nalgebra::Vector3;
use serde::Serialize;

/// Half a super-ellipsoid, centred on the vehicle, in its SEPF's local frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SuperEllipsoid {
    /// Semi-axis along local x (the SEPF direction), metres.
    pub a_m: f64,
    /// Semi-axis along local y, metres.
    pub b_m: f64,
    /// Semi-axis along local z, metres.
    pub c_m: f64,
    /// Tip flattening exponent `n`.
    pub n: f64,
}

/// The exponent, resolved once so the hot loop does not compare floats.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Exponent {
    Two,
    Four,
    Other(f64),
}

impl Exponent {
    fn of(n: f64) -> Self {
        if n == 2.0 {
            Self::Two
        } else if n == 4.0 {
            Self::Four
        } else {
            Self::Other(n)
        }
    }

    /// `t^n` for `t >= 0`.
    #[inline(always)]
    fn pow(self, t: f64) -> f64 {
        match self {
            Self::Two => t * t,
            Self::Four => {
                let t2 = t * t;
                t2 * t2
            }
            Self::Other(n) => t.powf(n),
        }
    }

    /// `s^(-1/n)` for `s > 0`.
    #[inline(always)]
    fn inv_root(self, s: f64) -> f64 {
        match self {
            Self::Two => 1.0 / s.sqrt(),
            Self::Four => 1.0 / s.sqrt().sqrt(),
            Self::Other(n) => s.powf(-1.0 / n),
        }
    }
}

/// A [`SuperEllipsoid`] prepared for fast evaluation: inverse semi-axes and a resolved exponent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prepared {
    inv_a: f64,
    inv_b: f64,
    inv_c: f64,
    exponent: Exponent,
}

impl SuperEllipsoid {
    /// A half super-ellipsoid with the given semi-axes and exponent.
    pub fn new(a_m: f64, b_m: f64, c_m: f64, n: f64) -> Self {
        Self { a_m, b_m, c_m, n }
    }

    /// The shape prepared for repeated evaluation.
    pub fn prepare(&self) -> Prepared {
        Prepared { inv_a: 1.0 / self.a_m, inv_b: 1.0 / self.b_m, inv_c: 1.0 / self.c_m, exponent: Exponent::of(self.n) }
    }

    /// Distance from the centre to the surface along the unit direction `u` (local frame).
    pub fn radius(&self, u: &Vector3<f64>) -> f64 {
        self.prepare().radius(u)
    }
}

impl Prepared {
    /// `(1/a, 1/b, 1/c)`.
    pub(crate) fn inverse_axes(&self) -> [f64; 3] {
        [self.inv_a, self.inv_b, self.inv_c]
    }

    /// The exponent when it is one of the two evaluated by multiplication.
    pub(crate) fn small_exponent(&self) -> Option<u8> {
        match self.exponent {
            Exponent::Two => Some(2),
            Exponent::Four => Some(4),
            Exponent::Other(_) => None,
        }
    }

    /// The implicit function `F(p) = |p_x/a|^n + |p_y/b|^n + |p_z/c|^n`; `< 1` inside.
    #[inline(always)]
    pub fn implicit(&self, p: &Vector3<f64>) -> f64 {
        let e = self.exponent;
        e.pow((p.x * self.inv_a).abs()) + e.pow((p.y * self.inv_b).abs()) + e.pow((p.z * self.inv_c).abs())
    }

    /// Radius along the direction of `p`, given `|p|` and `F(p)`: `|p| F^(-1/n)`.
    #[inline(always)]
    pub fn radius_from_implicit(&self, norm_m: f64, implicit: f64) -> f64 {
        norm_m * self.exponent.inv_root(implicit)
    }

    /// Distance from the centre to the surface along the unit direction `u`.
    #[inline]
    pub fn radius(&self, u: &Vector3<f64>) -> f64 {
        self.radius_from_implicit(1.0, self.implicit(u))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes() -> [Vector3<f64>; 3] {
        [Vector3::x(), Vector3::y(), Vector3::z()]
    }

    #[test]
    fn radius_along_each_axis_is_the_semi_axis_for_n_2_and_4() {
        for n in [2.0, 4.0, 3.0] {
            let s = SuperEllipsoid::new(3.0, 2.0, 1.5, n);
            let [x, y, z] = axes();
            assert!((s.radius(&x) - 3.0).abs() < 1e-12, "n={n}");
            assert!((s.radius(&-x) - 3.0).abs() < 1e-12, "n={n}");
            assert!((s.radius(&y) - 2.0).abs() < 1e-12, "n={n}");
            assert!((s.radius(&z) - 1.5).abs() < 1e-12, "n={n}");
        }
    }

    #[test]
    fn fast_exponents_match_powf() {
        let u: Vector3<f64> = Vector3::new(0.3, -0.5, 0.7).normalize();
        for n in [2.0, 4.0] {
            let s = SuperEllipsoid::new(3.0, 2.0, 1.5, n);
            let sum = (u.x / 3.0).abs().powf(n) + (u.y / 2.0).abs().powf(n) + (u.z / 1.5).abs().powf(n);
            assert!((s.radius(&u) - sum.powf(-1.0 / n)).abs() < 1e-12);
        }
    }

    #[test]
    fn n_2_is_an_ellipsoid() {
        // On an ellipsoid the point R(u) u satisfies x^2/a^2 + y^2/b^2 + z^2/c^2 = 1.
        let s = SuperEllipsoid::new(3.0, 2.0, 1.5, 2.0);
        let u = Vector3::new(1.0, 1.0, 1.0).normalize();
        let p = u * s.radius(&u);
        let f = (p.x / 3.0).powi(2) + (p.y / 2.0).powi(2) + (p.z / 1.5).powi(2);
        assert!((f - 1.0).abs() < 1e-12);
    }

    #[test]
    fn implicit_is_below_one_exactly_inside() {
        let s = SuperEllipsoid::new(3.0, 2.0, 1.5, 4.0).prepare();
        let u = Vector3::new(0.2, 0.9, -0.3).normalize();
        let r = s.radius(&u);
        assert!(s.implicit(&(u * (r * 0.999))) < 1.0);
        assert!(s.implicit(&(u * (r * 1.001))) > 1.0);
        assert!((s.radius_from_implicit(r * 0.5, s.implicit(&(u * r * 0.5))) - r).abs() < 1e-12);
    }
}
