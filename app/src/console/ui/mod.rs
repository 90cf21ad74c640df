//! The console's window contents: a status bar on top, a banner when the stick is not
//! flying, the flight controls and panels on the right, plots along the bottom and the 3-D view
//! in the middle. [`ConsoleUi`] holds what the UI remembers; it draws one egui frame at a time
//! and says what the 3-D view should show and what to send to the control loop.

pub mod history;
pub mod instruments;
pub mod panels;
pub mod plot;
pub mod timeline;
pub mod vehicle;
pub mod video;
pub mod viewport;

use assist::AssistConfig;
use egui::{Color32, RichText, Ui};

use crate::console::input::gate::GateState;
use crate::console::input::{Pilot, PilotFrame};
use crate::console::protocol::{Telemetry, ToControl};
use crate::flight::map::MapWorker;
use crate::flight::{CommandSource, Phase, Request};
use history::{History, PlotSample};
use link::{Failsafe, LinkState, LinkStatus, PoseSource};
use viewport::{Orbit, ViewSettings};

/// Everything the UI keeps between frames.
pub struct ConsoleUi {
    /// Latest telemetry.
    pub telemetry: Option<Telemetry>,
    /// Plots, path, recent scans.
    pub history: History,
    /// The occupancy map's thread.
    pub map: MapWorker,
    /// View settings.
    pub view: ViewSettings,
    /// Orbit camera.
    pub orbit: Orbit,
    /// The assist settings being edited.
    pub config: AssistConfig,
    /// Assist on.
    pub assist_enabled: bool,
    /// The on-screen take-off and landing buttons are held.
    pub screen_holds: [bool; 2],
    /// Frames per second, smoothed.
    pub fps: f64,
    /// What draws the window: the graphics adapter's name, or "software" and its name.
    pub renderer: String,
    /// The vehicle camera's panel, when the flight has video.
    pub video: Option<video::VideoPanel>,
}

impl ConsoleUi {
    /// A UI for an assist configured as `config`, with its map thread.
    pub fn new(config: AssistConfig) -> std::io::Result<Self> {
        Ok(Self {
            telemetry: None,
            history: History::default(),
            map: MapWorker::start("map")?,
            view: ViewSettings::default(),
            orbit: Orbit::default(),
            config,
            assist_enabled: true,
            screen_holds: [false; 2],
            fps: 0.0,
            renderer: String::new(),
            video: None,
        })
    }

    /// Takes one telemetry message into the history; whether it shows something new.
    pub fn absorb(&mut self, t: Telemetry) -> bool {
        let changed = super::redraw::visible_change(self.telemetry.as_ref(), &t);
        let s = &t.state;
        self.history.push(PlotSample {
            time_s: s.time_s,
            command_mps: t.command_mps,
            reference_mps: t.reference_mps,
            velocity_mps: s.velocity_mps,
            what_if_mps: t.replay.as_ref().and_then(|r| r.what_if_mps),
        });
        self.history.visit(s.position_m);
        if let Some(scan) = &t.scan {
            self.map.scan(scan.clone());
            self.history.scan(s.time_s, scan.clone(), self.view.decay_s);
        } else {
            self.history.forget(s.time_s, self.view.decay_s);
        }
        self.telemetry = Some(t);
        changed
    }

    /// Forgets the map.
    pub fn clear_map(&mut self) {
        self.map.clear();
    }

