//! The video panel: the vehicle camera's newest picture, with the assist drawn over it.
//!
//! The overlay is plain geometry in the picture's pixels ([`overlay`], tested without a
//! window): the SEPF shells' outer and inner outlines (rings around the shell's axis, tilted
//! off it, since a ring through the centre holds the lens and would project to a straight
//! line), the stick, velocity and assist vectors as a head-up display draws a flight path
//! marker (where each direction meets the horizon of the picture: the vehicle's arrows start
//! at the lens's height, so drawn as arrows they would lie along one line), and the nearest
//! returns of the newest scan, each projected through the camera's model
//! (`link::video::camera`) from the vehicle's pose in the same telemetry. Lines that cross
//! the lens's near plane are cut there, so a shell around the camera draws only its part in
//! front. [`VideoPanel`] paints the picture (letterboxed to its aspect) and the overlay with
//! egui, and says in the status bar how old the picture is and how fast it comes.

use std::sync::Arc;
use std::time::Instant;

use egui::{Color32, Pos2, Rect, Stroke, Ui};
use link::video::camera::CameraModel;
use link::video::VideoFeed;
use link::VehicleState;
use nalgebra::{Isometry3, Point2, Point3, Vector3};

use crate::console::protocol::Telemetry;

/// Returns of the newest scan drawn as the nearest.
pub const NEAREST_POINTS: usize = 24;
/// Slower than this, a velocity has no direction worth drawing, m/s.
const MARKER_MIN_MPS: f64 = 0.05;
/// Picture ages kept for the exit report.
pub const AGES_KEPT: usize = 10_000;
/// The lens's near plane for the overlay, m.
const NEAR_M: f64 = 0.05;
/// How far the shells' rings are tilted off the shell's axis planes.
const RING_TILT_RAD: f64 = 0.35;
/// Points per shell ring.
const RING_POINTS: usize = 48;

/// What an overlay item is, for its colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OverlayKind {
    /// An SEPF's outer surface.
    OuterShell,
    /// An SEPF's inner (forbidden) surface.
    InnerShell,
    /// `V_in`, the stick.
    Command,
    /// `v_r`, the vehicle's velocity.
    Velocity,
    /// `V_ref`, what the assist sent.
    Reference,
    /// One of the nearest returns.
    Nearest,
}

/// One item of the overlay, in picture pixels (x right, y down from the top left).
#[derive(Debug, Clone, PartialEq)]
pub enum OverlayShape {
    /// A polyline (open).
    Line(OverlayKind, Vec<Point2<f64>>),
    /// A dot at a return, with its distance from the vehicle, m.
    Dot(OverlayKind, Point2<f64>, f64),
    /// Where a velocity's direction points in the picture, with its speed, m/s.
    Marker(OverlayKind, Point2<f64>, f64),
}

/// Cuts the segment `a`-`b` (camera frame) at the near plane; `None` when all of it is behind.
fn clip_near(a: Point3<f64>, b: Point3<f64>) -> Option<(Point3<f64>, Point3<f64>)> {
    match (a.z >= NEAR_M, b.z >= NEAR_M) {
        (true, true) => Some((a, b)),
        (false, false) => None,
        (a_in, _) => {
            let t = (NEAR_M - a.z) / (b.z - a.z);
            let cut = a + (b - a) * t;
            Some(if a_in { (a, cut) } else { (cut, b) })
        }
    }
}

/// A world polyline as picture polylines (split where it passes behind the lens).
fn project_polyline(
    model: &CameraModel,
    world_from_camera: &Isometry3<f64>,
    world: &[Point3<f64>],
) -> Vec<Vec<Point2<f64>>> {
    let to_pixel = |p: Point3<f64>| {
        Point2::new(
            model.focal_px * p.x / p.z + f64::from(model.width) / 2.0,
            model.focal_px * p.y / p.z + f64::from(model.height) / 2.0,
        )
    };
    let camera: Vec<Point3<f64>> = world.iter().map(|p| world_from_camera.inverse_transform_point(p)).collect();
    let mut lines: Vec<Vec<Point2<f64>>> = Vec::new();
    let mut current: Vec<Point2<f64>> = Vec::new();
    for pair in camera.windows(2) {
        match clip_near(pair[0], pair[1]) {
            Some((a, b)) => {
                let (pa, pb) = (to_pixel(a), to_pixel(b));
                if current.last() != Some(&pa) {
                    if current.len() >= 2 {
                        lines.push(std::mem::take(&mut current));
                    }
                    current.clear();
                    current.push(pa);
                }
                current.push(pb);
            }
            None => {
                if current.len() >= 2 {
                    lines.push(std::mem::take(&mut current));
                }
                current.clear();
            }
        }
    }
    if current.len() >= 2 {
        lines.push(current);
    }
    lines
}

