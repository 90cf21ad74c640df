//! Behaviour of `Assist::step` that the thesis's argument rests on (sections 3.1-3.3).

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use assist::{
    Assist, AssistConfig, AssistInput, AssistMode, Avoidance, Combine, Command, Directions, ObstaclePoint, ShellRole,
};
use nalgebra::Vector3;
use proptest::prelude::*;

fn assist() -> Assist {
    Assist::new(AssistConfig::default()).unwrap()
}

fn step(
    assist: &mut dyn Avoidance,
    command: Vector3<f64>,
    velocity: Vector3<f64>,
    points: &[ObstaclePoint],
) -> assist::AssistOutput {
    assist.step(&AssistInput {
        command: Command::Velocity(command),
        vehicle_velocity_mps: velocity,
        points,
        scan: Default::default(),
        spread_m: 0.0,
        ranges: assist::VerticalRanges::default(),
    })
}

fn fixed(points: &[Vector3<f64>]) -> Vec<ObstaclePoint> {
    points.iter().copied().map(ObstaclePoint::fixed).collect()
}

/// A wall at `x = distance`, sampled on a grid symmetric about the vehicle.
fn wall(distance_m: f64) -> Vec<ObstaclePoint> {
    let mut points = Vec::new();
    for i in -20..=20 {
        for k in -10..=10 {
            points.push(ObstaclePoint::fixed(Vector3::new(distance_m, i as f64 * 0.1, k as f64 * 0.1)));
        }
    }
    points
}

/// Avoidance along +x for one point straight ahead at `distance`, vehicle at `speed`.
fn ahead(distance_m: f64, command_mps: f64, speed_mps: f64) -> f64 {
    let out = step(
        &mut assist(),
        Vector3::new(command_mps, 0.0, 0.0),
        Vector3::new(speed_mps, 0.0, 0.0),
        &fixed(&[Vector3::new(distance_m, 0.0, 0.0)]),
    );
    out.static_avoidance.x
}

#[test]
fn zero_outside_the_outer_shell_and_reference_equals_command() {
    let mut a = assist();
    let command = Vector3::new(1.3, 0.4, -0.1);
    let velocity = Vector3::new(0.8, 0.2, 0.0);
    // Behind and beside the vehicle beyond the outer width, and beyond the sensor range ahead.
    let points = fixed(&[
        Vector3::new(-1.6, 0.0, 0.0),
        Vector3::new(0.0, 1.6, 0.0),
        Vector3::new(0.0, 0.0, -1.1),
        Vector3::new(5.5, 0.0, 0.0),
    ]);
    let out = step(&mut a, command, velocity, &points);
    assert_eq!(out.active_points, 0);
    assert_eq!(out.static_avoidance, Vector3::zeros());
    assert_eq!(out.reference, command, "V_ref must equal V_in exactly");
}

#[test]
fn continuous_at_both_shells_and_maximal_at_the_inner() {
    let (command, speed) = (2.0, 1.0);
    let config = AssistConfig::default();
    let r_o = config.sensor_range_m;
    let r_i = assist::inner_front_length_m(&config, speed);
    let eps = 1e-6;
    assert!(ahead(r_o + eps, command, speed).abs() < 1e-12);
    assert!(ahead(r_o - eps, command, speed).abs() < 1e-5);
    assert!((ahead(r_i + eps, command, speed) - command).abs() < 1e-5);
    assert!((ahead(r_i - eps, command, speed) - command).abs() < 1e-12);
    assert!((ahead(r_i * 0.5, command, speed) - command).abs() < 1e-12, "inside the inner shell: mu_bar");
    // In between it grows monotonically toward the obstacle.
    let mut last = 0.0;
    for k in 1..20 {
        let d = r_o - (r_o - r_i) * k as f64 / 20.0;
        let v = ahead(d, command, speed);
        assert!(v > last && v <= command, "{d}: {v}");
        last = v;
    }
}

#[test]
fn magnitude_follows_the_command_and_the_speed() {
    // Command SEPF: mu_bar = |V_in|; the motion SEPF sees the point too, with mu_bar = |v_r|.
    assert!((ahead(0.5, 0.7, 0.0) - 0.7).abs() < 1e-12);
    assert!((ahead(0.5, 0.7, 1.2) - 1.2).abs() < 1e-12);
}

