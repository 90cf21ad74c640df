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
