//! A plain scalar implementation of mode `sepf` (the method as printed), the benchmark's main
//! baseline: what a careful engineer writes without lanes or prefilters.
//!
//! Once per step it builds each static SEPF's shape and frame and prepares the four halves
//! (inverse semi-axes; `n = 4` evaluated by multiplication, no `powf`). Per point it takes the
//! norm and the unit vector, the outer radius along it (3.1.6 in unit-vector form) and, for
//! points inside, the inner radius and the vector of (3.1.8). Moving points (3.2) go through the
//! same per-object pass as [`crate::Assist`] uses, so both compute the same reference and the
//! benchmark's ratio measures the static pass and the per-point bookkeeping.

use nalgebra::Vector3;

use crate::combine::Combiner;
use crate::superellipsoid::Prepared;
use crate::{AssistConfig, Directions, ObstaclePoint, SepfFrame, SepfShape};

/// One static SEPF, prepared once per step.
struct Sepf {
    frame: SepfFrame,
    halves: [(Prepared, Prepared); 2],
    mu_bar: f64,
}

/// `V_ref` for a velocity command in mode `sepf`, and the points inside some outer shell
/// (static or moving; a point inside both counts twice).
pub fn reference(
    config: &AssistConfig,
    command: &Vector3<f64>,
    velocity: &Vector3<f64>,
    points: &[ObstaclePoint],
) -> (Vector3<f64>, usize) {
    let speed = velocity.norm();
    let command_norm = command.norm();
    let commanded = command_norm > config.command_threshold;
    let shape = SepfShape::static_case(config, speed, commanded);
    let halves = [
        (shape.outer_front.prepare(), shape.inner_front.prepare()),
        (shape.outer_back.prepare(), shape.inner_back.prepare()),
    ];
    let mut sepfs = Vec::with_capacity(2);
    if commanded && config.directions != Directions::Motion {
        sepfs.push(Sepf { frame: SepfFrame::along(command), halves, mu_bar: command_norm });
    }
    if speed > config.motion_threshold_mps && config.directions != Directions::Command {
        sepfs.push(Sepf { frame: SepfFrame::along(velocity), halves, mu_bar: speed });
    }
    let mut combiner = Combiner::new(config.combine);
    let mut active = 0;
    for point in points {
        let p = point.offset_m;
        let norm = p.norm();
        if !(norm.is_finite() && norm > 1e-9) {
            continue;
        }
        let u = p / norm;
        let mut hit = false;
        for sepf in &sepfs {
            let local = sepf.frame.to_local(&u);
            let (outer, inner) = &sepf.halves[usize::from(local.x < 0.0)];
            let r_o = outer.radius(&local);
            if norm >= r_o {
                continue;
            }
            let r_i = inner.radius(&local);
            hit = true;
            let v = if norm <= r_i { u * sepf.mu_bar } else { -u * (sepf.mu_bar * ((norm - r_i) / (r_o - r_i) - 1.0)) };
            combiner.add(&v);
        }
        active += usize::from(hit);
    }
    let (moving, moving_active) = crate::moving::avoidance(config, points, velocity);
    (command - combiner.finish() - moving, active + moving_active)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Assist, AssistInput, AssistMode, Command};
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn agrees_with_the_assist_in_mode_sepf(
            command in prop::array::uniform3(-2.0f64..2.0),
            velocity in prop::array::uniform3(-2.0f64..2.0),
            raw in prop::collection::vec((prop::array::uniform3(-4.0f64..4.0), 0u8..4), 1..60),
        ) {
            let config = AssistConfig { mode: AssistMode::Sepf, ..Default::default() };
            // A quarter of the points belong to an object moving toward the vehicle.
            let points: Vec<ObstaclePoint> = raw
                .into_iter()
                .map(|(p, kind)| {
                    let p = Vector3::from(p);
                    if kind == 0 {
                        ObstaclePoint { offset_m: p, velocity_mps: Some(Vector3::new(-1.0, 0.2, 0.0)), object_id: Some(7) }
                    } else {
                        ObstaclePoint { offset_m: p, velocity_mps: Some(Vector3::zeros()), object_id: None }
                    }
                })
                .collect();
            let (command, velocity) = (Vector3::from(command), Vector3::from(velocity));
            let (plain, _) = reference(&config, &command, &velocity, &points);
            let fast = Assist::new(config).unwrap().step(&AssistInput {
                command: Command::Velocity(command),
                vehicle_velocity_mps: velocity,
                points: &points,
                scan: Default::default(), spread_m: 0.0,
                ranges: crate::VerticalRanges::default(),
            });
            prop_assert!((plain - fast.reference).norm() < 1e-6, "{plain} vs {}", fast.reference);
        }
    }
}