#[test]
fn at_rest_without_command_next_to_any_static_obstacle_hovers() {
    let mut a = assist();
    for points in [wall(0.5), wall(-0.4), fixed(&[Vector3::new(0.2, 0.1, 0.0), Vector3::new(0.0, 0.0, -0.5)])] {
        let out = step(&mut a, Vector3::zeros(), Vector3::zeros(), &points);
        assert_eq!(out.reference, Vector3::zeros());
        assert!(out.shells.is_empty());
    }
}

#[test]
fn symmetric_wall_cancels_tangential_components() {
    let mut a = assist();
    let out = step(&mut a, Vector3::new(2.0, 0.0, 0.0), Vector3::new(2.0, 0.0, 0.0), &wall(2.0));
    assert!(out.active_points > 0);
    assert!(out.static_avoidance.x > 0.5);
    assert!(out.static_avoidance.y.abs() < 1e-9 && out.static_avoidance.z.abs() < 1e-9, "{}", out.static_avoidance);
    // Sum would not cancel less, but it would grow with the cloud: max+min does not.
    let mut dense = wall(2.0);
    dense.extend(wall(2.0));
    let again = step(&mut a, Vector3::new(2.0, 0.0, 0.0), Vector3::new(2.0, 0.0, 0.0), &dense);
    assert_eq!(again.static_avoidance, out.static_avoidance);
}

#[test]
fn combination_rules_differ_as_the_thesis_says() {
    let rule = |combine| {
        let mut a = Assist::new(AssistConfig { combine, ..Default::default() }).unwrap();
        step(&mut a, Vector3::new(2.0, 0.0, 0.0), Vector3::new(2.0, 0.0, 0.0), &wall(2.0)).static_avoidance.x
    };
    let (max_min, sum, mean) = (rule(Combine::MaxMin), rule(Combine::Sum), rule(Combine::Mean));
    assert!(sum > 10.0 * max_min, "sum grows with the cloud: {sum} vs {max_min}");
    assert!(mean < max_min, "mean dilutes: {mean} vs {max_min}");
}

#[test]
fn directions_select_the_sepfs() {
    let roles = |directions| {
        let mut a = Assist::new(AssistConfig { directions, ..Default::default() }).unwrap();
        let out = step(&mut a, Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 1.0, 0.0), &[]);
        out.shells.iter().map(|s| s.role).collect::<Vec<_>>()
    };
    assert_eq!(roles(Directions::Both), vec![ShellRole::Command, ShellRole::Motion]);
    assert_eq!(roles(Directions::Command), vec![ShellRole::Command]);
    assert_eq!(roles(Directions::Motion), vec![ShellRole::Motion]);
}

#[test]
fn non_finite_points_are_skipped_and_counted() {
    let mut a = assist();
    let mut points = wall(2.0);
    let clean = step(&mut a, Vector3::new(2.0, 0.0, 0.0), Vector3::new(2.0, 0.0, 0.0), &points);
    points.push(ObstaclePoint::fixed(Vector3::new(f64::NAN, 0.0, 0.0)));
    points.push(ObstaclePoint::fixed(Vector3::new(1.0, f64::INFINITY, 0.0)));
    points.push(ObstaclePoint {
        velocity_mps: Some(Vector3::new(f64::NAN, 0.0, 0.0)),
        ..ObstaclePoint::fixed(Vector3::x())
    });
    points.push(ObstaclePoint::fixed(Vector3::zeros()));
    let out = step(&mut a, Vector3::new(2.0, 0.0, 0.0), Vector3::new(2.0, 0.0, 0.0), &points);
    assert_eq!(out.skipped_points, 4);
    assert_eq!(out.reference, clean.reference);
    assert!(out.reference.iter().all(|c| c.is_finite()));
}

#[test]
fn inner_intrusion_is_reported() {
    let mut a = assist();
    let out = step(&mut a, Vector3::new(1.0, 0.0, 0.0), Vector3::zeros(), &wall(0.5));
    assert!(out.inner_intrusion());
    let out = step(&mut a, Vector3::new(1.0, 0.0, 0.0), Vector3::zeros(), &wall(2.0));
    assert!(!out.inner_intrusion());
}

