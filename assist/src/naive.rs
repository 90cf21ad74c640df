//! A literal transcription of the static case, kept as the baseline the benchmark measures
//! against and as an independent check of the fast path.
//!
//! Per point and per SEPF it recomputes the shape, takes the spherical angles of the point in
//! the SEPF frame with `atan2`/`acos`, evaluates the corrected (3.1.6) with `powf` for both
//! shells, and applies (3.1.8) with the magnitudes of 3.3.4. No shortcuts: every point pays for
//! both radii and a square root whether or not it is near the vehicle.

use nalgebra::Vector3;

use crate::combine::Combiner;
use crate::{AssistConfig, Directions, ObstaclePoint, SepfFrame, SepfShape, SuperEllipsoid};

/// (3.1.6) corrected, from the spherical angles: `theta` from local x in the x-y plane, `phi`
/// from local z.
fn radius_from_angles(shape: &SuperEllipsoid, theta: f64, phi: f64) -> f64 {
    let n = shape.n;
    let x = (theta.cos() * phi.sin() / shape.a_m).abs().powf(n);
    let y = (theta.sin() * phi.sin() / shape.b_m).abs().powf(n);
    let z = (phi.cos() / shape.c_m).abs().powf(n);
    1.0 / (x + y + z).powf(1.0 / n)
}

/// `V_Sca` of one point for one SEPF, from the formulas as printed (3.1.8).
fn point_vector(
    config: &AssistConfig,
    direction: &Vector3<f64>,
    speed: f64,
    commanded: bool,
    mu_bar: f64,
    p_ro: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let shape = SepfShape::static_case(config, speed, commanded);
    let frame = SepfFrame::along(direction);
    let local = frame.to_local(p_ro);
    let norm = (local.x.powf(2.0) + local.y.powf(2.0) + local.z.powf(2.0)).sqrt();
    let theta = local.y.atan2(local.x);
    let phi = (local.z / norm).acos();
    let front = theta.cos() * phi.sin() >= 0.0;
    let (inner, outer) =
        if front { (shape.inner_front, shape.outer_front) } else { (shape.inner_back, shape.outer_back) };
    let r_i = radius_from_angles(&inner, theta, phi);
    let r_o = radius_from_angles(&outer, theta, phi);
    let n_or = -p_ro / norm;
    if norm >= r_o {
        None
    } else if norm <= r_i {
        Some(-n_or * mu_bar)
    } else {
        Some(n_or * (mu_bar * ((norm - r_i) / (r_o - r_i) - 1.0)))
    }
}

/// The static avoidance vector `V_Sca` and the number of points inside some outer shell, for
/// a velocity command, computed the slow way.
pub fn static_avoidance(
    config: &AssistConfig,
    command: &Vector3<f64>,
    velocity: &Vector3<f64>,
    points: &[Vector3<f64>],
) -> (Vector3<f64>, usize) {
    let speed = velocity.norm();
    let command_norm = command.norm();
    let commanded = command_norm > config.command_threshold;
    let mut sepfs = Vec::new();
    if commanded && config.directions != Directions::Motion {
        sepfs.push((*command, command_norm));
    }
    if speed > config.motion_threshold_mps && config.directions != Directions::Command {
        sepfs.push((*velocity, speed));
    }
    let mut combiner = Combiner::new(config.combine);
    let mut active = 0;
    for p in points {
        let mut hit = false;
        for (direction, mu_bar) in &sepfs {
            if let Some(v) = point_vector(config, direction, speed, commanded, *mu_bar, p) {
                combiner.add(&v);
                hit = true;
            }
        }
        active += usize::from(hit);
    }
    (combiner.finish(), active)
}

/// `V_ref` for a velocity command in mode `sepf`: the slow static pass above, and moving points
/// (3.2) through the same per-object pass as [`crate::Assist`], so it computes what the
/// assist does.
pub fn reference(
    config: &AssistConfig,
    command: &Vector3<f64>,
    velocity: &Vector3<f64>,
    points: &[ObstaclePoint],
) -> Vector3<f64> {
    let positions: Vec<Vector3<f64>> = points.iter().map(|p| p.offset_m).collect();
    let (static_vector, _) = static_avoidance(config, command, velocity, &positions);
    command - static_vector - crate::moving::avoidance(config, points, velocity).0
}
