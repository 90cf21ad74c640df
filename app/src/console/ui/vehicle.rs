//! A flight controller's side of the console (MAVLink vehicles): the status bar's vehicle line
//! (autopilot, mode, armed, landed state, GPS, link loss), its notices (the vehicle's
//! STATUSTEXT and the link's refusals and timeouts), and a top-down proximity radar: the
//! vehicle's obstacle bins around it, nose up, coloured by distance, unknown ones hatched, with
//! the assist on top (`V_in`, `V_ref`, the SEPF's push and what the braking guard removed).

use egui::{pos2, vec2, Color32, Pos2, Sense, Shape, Stroke, Ui};
use link::mavlink::obstacle::{Reading, Sector};
use link::mavlink::report::{Severity, VehicleReport};
use nalgebra::{UnitQuaternion, Vector3};

use crate::console::protocol::Telemetry;

/// The radar's outer ring, metres.
pub const RADAR_RANGE_M: f64 = 5.0;

/// The status bar's vehicle line.
pub fn vehicle_line(r: &VehicleReport) -> String {
    let Some(autopilot) = r.autopilot else { return "waiting for an autopilot's heartbeat".into() };
    let system = r.system.map_or(String::new(), |(s, c)| format!(" {s}:{c}"));
    let armed = if r.armed { "ARMED" } else { "disarmed" };
    let gps = r.gps.map_or(String::new(), |g| format!(", GPS {} ({} sats)", g.fix(), g.satellites));
    format!(
        "{autopilot}{system}: {}, {armed}, {}{gps}, loss {:.1}% ({} refused)",
        r.mode, r.landed, r.loss_percent, r.counts.refused
    )
}

/// A bin's colour: red close, amber mid-range, green far, grey free.
pub fn sector_color(reading: Reading) -> Color32 {
    match reading {
        Reading::Obstacle(d) if d < 1.0 => Color32::from_rgb(230, 50, 40),
        Reading::Obstacle(d) if d < 2.5 => Color32::from_rgb(240, 170, 30),
        Reading::Obstacle(_) => Color32::from_rgb(90, 200, 90),
        Reading::Free(_) => Color32::from_gray(70),
        Reading::BlindZone => Color32::from_rgb(160, 60, 200),
        Reading::Unknown => Color32::from_gray(120),
    }
}

/// Where a body-frame point (x forward, y left) lies on a radar centred at `c` with `scale`
/// pixels per metre, nose up.
fn on_radar(c: Pos2, scale: f32, x_m: f64, y_m: f64) -> Pos2 {
    pos2(c.x - y_m as f32 * scale, c.y - x_m as f32 * scale)
}

/// The radar and the notices.
pub fn panel(ui: &mut Ui, t: &Telemetry, r: &VehicleReport) {
    radar(ui, t, r);
    ui.label(format!("unknown bins: {}", r.unknown_sectors));
    if let Some(text) = &r.if_setpoints_stop {
        ui.label(egui::RichText::new(text).small());
    }
    for n in r.notices.iter().rev().take(6) {
        let color = match n.severity {
            Severity::Error => Color32::from_rgb(230, 80, 60),
            Severity::Warning => Color32::from_rgb(240, 170, 30),
            Severity::Info => ui.visuals().text_color(),
        };
        ui.label(egui::RichText::new(format!("{:6.1} s {:?}: {}", n.time_s, n.source, n.text)).color(color).small());
    }
}