#[test]
fn approaching_moving_obstacle_pushes_a_hovering_vehicle_away() {
    let mut a = assist();
    let points: Vec<ObstaclePoint> = wall(2.0)
        .into_iter()
        .map(|p| ObstaclePoint { velocity_mps: Some(Vector3::new(-1.0, 0.0, 0.0)), object_id: Some(3), ..p })
        .collect();
    let out = step(&mut a, Vector3::zeros(), Vector3::zeros(), &points);
    assert_eq!(out.moving.len(), 1);
    assert!(out.reference.x < -0.05, "pushed back: {}", out.reference);
    assert!(out.shells.iter().any(|s| s.role == ShellRole::Moving(assist::ObjectKey::Id(3))));
    // The same obstacle moving away contributes nothing.
    let receding: Vec<ObstaclePoint> =
        points.iter().map(|p| ObstaclePoint { velocity_mps: Some(Vector3::new(1.0, 0.0, 0.0)), ..*p }).collect();
    let out = step(&mut a, Vector3::zeros(), Vector3::zeros(), &receding);
    assert!(out.moving.is_empty());
    assert_eq!(out.reference, Vector3::zeros());
}

#[test]
fn moving_obstacles_are_grouped_by_id_and_summed() {
    let mut a = assist();
    let make = |id, y| ObstaclePoint {
        offset_m: Vector3::new(2.0, y, 0.0),
        velocity_mps: Some(Vector3::new(-1.0, 0.0, 0.0)),
        object_id: Some(id),
    };
    let one = step(&mut a, Vector3::zeros(), Vector3::zeros(), &[make(1, 0.3)]);
    let two = step(&mut a, Vector3::zeros(), Vector3::zeros(), &[make(1, 0.3), make(2, -0.3)]);
    assert_eq!(two.moving.len(), 2);
    assert!((two.moving_avoidance() - two.moving.iter().map(|m| m.vector).sum::<Vector3<f64>>()).norm() < 1e-12);
    assert!(two.reference.x < one.reference.x, "two obstacles push harder than one");
}

#[test]
fn angle_mode_uses_the_command_magnitude() {
    let mut a = assist();
    let points = fixed(&[Vector3::new(0.5, 0.0, 0.0)]);
    let out = a.step(&AssistInput {
        command: Command::Angle(Vector3::new(0.4, 0.0, 0.0)),
        vehicle_velocity_mps: Vector3::zeros(),
        points: &points,
        scan: Default::default(),
        spread_m: 0.0,
        ranges: assist::VerticalRanges::default(),
    });
    // A point inside the inner shell cancels the tilt toward it exactly: A_ref = A_in - A_Sca.
    assert!((out.static_avoidance.x - 0.4).abs() < 1e-12);
    assert!(out.reference.norm() < 1e-12);
    // Moving at 1 m/s adds a motion SEPF whose magnitude is 1 m/s in angle units.
    let config = AssistConfig::default();
    let out = a.step(&AssistInput {
        command: Command::Angle(Vector3::new(0.1, 0.0, 0.0)),
        vehicle_velocity_mps: Vector3::new(1.0, 0.0, 0.0),
        points: &points,
        scan: Default::default(),
        spread_m: 0.0,
        ranges: assist::VerticalRanges::default(),
    });
    assert!((out.static_avoidance.x - config.angle_per_mps).abs() < 1e-12);
}

#[test]
fn angle_mode_under_the_guard_hands_braking_to_the_velocity_loop() {
    let config = AssistConfig { mode: AssistMode::SepfGuard, ..Default::default() };
    let per_mps = config.angle_per_mps;
    let mut a = Assist::new(config).unwrap();
    let angle = |a: &mut Assist, tilt: f64, speed: f64, points: &[ObstaclePoint]| {
        a.step(&AssistInput {
            command: Command::Angle(Vector3::new(tilt, 0.0, 0.0)),
            vehicle_velocity_mps: Vector3::new(speed, 0.0, 0.0),
            points,
            scan: Default::default(),
            spread_m: 0.0,
            ranges: assist::VerticalRanges::default(),
        })
    };
    // Open space, or a wall far ahead at a walking pace: the tilt flies as asked.
    assert_eq!(angle(&mut a, 0.3, 0.5, &[]).velocity_override, None);
    assert_eq!(angle(&mut a, 0.3, 0.5, &wall(6.0)).velocity_override, None);
    // Fast toward a near wall: the vehicle's own velocity breaks the bound, so it is handed a
    // velocity to track, slower than it flies, and A_ref is that velocity in angle units.
    let out = angle(&mut a, 0.3, 2.0, &wall(1.6));
    let v = out.velocity_override.expect("braking");
    assert!(v.x < 2.0, "{v}");
    assert!((out.reference - v * per_mps).norm() < 1e-12);
    assert!(out.brake_constraints > 0);
}

