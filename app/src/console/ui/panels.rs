//! The console's panels: the status bar, the assist panel (every SEPF parameter live, with the
//! nearest obstacle, time to contact and point counts), the plots, the view panel and the input
//! settings (raw beside processed sticks).

use assist::{AssistConfig, AssistMode, Combine, Directions, VerticalRanges};
use egui::{Color32, RichText, Ui};

use super::history::History;
use super::plot::{self, Series};
use super::viewport::{ColorMode, ViewSettings};
use crate::console::input::gate::GateState;
use crate::console::input::PilotFrame;
use crate::console::protocol::Telemetry;
use crate::flight::map::MapSnapshot;
use crate::flight::{CommandMode, CommandSource, Phase};
use crate::view::CameraChoice;

/// The window's own part of the status bar: its frame rate and renderer, the map's size and
/// the video's state.
pub struct WindowLine<'a> {
    /// Frames per second, smoothed.
    pub fps: f64,
    /// What draws the window.
    pub renderer: &'a str,
    /// The pilot's map.
    pub map: &'a MapSnapshot,
    /// The video's line, and whether it is live.
    pub video: Option<(String, bool)>,
}

/// The status bar's line.
pub fn status_bar(ui: &mut Ui, t: &Telemetry, pilot: &PilotFrame, scale: f64, window: &WindowLine<'_>) {
    let WindowLine { fps, renderer, map, video } = window;
    let (fps, map) = (*fps, *map);
    ui.horizontal_wrapped(|ui| {
        if let Some((line, live)) = video {
            let (line, live) = (line.as_str(), *live);
            let text = RichText::new(line);
            ui.label(if live { text } else { text.color(Color32::from_rgb(240, 170, 30)) });
            ui.separator();
        }
        let (link_state, battery) = super::link_line(&t.link_status);
        let link = RichText::new(format!("link: {} ({link_state})", t.link)).strong();
        let trouble = t.link_status.failsafe != link::Failsafe::None && t.phase != Phase::Landed;
        ui.label(if trouble { link.color(Color32::RED) } else { link });
        ui.separator();
        if let Some(report) = &t.vehicle {
            ui.label(super::vehicle::vehicle_line(report));
            ui.separator();
        }
        let phase = RichText::new(t.phase.to_string()).strong();
        ui.label(if t.phase == Phase::Emergency { phase.color(Color32::RED) } else { phase });
        ui.separator();
        let battery = RichText::new(battery);
        ui.label(if t.link_status.battery_low { battery.color(Color32::from_rgb(240, 170, 30)) } else { battery });
        ui.separator();
        ui.label(match t.mode {
            CommandMode::Angle => "command: angle (A_in)",
            CommandMode::Velocity => "command: velocity (V_in)",
        });
        ui.separator();
        let input = if t.source == CommandSource::Script {
            "script".to_owned()
        } else if t.source == CommandSource::Teleop {
            let client = t.teleop_client.map_or_else(String::new, |c| format!(" {c}"));
            format!("foxglove teleop, client{client} (live)")
        } else {
            let state = match t.gate {
                GateState::Open => "live",
                GateState::Closed(_) => "held",
            };
            let standby = t.teleop_client.map_or_else(String::new, |c| format!("; foxglove client {c} standing by"));
            format!("{} ({state}, speed x{scale:.2}){standby}", pilot.sample.device)
        };
        ui.label(format!("input: {input}"));
        ui.separator();
        let assist = match (t.assist_enabled, t.intervention > 0.01) {
            (false, _) => RichText::new("assist OFF").color(Color32::from_rgb(230, 150, 40)),
            (true, true) => RichText::new(format!("assist on, intervening {:.0}%", t.intervention * 100.0))
                .color(Color32::from_rgb(90, 200, 90)),
            (true, false) => RichText::new("assist on"),
        };
        ui.label(assist);
        ui.separator();
        ui.label(format!("{fps:.0} fps ({renderer})"));
        ui.separator();
        if let Some(live) = &t.live {
            let clients = match live.clients {
                1 => "1 client".to_owned(),
                n => format!("{n} clients"),
            };
            let text = format!("foxglove: {} ({clients}, {} dropped)", live.url, live.dropped);
            ui.label(if live.dropped > 0 {
                RichText::new(text).color(Color32::from_rgb(240, 170, 30))
            } else {
                text.into()
            });
            ui.separator();
        }
        let mb = |bytes: usize| bytes as f64 / f64::from(1u32 << 20);
        if map.full {
            ui.label(
                RichText::new(format!(
                    "map FULL at {:.0} MB: not mapping ({} scans); View > clear to restart",
                    mb(map.budget_bytes),
                    map.refused_scans
                ))
                .color(Color32::from_rgb(240, 170, 30)),
            );
        } else {
            ui.label(format!("map {:.1} of {:.0} MB", mb(map.memory_bytes), mb(map.budget_bytes)));
        }
        ui.separator();
        match &t.replay {
            Some(r) => ui.label(format!("replay {}x{}", r.speed, if r.playing { "" } else { ", paused" })),
            None => ui.label(format!("loop p50 {:.2} ms, p99 {:.2} ms", t.period.p50_ms, t.period.p99_ms)),
        };
        if let Some(notice) = &t.notice {
            ui.separator();
            ui.colored_label(Color32::from_rgb(240, 170, 30), notice);
        }
    });
}

