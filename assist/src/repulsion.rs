//! The avoidance vector one point contributes to one SEPF.
//!
//! Static (3.1.8 with the magnitude rule of 3.3.4): `V_Sca = mu_bar * rho * n_or`, pointing at
//! the obstacle, zero on the outer shell and `mu_bar` at the inner shell.
//!
//! Moving (3.2.16): the gradient of `P_Drep` (3.2.3) with respect to `p_or` and `v_rel`. With
//! `D = R_o - R_i`, `rho` as in `sepf.rs`, `t = (v_rel + v_ro n_or)/|p|` (the part of `v_rel`
//! across the line of sight, over the distance) and `xi` of (3.2.12):
//!
//! ```text
//! grad_p P = (2 mu / D) (rho n_or - rho^2 xi v_ro t)       (3.2.5, 3.2.10)
//! grad_v P = (2 mu / D) (      - rho^2 xi v_ro n_or)       (3.2.6, 3.2.11)
//! ```
//!
//! whose sum is (3.2.15) with `mu_bar_1`, `mu_bar_2` multiplied out. `xi` is written as
//! `(R_i/a_fi)^(n+1) |u_x|^n / a_max`, the same quantity with the roots folded. It is zero on the
//! back half and when `a_fi` is clamped, since `R_i` then does not depend on `v_ro`. Inside the
//! inner shell `rho` is held at -1, which keeps the vector continuous and bounded.

use nalgebra::Vector3;

use crate::sepf::{PreparedSepf, Sample};
use crate::{AssistConfig, SepfFrame, SepfShape};

/// `V_Sca` of one point: `mu_bar * rho * n_or` with `n_or = -p_ro/|p_ro|`.
#[inline(always)]
pub fn static_vector(p_ro: &Vector3<f64>, sample: &Sample, mu_bar: f64) -> Vector3<f64> {
    p_ro * (-mu_bar * sample.rho / sample.norm_m)
}

/// `V_Dca` of one point, split into its two gradients so each can be checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingVector {
    /// `grad_{p_or} P_Drep`.
    pub position_part: Vector3<f64>,
    /// `grad_{v_rel} P_Drep`.
    pub velocity_part: Vector3<f64>,
    /// Where the point lies in its SEPF.
    pub sample: Sample,
    /// `v_ro`, the closing speed (> 0).
    pub closing_speed_mps: f64,
}

impl MovingVector {
    /// `V_Dca = grad_p P + grad_v P` (3.2.4).
    pub fn total(&self) -> Vector3<f64> {
        self.position_part + self.velocity_part
    }
}

/// `v_ro = v_rel . n_ro` (3.2.1).
#[inline]
pub fn closing_speed_mps(p_ro: &Vector3<f64>, v_rel: &Vector3<f64>) -> f64 {
    v_rel.dot(p_ro) / p_ro.norm()
}