proptest! {
    #[test]
    fn fast_path_matches_the_literal_transcription(
        cmd in prop::array::uniform3(-2.0f64..2.0),
        vel in prop::array::uniform3(-2.0f64..2.0),
        pts in prop::collection::vec(prop::array::uniform3(-5.0f64..5.0), 1..200),
        rule in prop::sample::select(vec![Combine::MaxMin, Combine::Sum, Combine::Mean]),
        // (4, 4) takes the four-wide path; (3, 3) and (4, 2) the scalar one.
        exponents in prop::sample::select(vec![(4.0, 4.0), (3.0, 3.0), (4.0, 2.0)]),
    ) {
        let (front_exponent, back_exponent) = exponents;
        let config = AssistConfig { combine: rule, front_exponent, back_exponent, ..Default::default() };
        let (command, velocity) = (Vector3::from(cmd), Vector3::from(vel));
        let positions: Vec<Vector3<f64>> = pts.into_iter().map(Vector3::from).collect();
        let (naive, naive_active) = assist::naive::static_avoidance(&config, &command, &velocity, &positions);
        let mut a = Assist::new(config).unwrap();
        let out = step(&mut a, command, velocity, &fixed(&positions));
        prop_assert_eq!(out.active_points, naive_active);
        prop_assert!((out.static_avoidance - naive).norm() < 1e-9, "{} vs {}", out.static_avoidance, naive);
    }
}

/// A corner: a wall ahead at `ahead_m` and a wall on the right at `right_m`, both sampled
/// around the vehicle (the right wall also behind it).
fn corner(ahead_m: f64, right_m: f64) -> Vec<ObstaclePoint> {
    let mut points = Vec::new();
    for i in -30..=30 {
        for k in -6..=6 {
            let (s, z) = (i as f64 * 0.1, k as f64 * 0.1);
            points.push(ObstaclePoint::fixed(Vector3::new(ahead_m, s, z)));
            points.push(ObstaclePoint::fixed(Vector3::new(s, -right_m, z)));
        }
    }
    points
}

#[test]
fn the_guard_stops_what_max_min_lets_through_in_a_corner() {
    let (command, velocity) = (Vector3::new(1.88, -0.68, 0.0), Vector3::new(0.3, -0.2, 0.0));
    let points = corner(0.6, 0.9);
    let literal =
        Assist::new(AssistConfig { mode: AssistMode::Sepf, ..Default::default() }).unwrap().step(&AssistInput {
            command: Command::Velocity(command),
            vehicle_velocity_mps: velocity,
            points: &points,
            scan: Default::default(),
            spread_m: 0.0,
            ranges: assist::VerticalRanges::default(),
        });
    assert!(literal.inner_intrusion());
    assert!(literal.reference.x > 0.05, "as printed, the side wall cancels the push: {}", literal.reference);
    let guarded = assist().step(&AssistInput {
        command: Command::Velocity(command),
        vehicle_velocity_mps: velocity,
        points: &points,
        scan: Default::default(),
        spread_m: 0.0,
        ranges: assist::VerticalRanges::default(),
    });
    assert!(guarded.reference.x <= 1e-9, "no motion toward the wall ahead: {}", guarded.reference);
    assert!(guarded.reference.z.abs() < 1e-9, "and no spurious climb: {}", guarded.reference);
    assert!((guarded.guard_removed - (literal.reference - guarded.reference)).norm() < 1e-12);
}