/// A super-ellipsoid half's point along the unit direction `u` of its local frame.
fn surface(half: &assist::SuperEllipsoid, u: Vector3<f64>) -> Vector3<f64> {
    u * half.radius(&u)
}

/// The overlay for a picture taken at `state`: shells, arrows and the nearest returns.
pub fn overlay(model: &CameraModel, state: &VehicleState, t: &Telemetry, returns: &[Point3<f64>]) -> Vec<OverlayShape> {
    let world_from_camera = model.world_from_camera(&state.world_from_body());
    let mut out = Vec::new();
    let line = |kind, world: &[Point3<f64>], out: &mut Vec<OverlayShape>| {
        for l in project_polyline(model, &world_from_camera, world) {
            out.push(OverlayShape::Line(kind, l));
        }
    };
    for shell in &t.output.shells {
        let s = &shell.shape;
        for (kind, front, back) in [
            (OverlayKind::OuterShell, &s.outer_front, &s.outer_back),
            (OverlayKind::InnerShell, &s.inner_front, &s.inner_back),
        ] {
            // Rings around the shell's axis at RING_TILT above and below it and to either
            // side: a ring through the centre would hold the lens (inside every shell) and
            // project to a straight line through the picture.
            for (around, tilt) in [
                (Vector3::z(), RING_TILT_RAD),
                (Vector3::z(), -RING_TILT_RAD),
                (Vector3::y(), RING_TILT_RAD),
                (Vector3::y(), -RING_TILT_RAD),
            ] {
                let side = around.cross(&Vector3::x());
                let ring: Vec<Point3<f64>> = (0..=RING_POINTS)
                    .map(|i| {
                        let a = i as f64 / RING_POINTS as f64 * std::f64::consts::TAU;
                        let flat = Vector3::x() * a.cos() + side * a.sin();
                        let u = (flat * tilt.cos() + around * tilt.sin()).normalize();
                        let local = if u.x >= 0.0 { surface(front, u) } else { surface(back, u) };
                        state.position_m + shell.world_from_local * local
                    })
                    .collect();
                line(kind, &ring, &mut out);
            }
        }
    }
    for (kind, v) in [
        (OverlayKind::Command, t.command_mps),
        (OverlayKind::Velocity, state.velocity_mps),
        (OverlayKind::Reference, t.reference_mps),
    ] {
        let speed = v.norm();
        let along = world_from_camera.inverse_transform_vector(&v);
        // Only directions in front of the lens meet the picture.
        if speed > MARKER_MIN_MPS && along.z > 1e-6 * speed {
            let pixel = Point2::new(
                model.focal_px * along.x / along.z + f64::from(model.width) / 2.0,
                model.focal_px * along.y / along.z + f64::from(model.height) / 2.0,
            );
            out.push(OverlayShape::Marker(kind, pixel, speed));
        }
    }
    let mut nearest: Vec<(f64, Point3<f64>)> =
        returns.iter().map(|p| ((p - state.position_m).norm(), *p)).filter(|(d, _)| d.is_finite()).collect();
    let keep = NEAREST_POINTS.min(nearest.len());
    if keep > 0 {
        nearest.select_nth_unstable_by(keep - 1, |a, b| a.0.total_cmp(&b.0));
        nearest.truncate(keep);
        nearest.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    for (distance_m, p) in nearest {
        if let Some(pixel) = model.project(&world_from_camera, &p, NEAR_M) {
            out.push(OverlayShape::Dot(OverlayKind::Nearest, pixel, distance_m));
        }
    }
    out
}

/// The vectors' names, as the 3-D view's legend has them.
fn kind_name(kind: OverlayKind) -> &'static str {
    match kind {
        OverlayKind::Command => "V_in",
        OverlayKind::Velocity => "v_r",
        OverlayKind::Reference => "V_ref",
        OverlayKind::OuterShell | OverlayKind::InnerShell | OverlayKind::Nearest => "",
    }
}