fn slider(ui: &mut Ui, label: &str, value: &mut f64, range: std::ops::RangeInclusive<f64>, unit: &str) -> bool {
    ui.add(egui::Slider::new(value, range).text(label).suffix(unit)).changed()
}

/// The assist panel; returns the edited configuration when something changed.
pub fn assist_panel(ui: &mut Ui, t: &Telemetry, config: &mut AssistConfig, enabled: &mut bool) -> Option<AssistConfig> {
    let mut changed = false;
    ui.checkbox(enabled, "assist on (Y / G)");
    egui::ComboBox::from_label("mode").selected_text(config.mode.name()).show_ui(ui, |ui| {
        for m in AssistMode::ALL {
            changed |= ui.selectable_value(&mut config.mode, m, m.name()).changed();
        }
    });
    changed |= slider(ui, "safety distance d_s", &mut config.safety_distance_m, 0.05..=1.5, " m");
    changed |= slider(ui, "deceleration a_max", &mut config.max_decel_mps2, 0.2..=5.0, " m/s²");
    changed |= slider(ui, "outer width b_fo", &mut config.outer_width_m, 0.7..=4.0, " m");
    changed |= slider(ui, "outer height c_fo", &mut config.outer_height_m, 0.7..=4.0, " m");
    let mut inner_w = config.inner_width();
    if slider(ui, "inner width b_fi", &mut inner_w, 0.36..=3.9, " m") {
        config.inner_width_m = Some(inner_w);
        changed = true;
    }
    let mut inner_h = config.inner_height();
    if slider(ui, "inner height c_fi", &mut inner_h, 0.36..=3.9, " m") {
        config.inner_height_m = Some(inner_h);
        changed = true;
    }
    changed |= slider(ui, "front exponent n_f", &mut config.front_exponent, 2.0..=8.0, "");
    changed |= slider(ui, "back exponent n_b", &mut config.back_exponent, 2.0..=8.0, "");
    changed |= slider(ui, "inner margin", &mut config.inner_margin_m, 0.01..=1.0, " m");
    changed |= slider(ui, "moving mu", &mut config.moving_mu, 0.1..=5.0, "");
    changed |= slider(ui, "moving threshold", &mut config.moving_threshold_mps, 0.0..=0.5, " m/s");
    changed |= slider(ui, "command threshold", &mut config.command_threshold, 0.0..=0.5, "");
    changed |= slider(ui, "motion threshold", &mut config.motion_threshold_mps, 0.0..=0.5, " m/s");
    changed |= slider(ui, "guard reaction time", &mut config.guard_delay_s, 0.0..=1.0, " s");
    changed |= slider(ui, "velocity loop lag", &mut config.velocity_lag_s, 0.01..=1.0, " s");
    changed |= slider(ui, "thinnest post to see in time (0: off)", &mut config.resolve_width_m, 0.0..=0.3, " m");
    changed |= slider(ui, "sensor ray spacing", &mut config.sensor_spacing_deg, 0.1..=10.0, "°");
    // The limit out of the field of view: off is any speed above the top speed (the default 100).
    let mut unseen_kept = config.unseen_speed_mps < config.max_speed_mps;
    if ui.checkbox(&mut unseen_kept, "slow out of the sensor's field of view (narrower than 180°)").changed() {
        config.unseen_speed_mps = if unseen_kept { 0.0 } else { AssistConfig::default().unseen_speed_mps };
        changed = true;
    }
    if unseen_kept {
        let top = config.max_speed_mps;
        changed |= slider(ui, "speed out of the field of view", &mut config.unseen_speed_mps, 0.0..=top, " m/s");
    }
    egui::ComboBox::from_label("combination").selected_text(config.combine.name()).show_ui(ui, |ui| {
        for c in Combine::ALL {
            changed |= ui.selectable_value(&mut config.combine, c, c.name()).changed();
        }
    });
    egui::ComboBox::from_label("directions").selected_text(config.directions.name()).show_ui(ui, |ui| {
        for d in Directions::ALL {
            changed |= ui.selectable_value(&mut config.directions, d, d.name()).changed();
        }
    });
    changed |= ui.checkbox(&mut config.hazard_memory, "remember what the sensor saw (hazard memory)").changed();
    changed |= ui.checkbox(&mut config.ground_floor, "keep off the ground the rangefinder reads (floor)").changed();
    changed |=
        ui.checkbox(&mut config.overhead_ceiling, "keep off the roof an upward rangefinder reads (ceiling)").changed();
    if let Some(e) = &t.config_error {
        ui.colored_label(Color32::RED, e);
    }
    ui.separator();
    match t.nearest {
        Some(n) => {
            ui.label(format!("nearest obstacle: {:.2} m", n.distance_m));
            ui.label(match n.time_to_contact_s {
                Some(ttc) => format!("time to contact: {ttc:.1} s"),
                None => "time to contact: not closing".to_owned(),
            });
        }
        None => {
            ui.label("nearest obstacle: nothing sensed");
        }
    }
    if t.output.braking_first {
        ui.label("braking first: the stick's change across the obstacle held back");
    }
    if let Some(cap) = t.output.resolve_cap_mps {
        ui.label(format!("speed capped for the sensor's spacing: {cap:.2} m/s"));
    }
    ui.label(rangefinder_line(&t.ranges));
    ui.label(format!(
        "points: {} active, {} inside, {} skipped; guard constraints {}",
        t.output.active_points, t.output.inner_points, t.output.skipped_points, t.output.brake_constraints
    ));
    ui.label(format!("assist step {:.0} µs", t.step_us));
    changed.then(|| config.clone())
}