#[test]
fn modes_the_braking_guard_caps_closing_speed_and_leaves_free_space_alone() {
    let config = AssistConfig::default();
    assert_eq!(config.mode, AssistMode::SepfGuard, "the guards are on by default");
    let limits = assist::brake::BrakeLimits {
        stop_distance_m: config.stop_distance_m(),
        max_decel_mps2: config.max_decel_mps2,
        delay_s: config.guard_delay_s,
        lag_s: config.velocity_lag_s,
        spread_m: 0.0,
        max_speed_mps: config.max_speed_mps,
    };
    let mut a = Assist::new(config).unwrap();
    let command = Vector3::new(2.0, 0.3, 0.0);
    let free = step(&mut a, command, Vector3::new(2.0, 0.3, 0.0), &[]);
    assert_eq!(free.reference, command, "nothing binds in free space");
    // At rest with only a motion-direction SEPF there is no SEPF at all: the guard alone acts.
    let mut bare = Assist::new(AssistConfig { directions: Directions::Motion, ..Default::default() }).unwrap();
    let out = step(&mut bare, command, Vector3::zeros(), &wall(1.0));
    let cap = assist::brake::max_closing_speed_mps(1.0 - limits.stop_distance_m, &limits);
    assert!(out.shells.is_empty() && out.brake_constraints > 0);
    assert!(out.reference.x <= cap + 1e-9 && out.reference.x > cap - 0.05, "{} vs {cap}", out.reference.x);
    assert!(out.reference.y > 0.1, "sliding along the wall is kept, not a blunt stop: {}", out.reference);
    for p in wall(1.0) {
        let d = p.offset_m.norm();
        let bound = assist::brake::max_closing_speed_mps(d - limits.stop_distance_m, &limits);
        assert!(out.reference.dot(&(p.offset_m / d)) <= bound + 1e-9, "every point's bound holds");
    }
    let with_sepf = step(&mut a, command, Vector3::new(0.2, 0.0, 0.0), &wall(1.0));
    assert!(with_sepf.reference.x <= cap + 1e-9);
    let literal = AssistConfig { mode: AssistMode::Sepf, ..Default::default() };
    let off = step(&mut Assist::new(literal).unwrap(), command, Vector3::new(0.2, 0.0, 0.0), &wall(1.0));
    assert_eq!(off.brake_constraints, 0, "mode sepf flies the method as printed");
    let none = AssistConfig { mode: AssistMode::None, ..Default::default() };
    let passthrough = step(&mut Assist::new(none).unwrap(), command, Vector3::new(0.2, 0.0, 0.0), &wall(1.0));
    assert_eq!(passthrough.reference, command, "mode none passes the stick through");
    assert!(!passthrough.shells.is_empty(), "but still shows the shells");
}

#[test]
fn mode_guard_is_the_guards_alone_from_the_stick() {
    // Close to a wall ahead (inside the inner shell of the default shape), the stick into it
    // and a little to the side, the vehicle creeping forward.
    let (command, velocity) = (Vector3::new(1.5, 0.3, 0.0), Vector3::new(0.2, 0.0, 0.0));
    let points = wall(0.7);
    let run = |mode| {
        let mut a = Assist::new(AssistConfig { mode, ..Default::default() }).unwrap();
        step(&mut a, command, velocity, &points)
    };
    let (guard, both, sepf) = (run(AssistMode::Guard), run(AssistMode::SepfGuard), run(AssistMode::Sepf));
    assert!(guard.inner_intrusion() && !guard.shells.is_empty(), "the shells still find the forbidden points");
    // The guards start from the stick itself: all they removed is the stick minus the answer.
    assert!((guard.guard_removed - (command - guard.reference)).norm() < 1e-12, "{}", guard.guard_removed);
    assert!(guard.static_avoidance.norm() > 0.1, "V_Sca is computed (for display) but not applied");
    let config = AssistConfig::default();
    let limits = assist::brake::BrakeLimits {
        stop_distance_m: config.stop_distance_m(),
        max_decel_mps2: config.max_decel_mps2,
        delay_s: config.guard_delay_s,
        lag_s: config.velocity_lag_s,
        spread_m: 0.0,
        max_speed_mps: config.max_speed_mps,
    };
    for p in &points {
        let d = p.offset_m.norm();
        let bound = assist::brake::max_closing_speed_mps(d - limits.stop_distance_m, &limits);
        assert!(guard.reference.dot(&(p.offset_m / d)) <= bound + 1e-9, "the braking bound holds");
    }
    assert!((guard.reference - both.reference).norm() > 1e-6, "the SEPF changes what the guards get");
    assert!(sepf.brake_constraints == 0 && guard.brake_constraints > 0);
}

