//! One SEPF placed in the world: a [`SepfShape`] in a [`SepfFrame`], prepared for evaluating
//! many points.
//!
//! [`PreparedSepf::sample`] answers, for one obstacle point `p_ro`, whether it lies inside the
//! outer shell and if so where between the shells: `rho = (|p| - R_o)/(R_o - R_i)`, which is the
//! thesis's `(|p| - R_i)/(R_o - R_i) - 1` (3.1.7) written with one subtraction less, clamped to
//! `[-1, 0]`. The outside test needs no square root (see `superellipsoid.rs`); `|p|` and the two
//! radii are computed only for points inside the outer shell.

use nalgebra::Vector3;

use crate::superellipsoid::Prepared;
use crate::{SepfFrame, SepfShape};

/// Where a point lies relative to one SEPF, for points inside its outer shell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The point in the SEPF's local frame.
    pub local: Vector3<f64>,
    /// `|p_ro|`.
    pub norm_m: f64,
    /// `(|p| - R_o)/(R_o - R_i)`, clamped to `[-1, 0]`.
    pub rho: f64,
    /// `R_i` along the point's direction.
    pub inner_radius_m: f64,
    /// `R_o` along the point's direction.
    pub outer_radius_m: f64,
    /// True when the point is inside the inner (forbidden) shell.
    pub inside_inner: bool,
    /// True when the point is in the front half (`u_x >= 0`).
    pub front: bool,
}

/// An SEPF ready for per-point evaluation.
#[derive(Debug, Clone, Copy)]
pub struct PreparedSepf {
    /// The SEPF's frame.
    pub frame: SepfFrame,
    outer_front: Prepared,
    outer_back: Prepared,
    inner_front: Prepared,
    inner_back: Prepared,
}

impl PreparedSepf {
    /// Prepares `shape` oriented along `frame`.
    pub fn new(frame: SepfFrame, shape: &SepfShape) -> Self {
        Self {
            frame,
            outer_front: shape.outer_front.prepare(),
            outer_back: shape.outer_back.prepare(),
            inner_front: shape.inner_front.prepare(),
            inner_back: shape.inner_back.prepare(),
        }
    }

    /// The outer halves (front, back).
    pub(crate) fn outer(&self) -> (&Prepared, &Prepared) {
        (&self.outer_front, &self.outer_back)
    }

    /// The inner halves (front, back).
    pub(crate) fn inner(&self) -> (&Prepared, &Prepared) {
        (&self.inner_front, &self.inner_back)
    }

    /// Evaluates a point `p_ro` (vehicle centre to obstacle point, world axes). `None` when the
    /// point is on or outside the outer shell.
    #[inline(always)]
    pub fn sample(&self, p: &Vector3<f64>) -> Option<Sample> {
        let local = self.frame.to_local(p);
        let front = local.x >= 0.0;
        let (outer, inner) =
            if front { (&self.outer_front, &self.inner_front) } else { (&self.outer_back, &self.inner_back) };
        let f_outer = outer.implicit(&local);
        if f_outer >= 1.0 {
            return None;
        }
        let norm_m = local.norm();
        let f_inner = inner.implicit(&local);
        let outer_radius_m = outer.radius_from_implicit(norm_m, f_outer);
        let inner_radius_m = inner.radius_from_implicit(norm_m, f_inner);
        let inside_inner = f_inner <= 1.0;
        let rho = if inside_inner {
            -1.0
        } else {
            ((norm_m - outer_radius_m) / (outer_radius_m - inner_radius_m)).clamp(-1.0, 0.0)
        };
        Some(Sample { local, norm_m, rho, inner_radius_m, outer_radius_m, inside_inner, front })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AssistConfig;

    #[test]
    fn front_and_back_halves_are_selected_by_the_sign_along_the_direction() {
        let config = AssistConfig::default();
        let shape = SepfShape::static_case(&config, 1.0, true);
        let direction = Vector3::new(0.0, 1.0, 0.0);
        let sepf = PreparedSepf::new(SepfFrame::along(&direction), &shape);
        // 2 m along +y is inside the 5 m front half; 2 m along -y is outside the 1.5 m back half.
        let ahead = sepf.sample(&Vector3::new(0.0, 2.0, 0.0)).expect("inside the front half");
        assert!(ahead.front);
        assert!((ahead.outer_radius_m - shape.outer_front.a_m).abs() < 1e-12);
        assert!((ahead.inner_radius_m - shape.inner_front.a_m).abs() < 1e-12);
        assert!(sepf.sample(&Vector3::new(0.0, -2.0, 0.0)).is_none());
        let behind = sepf.sample(&Vector3::new(0.0, -1.0, 0.0)).expect("inside the back half");
        assert!(!behind.front);
        assert!((behind.outer_radius_m - shape.outer_back.a_m).abs() < 1e-12);
        assert!((behind.rho - (1.0 - 1.5) / (1.5 - 0.65)).abs() < 1e-12);
    }
}