fn color(kind: OverlayKind) -> Color32 {
    let c = |rgba: render::scene::Rgba| {
        Color32::from_rgba_unmultiplied((rgba[0] * 255.0) as u8, (rgba[1] * 255.0) as u8, (rgba[2] * 255.0) as u8, 220)
    };
    match kind {
        OverlayKind::OuterShell => Color32::from_rgba_unmultiplied(90, 200, 255, 170),
        OverlayKind::InnerShell => Color32::from_rgba_unmultiplied(255, 80, 60, 200),
        OverlayKind::Command => c(render::scene::colors::COMMAND),
        OverlayKind::Velocity => c(render::scene::colors::VELOCITY),
        OverlayKind::Reference => c(render::scene::colors::REFERENCE),
        OverlayKind::Nearest => Color32::from_rgb(255, 230, 40),
    }
}

/// The panel's state: the feed, its texture, and the pilot's switches.
pub struct VideoPanel {
    feed: Arc<VideoFeed>,
    model: CameraModel,
    texture: Option<egui::TextureHandle>,
    shown: Option<u64>,
    /// Each new picture's age when first drawn (from its last byte's arrival), s; the newest
    /// [`AGES_KEPT`].
    ages_s: std::collections::VecDeque<f64>,
    drawn: u64,
    /// Draw the assist over the picture.
    pub overlay: bool,
    /// The picture takes the main view and the 3-D view the small one.
    pub main: bool,
}

impl VideoPanel {
    /// A panel on `feed`, from a camera of `model`.
    pub fn new(feed: Arc<VideoFeed>, model: CameraModel) -> Self {
        Self {
            feed,
            model,
            texture: None,
            shown: None,
            ages_s: Default::default(),
            drawn: 0,
            overlay: true,
            main: false,
        }
    }

    /// The pictures' age when drawn: p50, p99 and the longest of the newest [`AGES_KEPT`],
    /// with the count of pictures drawn (`overruns` unused).
    pub fn age_summary(&self) -> crate::flight::stats::PeriodSummary {
        let ages: Vec<f64> = self.ages_s.iter().copied().collect();
        crate::flight::stats::PeriodSummary {
            cycles: self.drawn,
            p50_ms: crate::flight::stats::percentile_of(&ages, 0.5) * 1e3,
            p99_ms: crate::flight::stats::percentile_of(&ages, 0.99) * 1e3,
            max_ms: ages.iter().copied().fold(0.0, f64::max) * 1e3,
            overruns: 0,
        }
    }

    /// The status bar's video part: rate, age and losses, or "no video" and why.
    pub fn status(&self) -> (String, bool) {
        let stats = self.feed.stats();
        let lost = stats.counters.dropped_full + stats.counters.lost + stats.broken + stats.skipped;
        match self.feed.latest() {
            Some(p) if self.feed.live() => {
                let age_ms =
                    p.decoded.elapsed().as_secs_f64() * 1e3 + p.decoded.duration_since(p.received).as_secs_f64() * 1e3;
                (format!("video: {:.0} fps, {:.0} ms old, {lost} lost", stats.rate_hz, age_ms), true)
            }
            _ => {
                let why = stats
                    .decode_problem
                    .or(stats.counters.last_problem)
                    .unwrap_or_else(|| "waiting for the first picture".to_owned());
                (format!("NO VIDEO ({}): {why}", stats.source), false)
            }
        }
    }

    /// Whether a newer picture than the one shown has been decoded.
    pub fn has_new_picture(&self) -> bool {
        self.feed.latest().map(|p| p.number) != self.shown
    }

