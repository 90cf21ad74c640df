//! The replay's timeline: play/pause, speed (0.25x to 8x), the time, and a bar over the whole
//! log with a marker wherever the assist began to intervene (green) or a failsafe fired (red);
//! click or drag on the bar to seek.

use egui::{Color32, Rect, Sense, Stroke, Ui};

use crate::console::protocol::{ReplayCommand, ReplayState, ToControl};
use crate::console::replay::SPEEDS;
use crate::log::info::MarkerKind;

/// Where on a bar from `left` of `width` pixels the time `t_s` of `[start_s, end_s]` falls.
pub fn x_of(t_s: f64, start_s: f64, end_s: f64, left: f32, width: f32) -> f32 {
    let span = (end_s - start_s).max(1e-9);
    left + (((t_s - start_s) / span).clamp(0.0, 1.0) as f32) * width
}

/// The time at pixel `x` of that bar.
pub fn t_of(x: f32, start_s: f64, end_s: f64, left: f32, width: f32) -> f64 {
    let f = f64::from(((x - left) / width.max(1.0)).clamp(0.0, 1.0));
    start_s + f * (end_s - start_s)
}

/// Draws the timeline; returns the pilot's replay commands.
pub fn show(ui: &mut Ui, r: &ReplayState) -> Vec<ToControl> {
    let mut out = Vec::new();
    ui.horizontal(|ui| {
        if ui.button(if r.playing { "pause" } else { "play" }).clicked() {
            out.push(ToControl::Replay(ReplayCommand::Play(!r.playing)));
        }
        egui::ComboBox::from_id_salt("replay-speed").selected_text(format!("{}x", r.speed)).show_ui(ui, |ui| {
            for s in SPEEDS {
                if ui.selectable_label(r.speed == s, format!("{s}x")).clicked() {
                    out.push(ToControl::Replay(ReplayCommand::Speed(s)));
                }
            }
        });
        ui.label(format!("{:.2} s / {:.2} s", r.time_s - r.start_s, r.end_s - r.start_s));
        if r.what_if_mps.is_some() {
            ui.label(
                egui::RichText::new("what-if: yellow = V_ref with the edited settings")
                    .color(Color32::from_rgb(240, 200, 40)),
            );
        }
        if let Some(lost) = &r.lost {
            ui.label(egui::RichText::new(format!("log cut short: {lost}")).color(Color32::from_rgb(240, 120, 40)));
        }
    });
    let width = ui.available_width();
    let (rect, response) = ui.allocate_exact_size(egui::vec2(width, 22.0), Sense::click_and_drag());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 3.0, Color32::from_gray(40));
    let x = |t: f64| x_of(t, r.start_s, r.end_s, rect.left(), rect.width());
    for m in r.markers.iter() {
        let color = match m.kind {
            MarkerKind::Intervention => Color32::from_rgb(80, 200, 90),
            MarkerKind::Failsafe => Color32::from_rgb(230, 50, 50),
        };
        let at = x(m.time_s);
        painter.line_segment([egui::pos2(at, rect.top()), egui::pos2(at, rect.bottom())], Stroke::new(1.5, color));
    }
    let now = x(r.time_s);
    painter.rect_filled(
        Rect::from_min_max(egui::pos2(rect.left(), rect.center().y - 2.0), egui::pos2(now, rect.center().y + 2.0)),
        1.0,
        Color32::from_gray(160),
    );
    painter.circle_filled(egui::pos2(now, rect.center().y), 6.0, Color32::WHITE);
    if let Some(p) = response.interact_pointer_pos().filter(|_| response.clicked() || response.dragged()) {
        out.push(ToControl::Replay(ReplayCommand::Seek(t_of(p.x, r.start_s, r.end_s, rect.left(), rect.width()))));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bar_maps_time_to_pixels_and_back() {
        assert_eq!(x_of(15.0, 10.0, 20.0, 100.0, 400.0), 300.0);
        assert_eq!(x_of(99.0, 10.0, 20.0, 100.0, 400.0), 500.0, "clamped to the end");
        assert!((t_of(300.0, 10.0, 20.0, 100.0, 400.0) - 15.0).abs() < 1e-9);
        assert_eq!(t_of(0.0, 10.0, 20.0, 100.0, 400.0), 10.0);
    }
}
