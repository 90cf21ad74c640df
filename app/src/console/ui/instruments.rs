//! Flight instruments: altitude, ground speed, climb rate, heading and an attitude indicator
//! (the horizon tilts with roll and moves with pitch, as in a cockpit).

use egui::{pos2, vec2, Color32, Sense, Shape, Stroke, Ui};
use link::VehicleState;

/// Roll, pitch (nose down positive, our body convention) and yaw in degrees.
pub fn attitude_deg(state: &VehicleState) -> (f64, f64, f64) {
    let (roll, pitch, yaw) = state.attitude.euler_angles();
    (roll.to_degrees(), pitch.to_degrees(), yaw.to_degrees())
}

/// Heading in degrees clockwise from the world's x axis (seen from above), `[0, 360)`, as a
/// compass reads when x points north; yaw is counter-clockwise.
pub fn compass_deg(yaw_deg: f64) -> f64 {
    (-yaw_deg).rem_euclid(360.0)
}

/// The numbers and the attitude ball.
pub fn show(ui: &mut Ui, state: &VehicleState) {
    let (roll, pitch, yaw) = attitude_deg(state);
    let v = state.velocity_mps;
    egui::Grid::new("instruments").num_columns(2).show(ui, |ui| {
        ui.label("altitude");
        ui.monospace(format!("{:6.2} m", state.position_m.z));
        ui.end_row();
        ui.label("ground speed");
        ui.monospace(format!("{:6.2} m/s", v.xy().norm()));
        ui.end_row();
        ui.label("climb rate");
        ui.monospace(format!("{:+6.2} m/s", v.z));
        ui.end_row();
        ui.label("heading");
        ui.monospace(format!("{:6.1}°", compass_deg(yaw)));
        ui.end_row();
        ui.label("roll / pitch");
        ui.monospace(format!("{roll:+5.1}° {pitch:+5.1}°"));
        ui.end_row();
    });
    attitude_ball(ui, roll, pitch);
}

fn attitude_ball(ui: &mut Ui, roll_deg: f64, pitch_deg: f64) {
    let size = 110.0;
    let (rect, _) = ui.allocate_exact_size(vec2(size, size), Sense::hover());
    let painter = ui.painter_at(rect);
    let c = rect.center();
    let r = size / 2.0 - 2.0;
    painter.circle_filled(c, r, Color32::from_rgb(70, 130, 200));
    // The horizon: a chord through the ball, turned by roll and shifted by pitch, 2 px per
    // degree; nose down (positive pitch) raises it, showing more ground.
    let (s, co) = (roll_deg.to_radians() as f32).sin_cos();
    let shift = (pitch_deg as f32 * 2.0).clamp(-r, r);
    let normal = vec2(s, co);
    let along = vec2(co, -s);
    let centre = c - normal * shift;
    let mut ground = Vec::new();
    for i in 0..=32 {
        let a = std::f32::consts::PI * i as f32 / 32.0;
        let p = c + (along * a.cos() + normal * a.sin()) * r;
        if (p - centre).dot(normal) >= 0.0 {
            ground.push(p);
        }
    }
    let d = (r * r - shift * shift).max(0.0).sqrt();
    ground.insert(0, centre + along * d);
    ground.push(centre - along * d);
    if ground.len() > 2 {
        painter.add(Shape::convex_polygon(ground, Color32::from_rgb(140, 95, 50), Stroke::NONE));
    }
    painter.line_segment([centre - along * d, centre + along * d], Stroke::new(2.0, Color32::WHITE));
    let wing = Stroke::new(3.0, Color32::YELLOW);
    painter.line_segment([pos2(c.x - 30.0, c.y), pos2(c.x - 10.0, c.y)], wing);
    painter.line_segment([pos2(c.x + 10.0, c.y), pos2(c.x + 30.0, c.y)], wing);
    painter.circle_stroke(c, r, Stroke::new(2.0, Color32::DARK_GRAY));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compass_heading_from_yaw() {
        assert_eq!(compass_deg(0.0), 0.0);
        assert_eq!(compass_deg(90.0), 270.0, "turning left from north faces west");
        assert_eq!(compass_deg(-90.0), 90.0);
        assert_eq!(compass_deg(180.0), 180.0);
    }
}