    /// The side and bottom panels and the banner; returns the messages for the control loop.
    /// The caller draws the 3-D view in what is left.
    pub fn panels(&mut self, ui: &mut Ui, pilot: &mut Pilot, frame: &PilotFrame, now_s: f64) -> Vec<ToControl> {
        let mut out = Vec::new();
        let Some(t) = self.telemetry.clone() else {
            ui.label("waiting for the control loop...");
            return out;
        };
        egui::Panel::top("status").show(ui, |ui| {
            let window = panels::WindowLine {
                fps: self.fps,
                renderer: &self.renderer,
                map: &self.map.latest,
                video: self.video.as_ref().map(video::VideoPanel::status),
            };
            panels::status_bar(ui, &t, frame, pilot.scale(), &window)
        });
        egui::Panel::right("side").default_size(330.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                if t.replay.is_some() {
                    ui.label(RichText::new(format!("REPLAY: {}", t.link)).strong());
                } else {
                    self.flight_controls(ui, &t, pilot, now_s, &mut out);
                }
                ui.separator();
                instruments::show(ui, &t.state);
                if let Some(report) = &t.vehicle {
                    egui::CollapsingHeader::new("Vehicle").default_open(true).show(ui, |ui| {
                        vehicle::panel(ui, &t, report);
                    });
                }
                egui::CollapsingHeader::new("Assist").default_open(true).show(ui, |ui| {
                    let was = self.assist_enabled;
                    if let Some(config) = panels::assist_panel(ui, &t, &mut self.config, &mut self.assist_enabled) {
                        out.push(ToControl::Config(Box::new(config)));
                    }
                    if was != self.assist_enabled {
                        out.push(ToControl::AssistEnabled(self.assist_enabled));
                    }
                });
                if let Some(video) = &mut self.video {
                    egui::CollapsingHeader::new("Video").default_open(true).show(ui, |ui| {
                        ui.checkbox(&mut video.overlay, "assist over the picture (shells, arrows, nearest returns)");
                        ui.checkbox(&mut video.main, "picture in the main view (3-D view in the window)");
                    });
                }
                egui::CollapsingHeader::new("View").show(ui, |ui| {
                    if panels::view_panel(ui, &mut self.view) {
                        self.clear_map();
                    }
                    let m = &self.map.latest;
                    ui.label(format!(
                        "map: {} voxel cubes at {} m from {} scans, {:.1} of {:.0} MB{}; {} scans dropped (busy), \
                         {} points rejected",
                        m.cubes.len(),
                        self.map.resolution_m,
                        m.scans,
                        m.memory_bytes as f64 / f64::from(1u32 << 20),
                        m.budget_bytes as f64 / f64::from(1u32 << 20),
                        if m.full { format!(", FULL: {} scans not mapped", m.refused_scans) } else { String::new() },
                        self.map.dropped,
                        m.rejected_points
                    ));
                    ui.label(format!(
                        "cloud: {} points in {} scans (at most {} points)",
                        self.history.cloud_points(),
                        self.history.scans.len(),
                        history::MAX_CLOUD_POINTS
                    ));
                });
                egui::CollapsingHeader::new("Input").show(ui, |ui| panels::input_panel(ui, pilot, frame));
            });
        });
        if let Some(r) = &t.replay {
            egui::Panel::bottom("timeline").show(ui, |ui| out.extend(timeline::show(ui, r)));
        }
        egui::Panel::bottom("plots").default_size(240.0).show(ui, |ui| {
            panels::plots(ui, &self.history, t.state.time_s);
        });
        if let Some((banner, color)) = banner(&t) {
            egui::Panel::top("banner").show(ui, |ui| {
                ui.label(RichText::new(banner).strong().size(18.0).color(color));
            });
        }
        out
    }

    fn flight_controls(&mut self, ui: &mut Ui, t: &Telemetry, pilot: &Pilot, now_s: f64, out: &mut Vec<ToControl>) {
        let [takeoff, land, emergency] = pilot.hold_progress(now_s);
        ui.horizontal(|ui| {
            let hold = |ui: &mut Ui, label: &str, progress: f32| {
                let text = if progress > 0.0 { format!("{label} {:.0}%", progress * 100.0) } else { label.to_owned() };
                ui.add(egui::Button::new(text).min_size(egui::vec2(120.0, 28.0))).is_pointer_button_down_on()
            };
            self.screen_holds[0] = hold(ui, "Hold: take off", takeoff);
            self.screen_holds[1] = hold(ui, "Hold: land", land);
        });
        let stop = egui::Button::new(RichText::new("EMERGENCY STOP").strong().color(Color32::WHITE))
            .fill(Color32::from_rgb(190, 20, 20))
            .min_size(egui::vec2(248.0, 30.0));
        if ui.add(stop).clicked() {
            out.push(ToControl::Request(Request::Emergency));
        }
        if emergency > 0.0 {
            ui.label(format!("emergency hold {:.0}%", emergency * 100.0));
        }
        ui.label(RichText::new(format!("state: {}", t.phase)).strong());
        if t.truth.is_some_and(|truth| truth.crashed) {
            let reset =
                egui::Button::new(RichText::new("Reset to the start").strong()).min_size(egui::vec2(248.0, 28.0));
            if ui.add(reset).clicked() {
                out.push(ToControl::Reset);
            }
        }
    }
}

/// The banner line, if the pilot needs telling something: the emergency stop, a link
/// failsafe, the drone's own emergency state, a low battery, a held stick.
pub fn banner(t: &Telemetry) -> Option<(String, Color32)> {
    if let Some(truth) = t.truth.filter(|truth| truth.crashed) {
        let at = truth.first_collision_s.map_or(String::new(), |s| format!(" at {s:.1} s"));
        return Some((format!("CRASHED{at}: the vehicle hit an obstacle; reset to the start"), Color32::RED));
    }
    warning(t).map(|text| (text, Color32::from_rgb(240, 170, 30)))
}