    /// Paints the newest picture into `rect` (keeping its aspect) with the overlay.
    pub fn paint(&mut self, ui: &Ui, rect: Rect, t: Option<&Telemetry>, returns: &[Point3<f64>]) {
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_gray(12));
        let Some(latest) = self.feed.latest() else {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "no video",
                egui::FontId::proportional(20.0),
                Color32::GRAY,
            );
            return;
        };
        if self.shown != Some(latest.number) || self.texture.is_none() {
            let p = &latest.picture;
            let image = egui::ColorImage::from_rgba_unmultiplied([p.width as usize, p.height as usize], &p.rgba);
            match &mut self.texture {
                Some(texture) => texture.set(image, egui::TextureOptions::LINEAR),
                None => self.texture = Some(ui.ctx().load_texture("video", image, egui::TextureOptions::LINEAR)),
            }
            self.shown = Some(latest.number);
            if self.ages_s.len() == AGES_KEPT {
                self.ages_s.pop_front();
            }
            self.ages_s.push_back(latest.received.elapsed().as_secs_f64());
            self.drawn += 1;
        }
        let (w, h) = (latest.picture.width as f32, latest.picture.height as f32);
        let scale = (rect.width() / w).min(rect.height() / h);
        let shown = Rect::from_center_size(rect.center(), egui::vec2(w * scale, h * scale));
        if let Some(texture) = &self.texture {
            let uv = Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
            painter.image(texture.id(), shown, uv, Color32::WHITE);
        }
        if !self.feed.live() {
            painter.text(
                shown.center(),
                egui::Align2::CENTER_CENTER,
                "NO VIDEO",
                egui::FontId::proportional(28.0),
                Color32::RED,
            );
        }
        let Some(t) = t.filter(|_| self.overlay) else { return };
        // The model's pixels to the screen's: the model's size may differ from the stream's.
        let sx = shown.width() / self.model.width as f32;
        let sy = shown.height() / self.model.height as f32;
        let at = |p: &Point2<f64>| Pos2::new(shown.min.x + p.x as f32 * sx, shown.min.y + p.y as f32 * sy);
        let clipped = ui.painter_at(shown);
        let mut labelled = false;
        for shape in overlay(&self.model, &t.state, t, returns) {
            match shape {
                OverlayShape::Line(kind, points) => {
                    let width =
                        if matches!(kind, OverlayKind::OuterShell | OverlayKind::InnerShell) { 1.5 } else { 3.0 };
                    clipped.add(egui::Shape::line(points.iter().map(at).collect(), Stroke::new(width, color(kind))));
                }
                OverlayShape::Marker(kind, p, speed_mps) => {
                    // A flight path marker: a ring with wings.
                    let (c, stroke) = (at(&p), Stroke::new(2.5, color(kind)));
                    clipped.circle_stroke(c, 7.0, stroke);
                    clipped.line_segment([c - egui::vec2(16.0, 0.0), c - egui::vec2(7.0, 0.0)], stroke);
                    clipped.line_segment([c + egui::vec2(7.0, 0.0), c + egui::vec2(16.0, 0.0)], stroke);
                    // Each vector's label on its own row: the markers often coincide.
                    let row = match kind {
                        OverlayKind::Command => 0.0,
                        OverlayKind::Velocity => 1.0,
                        _ => 2.0,
                    };
                    clipped.text(
                        c + egui::vec2(0.0, 10.0 + 12.0 * row),
                        egui::Align2::CENTER_TOP,
                        format!("{} {speed_mps:.1}", kind_name(kind)),
                        egui::FontId::proportional(11.0),
                        color(kind),
                    );
                }
                OverlayShape::Dot(kind, p, distance_m) => {
                    clipped.circle_filled(at(&p), 3.0, color(kind));
                    // The nearest only (they come nearest first): labels on every dot of a
                    // wall would cover it.
                    if !std::mem::replace(&mut labelled, true) {
                        clipped.text(
                            at(&p) + egui::vec2(5.0, -5.0),
                            egui::Align2::LEFT_BOTTOM,
                            format!("{distance_m:.2} m"),
                            egui::FontId::proportional(11.0),
                            color(kind),
                        );
                    }
                }
            }
        }
        let age = Instant::now().duration_since(latest.received).as_secs_f64();
        clipped.text(
            shown.left_top() + egui::vec2(6.0, 4.0),
            egui::Align2::LEFT_TOP,
            format!("#{} {:.0} ms", latest.number, age * 1e3),
            egui::FontId::monospace(11.0),
            Color32::WHITE,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn hovering_east() -> (VehicleState, Telemetry) {
        let state = VehicleState {
            time_s: 1.0,
            position_m: Point3::new(0.0, 0.0, 1.5),
            attitude: UnitQuaternion::identity(),
            velocity_mps: Vector3::zeros(),
        };
        let mut t = Telemetry::landed();
        t.state = state;
        (state, t)
    }

    #[test]
    fn each_vector_is_a_marker_where_its_direction_meets_the_picture() {
        let model = CameraModel::ardrone_front();
        let (state, mut t) = hovering_east();
        t.command_mps = Vector3::new(1.0, 0.0, 0.0); // straight ahead: the picture's centre
        t.reference_mps = Vector3::new(1.0, 1.0, 0.0); // 45 degrees left: 354.6 px left of it
        let mut state = state;
        state.velocity_mps = Vector3::new(-1.0, 0.0, 0.0); // backwards: not in the picture
        let markers: Vec<(OverlayKind, Point2<f64>, f64)> = overlay(&model, &state, &t, &[])
            .into_iter()
            .filter_map(|s| match s {
                OverlayShape::Marker(kind, p, speed) => Some((kind, p, speed)),
                _ => None,
            })
            .collect();
        assert_eq!(markers.len(), 2, "{markers:?}");
        let (kind, p, speed) = markers[0];
        assert_eq!((kind, speed), (OverlayKind::Command, 1.0));
        assert!((p - Point2::new(320.0, 180.0)).norm() < 1e-9, "{p}");
        let (kind, p, speed) = markers[1];
        assert_eq!(kind, OverlayKind::Reference);
        assert!((speed - 2f64.sqrt()).abs() < 1e-12);
        assert!((p - Point2::new(320.0 - model.focal_px, 180.0)).norm() < 1e-6, "{p}");
    }

    #[test]
    fn the_nearest_returns_are_dots_nearest_first_and_those_behind_are_left_out() {
        let model = CameraModel::ardrone_front();
        let (state, t) = hovering_east();
        let mut returns: Vec<Point3<f64>> = (0..100).map(|i| Point3::new(2.0 + f64::from(i) * 0.1, 0.5, 1.5)).collect();
        returns.push(Point3::new(-1.0, 0.0, 1.5)); // behind: nearest, but not in the picture
        let dots: Vec<f64> = overlay(&model, &state, &t, &returns)
            .into_iter()
            .filter_map(|s| match s {
                OverlayShape::Dot(OverlayKind::Nearest, p, d) => {
                    assert!(p.x < 320.0, "y = +0.5 is left of the axis: {p}");
                    Some(d)
                }
                _ => None,
            })
            .collect();
        assert_eq!(dots.len(), NEAREST_POINTS - 1, "the one behind the lens is not drawn");
        assert!(dots.windows(2).all(|w| w[0] <= w[1]));
        assert!((dots[0] - 2.0f64.hypot(0.5)).abs() < 1e-9);
    }

    #[test]
    fn a_shell_around_the_camera_draws_only_in_front_of_the_lens() {
        let model = CameraModel::ardrone_front();
        let (state, mut t) = hovering_east();
        let half = assist::SuperEllipsoid::new(2.0, 1.0, 0.8, 2.0);
        let shape = assist::SepfShape {
            inner_front: half,
            inner_back: half,
            outer_front: half,
            outer_back: half,
            inner_clamped: false,
        };
        t.output.shells = [assist::Shell {
            role: assist::ShellRole::Command,
            world_from_local: nalgebra::Matrix3::identity(),
            shape,
        }]
        .into_iter()
        .collect();
        let lines: Vec<Vec<Point2<f64>>> = overlay(&model, &state, &t, &[])
            .into_iter()
            .filter_map(|s| match s {
                OverlayShape::Line(OverlayKind::OuterShell, l) => Some(l),
                _ => None,
            })
            .collect();
        assert!(!lines.is_empty());
        // The rings above and below the axis cross the picture's vertical centre line at
        // mirrored heights, from the shell's surface 1.3 m ahead of the lens; nothing is
        // drawn from behind the lens (no pixel at infinity).
        let all: Vec<&Point2<f64>> = lines.iter().flatten().collect();
        assert!(all.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
        let u = Vector3::new(RING_TILT_RAD.cos(), 0.0, RING_TILT_RAD.sin());
        let top = model
            .project(
                &model.world_from_camera(&Isometry3::translation(0.0, 0.0, 1.5)),
                &(state.position_m + u * half.radius(&u)),
                0.05,
            )
            .unwrap();
        let near = |want: Point2<f64>| all.iter().any(|p| (**p - want).norm() < 1.0);
        assert!(near(top) && near(Point2::new(320.0, 360.0 - top.y)), "{top}");
        assert!(top.y < 60.0, "{top}");
    }
}