/// `V_Dca` of one point of a moving obstacle whose SEPF lies along `frame`; `None` when the
/// point is receding (`v_ro <= 0`) or outside the outer shell.
pub fn moving_vector(
    config: &AssistConfig,
    frame: &SepfFrame,
    p_ro: &Vector3<f64>,
    v_rel: &Vector3<f64>,
) -> Option<MovingVector> {
    let v_ro = closing_speed_mps(p_ro, v_rel);
    if v_ro.is_nan() || v_ro <= 0.0 {
        return None;
    }
    let shape = SepfShape::moving_case(config, v_ro);
    let sample = PreparedSepf::new(*frame, &shape).sample(p_ro)?;
    let xi = if sample.front && !shape.inner_clamped {
        let a = shape.inner_front.a_m;
        let n = shape.inner_front.n;
        let u_x = sample.local.x / sample.norm_m;
        (sample.inner_radius_m / a).powf(n + 1.0) * u_x.abs().powf(n) / config.max_decel_mps2
    } else {
        0.0
    };
    let d = sample.outer_radius_m - sample.inner_radius_m;
    let n_or = -p_ro / sample.norm_m;
    let across = (v_rel + n_or * v_ro) / sample.norm_m;
    let scale = 2.0 * config.moving_mu / d;
    let rho = sample.rho;
    let k = rho * rho * xi * v_ro;
    Some(MovingVector {
        position_part: (n_or * rho - across * k) * scale,
        velocity_part: n_or * (-k * scale),
        sample,
        closing_speed_mps: v_ro,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `P_Drep` (3.2.3) with the angular position `u` (SEPF frame) and the frame held fixed,
    /// as (3.2.14) assumes: only `a_fi` moves, through `v_ro(p_or, v_rel)`.
    fn potential(config: &AssistConfig, u: &Vector3<f64>, p_or: &Vector3<f64>, v_rel: &Vector3<f64>) -> f64 {
        let p_ro = -p_or;
        let v_ro = closing_speed_mps(&p_ro, v_rel);
        let shape = SepfShape::moving_case(config, v_ro);
        let (inner, outer) =
            if u.x >= 0.0 { (shape.inner_front, shape.outer_front) } else { (shape.inner_back, shape.outer_back) };
        let (r_i, r_o) = (inner.radius(u), outer.radius(u));
        let norm = p_or.norm();
        if norm >= r_o {
            0.0
        } else if norm <= r_i {
            config.moving_mu
        } else {
            config.moving_mu * ((norm - r_i) / (r_o - r_i) - 1.0).powi(2)
        }
    }

    fn gradient(f: impl Fn(&Vector3<f64>) -> f64, at: &Vector3<f64>) -> Vector3<f64> {
        let h = 1e-6;
        Vector3::from_fn(|i, _| {
            let mut plus = *at;
            let mut minus = *at;
            plus[i] += h;
            minus[i] -= h;
            (f(&plus) - f(&minus)) / (2.0 * h)
        })
    }

    #[test]
    fn moving_vector_matches_finite_differences_of_the_potential() {
        let config = AssistConfig::default();
        let cases = [
            (Vector3::new(2.5, 0.3, 0.1), Vector3::new(1.2, -0.4, 0.2)),
            (Vector3::new(1.8, -0.5, 0.2), Vector3::new(1.0, 0.8, 0.0)),
            (Vector3::new(3.0, 0.2, -0.3), Vector3::new(2.0, 0.0, 0.5)),
        ];
        let mut checked = 0;
        for (p_ro, v_rel) in cases {
            let frame = SepfFrame::along(&p_ro);
            let mv = moving_vector(&config, &frame, &p_ro, &v_rel).expect("point is inside and closing");
            assert!(!mv.sample.inside_inner && mv.sample.rho > -1.0 && mv.sample.rho < 0.0, "{mv:?}");
            let u = mv.sample.local / mv.sample.norm_m;
            let p_or = -p_ro;
            let grad_p = gradient(|p| potential(&config, &u, p, &v_rel), &p_or);
            let grad_v = gradient(|v| potential(&config, &u, &p_or, v), &v_rel);
            assert!(
                (grad_p - mv.position_part).norm() < 1e-5 * (1.0 + grad_p.norm()),
                "{grad_p} vs {}",
                mv.position_part
            );
            assert!(
                (grad_v - mv.velocity_part).norm() < 1e-5 * (1.0 + grad_v.norm()),
                "{grad_v} vs {}",
                mv.velocity_part
            );
            assert!(mv.velocity_part.norm() > 1e-3, "the velocity term must be exercised");
            checked += 1;
        }
        assert_eq!(checked, 3);
    }

    #[test]
    fn receding_points_contribute_nothing() {
        let config = AssistConfig::default();
        let p_ro = Vector3::new(2.0, 0.0, 0.0);
        let frame = SepfFrame::along(&p_ro);
        assert!(moving_vector(&config, &frame, &p_ro, &Vector3::new(-1.0, 0.3, 0.0)).is_none());
        assert!(moving_vector(&config, &frame, &p_ro, &Vector3::new(0.0, 1.0, 0.0)).is_none());
        assert!(moving_vector(&config, &frame, &p_ro, &Vector3::new(1.0, 0.0, 0.0)).is_some());
    }
}