#[test]
fn the_guard_alone_gives_way_to_a_point_closing_from_off_every_path() {
    // The braking guard reads which points move from the SEPF pass's lanes: a point 3 m to the
    // side of a vehicle at rest, closing at 3 m/s, lies on no path, so only its motion makes it
    // count. Mode `guard` starts from `V_in` (zero), so any motion is the guard's.
    let mut points = vec![ObstaclePoint::fixed(Vector3::new(4.0, 0.0, 0.0)); 5];
    points.push(ObstaclePoint {
        offset_m: Vector3::new(0.0, 3.0, 0.0),
        velocity_mps: Some(Vector3::new(0.0, -3.0, 0.0)),
        object_id: Some(1),
    });
    let mut assist = Assist::new(AssistConfig { mode: AssistMode::Guard, ..AssistConfig::default() }).unwrap();
    let out = assist.step(&AssistInput {
        command: Command::Velocity(Vector3::zeros()),
        vehicle_velocity_mps: Vector3::zeros(),
        points: &points,
        scan: assist::ScanView::default(),
        spread_m: 0.0,
        ranges: assist::VerticalRanges::default(),
    });
    assert!(out.reference.y < -0.5, "must give way to the closing point: {}", out.reference);
}

#[test]
fn the_resolution_cap_slows_the_stick_in_both_command_modes_and_only_when_set() {
    let free = Vector3::new(2.0, 0.0, -0.5);
    let mut plain = assist();
    let out = step(&mut plain, free, Vector3::zeros(), &[]);
    assert_eq!((out.reference, out.resolve_cap_mps), (free, None), "off by default");
    let config = AssistConfig { resolve_width_m: 0.1, sensor_spacing_deg: 2.0, ..Default::default() };
    let per_mps = config.angle_per_mps;
    let mut capped = Assist::new(config).unwrap();
    let out = step(&mut capped, free, Vector3::zeros(), &[]);
    let cap = out.resolve_cap_mps.expect("a cap for a 10 cm post");
    assert!((1.5..1.7).contains(&cap), "{cap}");
    assert!((out.reference.xy().norm() - cap).abs() < 1e-9, "{}", out.reference);
    assert_eq!(out.reference.z, -0.5, "the climb is left as asked");
    assert!((out.guard_removed.x - (2.0 - cap)).abs() < 1e-9, "the cut shows as the guard's");
    // A slower stick is untouched.
    let slow = Vector3::new(1.0, 0.5, 0.0);
    assert_eq!(step(&mut capped, slow, Vector3::zeros(), &[]).reference, slow);
    // In angle mode a full tilt asks for 2 m/s: the vehicle is handed the capped velocity.
    let out = capped.step(&AssistInput {
        command: Command::Angle(Vector3::new(2.0 * per_mps, 0.0, 0.0)),
        vehicle_velocity_mps: Vector3::new(1.0, 0.0, 0.0),
        points: &[],
        scan: Default::default(),
        spread_m: 0.0,
        ranges: assist::VerticalRanges::default(),
    });
    let v = out.velocity_override.expect("capped through the velocity loop");
    assert!((v.x - cap).abs() < 1e-9, "{v}");
    assert!((out.reference - v * per_mps).norm() < 1e-12);
}

#[test]
fn modes_that_guard_brake_first_when_the_stick_swerves_while_the_vehicle_overruns_a_wall() {
    // 1.5 m from a wall, closing at 2 m/s: faster than the wall's bound allows. The stick
    // reverses sideways: the guard holds that change back, so the velocity loop's acceleration
    // goes to braking (see `brake::VelocityLoop`), and says so.
    let vehicle = Vector3::new(2.0, -2.0, 0.0);
    let swerve = Vector3::new(2.0, 2.0, 0.0);
    for mode in [AssistMode::Guard, AssistMode::SepfGuard, AssistMode::Hocbf] {
        let mut a = assist::build_avoidance(AssistConfig { mode, ..Default::default() }).unwrap();
        let out = step(a.as_mut(), swerve, vehicle, &wall(1.5));
        assert!(out.braking_first, "{mode}: {}", out.reference);
        // Held back toward the vehicle's sideways velocity (-2), as far as the wall's other
        // points allow (moving toward -y closes on the wall's far side): far from the stick's 2.
        assert!(out.reference.y < 0.5, "{mode}: {}", out.reference);
        // Far from the wall the same swerve is the pilot's.
        let free = step(a.as_mut(), swerve, vehicle, &wall(30.0));
        assert!(!free.braking_first, "{mode}");
    }
    // `cbf` takes the command as the velocity flown: it never brakes first.
    let mut cbf = assist::build_avoidance(AssistConfig { mode: AssistMode::Cbf, ..Default::default() }).unwrap();
    assert!(!step(cbf.as_mut(), swerve, vehicle, &wall(1.5)).braking_first);
}