/// `V_in`, `V_ref` and `v_r` per axis over the plot window, and in a replay with changed
/// settings the what-if `V_ref` beside the logged one.
pub fn plots(ui: &mut Ui, history: &History, now_s: f64) {
    let what_if = history.samples.iter().any(|s| s.what_if_mps.is_some());
    let axis = |i: usize, name: &str, ui: &mut Ui| {
        let mut series: Vec<Series> = [
            ("V_in", Color32::from_rgb(230, 60, 60), 0),
            ("V_ref", Color32::from_rgb(60, 200, 80), 1),
            ("v_r", Color32::from_rgb(80, 130, 255), 2),
        ]
        .into_iter()
        .map(|(name, color, which)| Series {
            name,
            color,
            points: history
                .samples
                .iter()
                .map(|s| {
                    let v = [s.command_mps, s.reference_mps, s.velocity_mps][which];
                    [s.time_s, v[i]]
                })
                .collect(),
        })
        .collect();
        if what_if {
            series.push(Series {
                name: "what-if V_ref",
                color: Color32::from_rgb(240, 200, 40),
                points: history.samples.iter().filter_map(|s| s.what_if_mps.map(|v| [s.time_s, v[i]])).collect(),
            });
        }
        plot::show(ui, name, &series, now_s, super::history::PLOT_WINDOW_S, 70.0);
    };
    axis(0, "x (m/s)", ui);
    axis(1, "y (m/s)", ui);
    axis(2, "z (m/s)", ui);
}