fn radar(ui: &mut Ui, t: &Telemetry, r: &VehicleReport) {
    let size = 220.0;
    let (rect, _) = ui.allocate_exact_size(vec2(size, size), Sense::hover());
    let painter = ui.painter_at(rect);
    let c = rect.center();
    let scale = (size * 0.5 - 6.0) / RADAR_RANGE_M as f32;
    painter.rect_filled(rect, 4.0, Color32::from_gray(20));
    for ring in [1.0, 2.5, RADAR_RANGE_M] {
        painter.circle_stroke(c, ring as f32 * scale, Stroke::new(1.0, Color32::from_gray(60)));
    }
    for s in &r.sectors {
        draw_sector(&painter, c, scale, s);
    }
    // The vehicle and the assist, body frame (world vectors turned by the heading).
    let body_from_world = UnitQuaternion::from_euler_angles(0.0, 0.0, -t.state.yaw_rad());
    let arrow = |v: Vector3<f64>, color: Color32, per_mps: f32| {
        let b = body_from_world * v;
        if b.xy().norm() > 1e-3 {
            let tip = on_radar(c, per_mps, b.x, b.y);
            painter.arrow(c, tip - c, Stroke::new(2.0, color));
        }
    };
    let per_mps = scale * 1.5;
    arrow(t.command_mps, Color32::from_rgb(90, 160, 255), per_mps);
    arrow(t.reference_mps, Color32::from_rgb(90, 230, 120), per_mps);
    arrow(t.output.static_avoidance, Color32::from_rgb(240, 120, 40), per_mps);
    arrow(-t.output.guard_removed, Color32::from_rgb(230, 60, 200), per_mps);
    painter.circle_filled(c, 4.0, Color32::WHITE);
    painter.line_segment([c, pos2(c.x, c.y - 10.0)], Stroke::new(2.0, Color32::WHITE));
    ui.label(format!(
        "radar {RADAR_RANGE_M:.0} m, nose up: V_in blue, V_ref green, SEPF push orange, guard's cut magenta; \
         {} active points, {} brake constraints",
        t.output.active_points, t.output.brake_constraints
    ));
}

fn draw_sector(painter: &egui::Painter, c: Pos2, scale: f32, s: &Sector) {
    let reach = match s.reading {
        Reading::Obstacle(d) => d.min(RADAR_RANGE_M),
        Reading::Free(_) | Reading::Unknown => RADAR_RANGE_M,
        Reading::BlindZone => 0.3,
    };
    let (a0, a1) = (s.bearing_rad - s.width_rad * 0.5, s.bearing_rad + s.width_rad * 0.5);
    let edge = |a: f64, d: f64| on_radar(c, scale, d * a.cos(), d * a.sin());
    let color = sector_color(s.reading);
    match s.reading {
        Reading::Unknown => {
            // Hatched: strokes across the wedge instead of a fill.
            for k in 1..=5 {
                let d = reach * f64::from(k) / 5.0;
                painter.line_segment([edge(a0, d), edge(a1, d * 0.8)], Stroke::new(1.0, color));
            }
        }
        _ => {
            let fill = if matches!(s.reading, Reading::Free(_)) { color.gamma_multiply(0.4) } else { color };
            painter.add(Shape::convex_polygon(vec![c, edge(a0, reach), edge(a1, reach)], fill, Stroke::NONE));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::mavlink::report::{Gps, LandedState};
    use link::mavlink::setpoint::Autopilot;

    #[test]
    fn the_vehicle_line_names_autopilot_mode_arming_gps_and_loss() {
        assert_eq!(vehicle_line(&VehicleReport::default()), "waiting for an autopilot's heartbeat");
        let mut r = VehicleReport {
            autopilot: Some(Autopilot::Px4),
            system: Some((1, 1)),
            mode: "OFFBOARD".into(),
            armed: true,
            landed: LandedState::InAir,
            gps: Some(Gps { fix_type: 3, satellites: 12 }),
            loss_percent: 2.04,
            ..Default::default()
        };
        r.counts.refused = 3;
        assert_eq!(vehicle_line(&r), "px4 1:1: OFFBOARD, ARMED, in-air, GPS 3D fix (12 sats), loss 2.0% (3 refused)");
    }

    #[test]
    fn bins_colour_by_distance_and_the_radar_is_nose_up() {
        assert_eq!(sector_color(Reading::Obstacle(0.5)), Color32::from_rgb(230, 50, 40));
        assert_eq!(sector_color(Reading::Obstacle(2.0)), Color32::from_rgb(240, 170, 30));
        assert_ne!(sector_color(Reading::Unknown), sector_color(Reading::Free(10.0)));
        let c = pos2(100.0, 100.0);
        assert_eq!(on_radar(c, 10.0, 1.0, 0.0), pos2(100.0, 90.0), "ahead is up");
        assert_eq!(on_radar(c, 10.0, 0.0, 1.0), pos2(90.0, 100.0), "left is left");
    }
}