fn warning(t: &Telemetry) -> Option<String> {
    if t.phase == Phase::Emergency {
        return Some("EMERGENCY STOP: motors off".into());
    }
    let link = &t.link_status;
    let age = link.data_age_s.unwrap_or(0.0);
    let airborne = !matches!(t.phase, Phase::Landed);
    let data = if t.vehicle.is_some() { "telemetry" } else { "navdata" };
    let own = t.vehicle.as_ref().and_then(|r| r.if_setpoints_stop.as_ref()).map_or(String::new(), |s| format!("; {s}"));
    match link.failsafe {
        Failsafe::Hover if airborne => return Some(format!("LINK LOST: no {data} for {age:.1} s, hovering{own}")),
        Failsafe::Land if airborne => return Some(format!("LINK LOST: no {data} for {age:.1} s, landing{own}")),
        _ => {}
    }
    if link.vehicle_emergency {
        return Some("The drone reports an emergency (motors cut); take off again to reset it".into());
    }
    if link.battery_low {
        return Some(format!("LOW BATTERY ({:.0}%): land soon", link.battery_percent.unwrap_or(0.0)));
    }
    match t.gate {
        GateState::Closed(why) if t.source != CommandSource::Script && matches!(t.phase, Phase::Flying) => {
            Some(why.banner().into())
        }
        _ => None,
    }
}

/// The status bar's link part: the state, data age, pose source and battery.
pub fn link_line(link: &LinkStatus) -> (String, String) {
    let mut state = link.state.to_string();
    let data = if link.pose == PoseSource::Autopilot { "telemetry" } else { "navdata" };
    if let Some(age) = link.data_age_s {
        state += &if age.is_finite() { format!(", {data} {:.0} ms", age * 1000.0) } else { format!(", no {data}") };
    }
    if link.pose != PoseSource::Simulated {
        state += &format!(", pose: {}", link.pose);
    }
    match link.signed {
        Some(true) => state += ", signed",
        Some(false) => state += ", UNSIGNED",
        None => {}
    }
    if link.refused_packets > 0 {
        state += &format!(", {} foreign packets refused", link.refused_packets);
    }
    let battery = match (link.state, link.battery_percent) {
        (LinkState::Simulated, _) => "battery: simulated, full".to_owned(),
        (_, Some(p)) => format!("battery: {p:.0}%{}", if link.battery_low { " LOW" } else { "" }),
        (_, None) => "battery: unknown".to_owned(),
    };
    (state, battery)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drone(state: LinkState, failsafe: Failsafe, age: f64) -> LinkStatus {
        LinkStatus {
            state,
            data_age_s: Some(age),
            battery_percent: Some(41.0),
            battery_low: false,
            failsafe,
            failsafe_age_s: None,
            pose: PoseSource::DeadReckoning,
            vehicle_emergency: false,
            not_ready: None,
            refused_packets: 0,
            signed: None,
        }
    }

    #[test]
    fn the_link_line_says_state_age_pose_and_battery() {
        let (state, battery) = link_line(&drone(LinkState::Flying, Failsafe::None, 0.042));
        assert_eq!(state, "flying, navdata 42 ms, pose: dead-reckoning");
        assert_eq!(battery, "battery: 41%");
        let (state, _) = link_line(&drone(LinkState::Connecting, Failsafe::Land, f64::INFINITY));
        assert_eq!(state, "connecting, no navdata, pose: dead-reckoning");
        let mavlink = LinkStatus {
            pose: PoseSource::Autopilot,
            signed: Some(false),
            refused_packets: 3,
            ..drone(LinkState::Flying, Failsafe::None, 0.02)
        };
        assert_eq!(
            link_line(&mavlink).0,
            "flying, telemetry 20 ms, pose: autopilot, UNSIGNED, 3 foreign packets refused"
        );
        let (state, battery) = link_line(&LinkStatus::simulated());
        assert_eq!((state.as_str(), battery.as_str()), ("simulated", "battery: simulated, full"));
    }

    #[test]
    fn link_failsafes_and_the_battery_raise_the_banner() {
        let mut t = Telemetry::landed();
        t.phase = Phase::Flying;
        t.link_status = drone(LinkState::Lost, Failsafe::Hover, 0.45);
        assert_eq!(banner(&t).unwrap().0, "LINK LOST: no navdata for 0.5 s, hovering");
        t.link_status = drone(LinkState::Lost, Failsafe::Land, 2.2);
        assert!(banner(&t).unwrap().0.ends_with("landing"));
        t.link_status = LinkStatus { battery_low: true, ..drone(LinkState::Flying, Failsafe::None, 0.05) };
        assert_eq!(banner(&t).unwrap().0, "LOW BATTERY (41%): land soon");
        t.link_status = drone(LinkState::Flying, Failsafe::None, 0.05);
        assert_eq!(banner(&t), None, "{t:?}", t = t.link_status);
        t.phase = Phase::Landed;
        t.link_status = drone(LinkState::Connecting, Failsafe::Land, f64::INFINITY);
        assert_eq!(banner(&t), None, "on the ground the land failsafe is no news");
        t.truth = Some(link::Truth { crashed: true, first_collision_s: Some(4.25), ..Default::default() });
        let (text, color) = banner(&t).unwrap();
        assert!(text.starts_with("CRASHED at 4.2 s") && color == Color32::RED, "{text}");
    }
}