/// The view panel; returns true when "clear map" was pressed.
pub fn view_panel(ui: &mut Ui, v: &mut ViewSettings) -> bool {
    ui.add(egui::Slider::new(&mut v.point_size_px, 1.0..=10.0).text("point size").suffix(" px"));
    egui::ComboBox::from_label("colour").selected_text(v.color_mode.name()).show_ui(ui, |ui| {
        for c in ColorMode::ALL {
            ui.selectable_value(&mut v.color_mode, c, c.name());
        }
    });
    ui.add(egui::Slider::new(&mut v.decay_s, 0.1..=10.0).text("decay").suffix(" s"));
    ui.checkbox(&mut v.show_map, "map");
    ui.checkbox(&mut v.show_shells, "shells");
    ui.checkbox(&mut v.show_arrows, "arrows (V_in red, v_r blue, V_ref green)");
    ui.checkbox(&mut v.show_ranges, "rangefinders (amber: the floor and ceiling they read)");
    ui.checkbox(&mut v.show_path, "path");
    ui.checkbox(&mut v.show_obstacles, "obstacles");
    egui::ComboBox::from_label("camera").selected_text(v.camera.name()).show_ui(ui, |ui| {
        for c in CameraChoice::ALL {
            ui.selectable_value(&mut v.camera, c, c.name());
        }
    });
    ui.label("orbit: drag to turn, right- or shift-drag to pan, scroll to zoom");
    ui.button("clear map").clicked()
}

/// Deadzone and expo, with raw and processed stick values side by side.
pub fn input_panel(ui: &mut Ui, pilot: &mut crate::console::input::Pilot, frame: &PilotFrame) {
    let s = &mut pilot.shaping;
    ui.add(egui::Slider::new(&mut s.fly.deadzone, 0.0..=0.5).text("fly stick deadzone"));
    ui.add(egui::Slider::new(&mut s.fly.expo, 0.0..=1.0).text("fly stick expo"));
    ui.add(egui::Slider::new(&mut s.climb_yaw.deadzone, 0.0..=0.5).text("climb/yaw deadzone"));
    ui.add(egui::Slider::new(&mut s.climb_yaw.expo, 0.0..=1.0).text("climb/yaw expo"));
    let raw = frame.sample.sticks;
    let shaped = frame.shaped;
    egui::Grid::new("sticks").num_columns(3).striped(true).show(ui, |ui| {
        ui.label("");
        ui.label("raw");
        ui.label("processed");
        ui.end_row();
        for (name, r, p) in [
            ("forward (right y)", raw.right_y, shaped.forward),
            ("left (-right x)", -raw.right_x, shaped.left),
            ("climb (left y)", raw.left_y, shaped.climb),
            ("yaw (-left x)", -raw.left_x, shaped.yaw),
        ] {
            ui.label(name);
            ui.monospace(format!("{r:+.3}"));
            ui.monospace(format!("{p:+.3}"));
            ui.end_row();
        }
    });
    ui.label(format!("speed scale x{:.2} (LB/RB, -/=)", pilot.scale()));
    ui.collapsing("controls", |ui| {
        ui.label("Xbox (mode 2): right stick fly, left stick climb/yaw, hold A take off, hold B land,");
        ui.label("Y assist on/off, hold Start emergency stop, LB/RB speed scale.");
        ui.label("Keyboard: W/S A/D or arrows fly, Space/Shift climb, Q/E yaw, hold T take off,");
        ui.label("hold L land, G assist, hold X emergency stop, -/= speed scale.");
    });
}

/// The assist panel's line for the vertical rangefinders: each reading, or that there is none
/// (an upward one shows only once it has read something, as most vehicles carry none).
fn rangefinder_line(ranges: &VerticalRanges) -> String {
    let below = match ranges.ground_m {
        Some(h) => format!("rangefinder: {h:.2} m below"),
        None => "rangefinder: no reading".to_owned(),
    };
    match ranges.ceiling_m {
        Some(h) => format!("{below}, {h:.2} m above"),
        None => below,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rangefinder_line_shows_each_reading() {
        let line = |ground_m, ceiling_m| rangefinder_line(&VerticalRanges { ground_m, ceiling_m });
        assert_eq!(line(Some(1.234), None), "rangefinder: 1.23 m below");
        assert_eq!(line(None, None), "rangefinder: no reading");
        assert_eq!(line(Some(1.5), Some(0.75)), "rangefinder: 1.50 m below, 0.75 m above");
        assert_eq!(line(None, Some(2.0)), "rangefinder: no reading, 2.00 m above");
    }
}
