//! The 3-D view's settings and camera: orbit (drag to turn, right-drag or shift-drag to pan,
//! scroll to zoom, around a point that follows the vehicle), follow, top-down and first-person;
//! and the [`SceneFrame`] built from the latest telemetry and the remembered history.

use link::scene::Scene;
use link::sim::world::World;
use nalgebra::{Point3, Vector3};
use render::scene::{PointColoring, PointSize, SceneFrame};
use render::{Camera, CameraMode};

use super::history::History;
use crate::console::protocol::Telemetry;
use crate::flight::map::Cube;
use crate::view::{self, arrows, shell_geometry, solids, CameraChoice};

/// The what-if `V_ref` arrow in a replay (yellow).
const WHAT_IF: render::scene::Rgba = [0.95, 0.8, 0.1, 1.0];

/// How points are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorMode {
    /// By height.
    Height,
    /// Fading with age.
    Age,
    /// One colour.
    Flat,
}

impl ColorMode {
    /// Every colouring.
    pub const ALL: [Self; 3] = [Self::Height, Self::Age, Self::Flat];

    /// Its name in the view panel.
    pub fn name(self) -> &'static str {
        match self {
            Self::Height => "height",
            Self::Age => "age",
            Self::Flat => "flat",
        }
    }
}

/// The view panel's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSettings {
    /// Point size on screen.
    pub point_size_px: f32,
    /// Colouring.
    pub color_mode: ColorMode,
    /// Scans older than this are dropped.
    pub decay_s: f64,
    /// Accumulated map voxels.
    pub show_map: bool,
    /// SEPF shells.
    pub show_shells: bool,
    /// `V_in`, `v_r`, `V_ref` arrows.
    pub show_arrows: bool,
    /// The vertical rangefinders' beams to the floor and the ceiling they read.
    pub show_ranges: bool,
    /// The flown path.
    pub show_path: bool,
    /// The scene's obstacles (the simulator's truth; a real vehicle has none).
    pub show_obstacles: bool,
    /// Camera.
    pub camera: CameraChoice,
}

impl Default for ViewSettings {
    fn default() -> Self {
        Self {
            point_size_px: 3.0,
            color_mode: ColorMode::Height,
            decay_s: 1.0,
            show_map: true,
            show_shells: true,
            show_arrows: true,
            show_ranges: true,
            show_path: true,
            show_obstacles: true,
            camera: CameraChoice::Orbit,
        }
    }
}

/// Orbit camera state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    /// Heading of the eye seen from the target.
    pub yaw_rad: f64,
    /// Elevation.
    pub pitch_rad: f64,
    /// Distance.
    pub distance_m: f64,
    /// Target offset from the vehicle (panning).
    pub pan_m: Vector3<f64>,
}

impl Default for Orbit {
    fn default() -> Self {
        Self { yaw_rad: 3.6, pitch_rad: 0.55, distance_m: 11.0, pan_m: Vector3::zeros() }
    }
}

impl Orbit {
    /// A drag of `dx, dy` pixels: turns, or pans when `pan`.
    pub fn drag(&mut self, dx: f64, dy: f64, pan: bool) {
        if pan {
            let right = Vector3::new(-self.yaw_rad.sin(), self.yaw_rad.cos(), 0.0);
            let scale = self.distance_m * 0.002;
            self.pan_m += right * (-dx * scale) + Vector3::z() * (dy * scale);
        } else {
            self.yaw_rad -= dx * 0.008;
            self.pitch_rad = (self.pitch_rad + dy * 0.008).clamp(-0.2, 1.5);
        }
    }

    /// Scroll of `lines` (positive zooms in).
    pub fn zoom(&mut self, lines: f64) {
        self.distance_m = (self.distance_m * (-lines * 0.1).exp()).clamp(1.0, 200.0);
    }
}

/// The camera for the settings around the vehicle: the mouse's orbit, or the pictures' camera.
pub fn camera(choice: CameraChoice, orbit: &Orbit, vehicle: Point3<f64>, yaw_rad: f64) -> Camera {
    match choice {
        CameraChoice::Orbit => {
            let mode = CameraMode::Orbit {
                target: vehicle + orbit.pan_m,
                yaw_rad: orbit.yaw_rad,
                pitch_rad: orbit.pitch_rad,
                distance_m: orbit.distance_m,
            };
            Camera::place(mode, vehicle, yaw_rad)
        }
        other => view::camera(other, vehicle, yaw_rad),
    }
}

/// The picture of the latest telemetry; `pixels_per_point` sizes the legend.
pub fn scene_frame(
    scene: &Scene,
    world: &World,
    t: &Telemetry,
    history: &History,
    map: &[Cube],
    view: &ViewSettings,
    pixels_per_point: f32,
) -> SceneFrame {
    let s = &t.state;
    let mut frame = view::frame(s, scene.vehicle.radius_m);
    match view.color_mode {
        ColorMode::Height => {}
        ColorMode::Age => {
            frame.point_coloring =
                PointColoring::Age { color: [0.95, 0.85, 0.2, 1.0], decay_s: view.decay_s.max(0.05) as f32 }
        }
        ColorMode::Flat => frame.point_coloring = PointColoring::Flat([0.95, 0.85, 0.2, 1.0]),
    }
    frame.point_size = PointSize::Pixels(view.point_size_px);
    for (at, scan) in &history.scans {
        frame.points.extend(view::points(scan.points.iter().copied(), *at as f32));
    }
    if view.show_obstacles {
        frame.solids = solids(scene, world, s.time_s);
    }
    if view.show_shells {
        frame.shells = t.output.shells.iter().map(|sh| shell_geometry(sh, s.position_m)).collect();
    }
    if view.show_arrows {
        frame.arrows = arrows(s.position_m, t.command_mps, s.velocity_mps, t.reference_mps);
        let what_if = t.replay.as_ref().and_then(|r| r.what_if_mps);
        if let Some(v) = what_if {
            let vector = v * view::ARROW_M_PER_MPS;
            frame.arrows.push(render::scene::Arrow { origin: s.position_m, vector, color: WHAT_IF, width: 1.0 });
        }
        let extra: &[(&str, render::scene::Rgba)] = if what_if.is_some() { &[("V_ref what-if", WHAT_IF)] } else { &[] };
        frame.overlay = view::legend(extra, pixels_per_point);
    }
    if view.show_ranges {
        frame.segments = view::rangefinder_beams(s.position_m, &t.ranges);
    }
    if view.show_path {
        frame.path = history.path.iter().copied().chain([s.position_m]).collect();
    }
    if view.show_map {
        frame.voxels = view::map_voxels(map);
    }
    frame
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbit_turns_pans_and_zooms_within_limits() {
        let mut o = Orbit::default();
        o.drag(0.0, 1000.0, false);
        assert_eq!(o.pitch_rad, 1.5);
        o.zoom(100.0);
        assert_eq!(o.distance_m, 1.0);
        o.zoom(-1000.0);
        assert_eq!(o.distance_m, 200.0);
        let before = o.pan_m;
        o.drag(10.0, 0.0, true);
        assert!((o.pan_m - before).z.abs() < 1e-12 && (o.pan_m - before).norm() > 0.0, "horizontal drag pans sideways");
        let cam = camera(CameraChoice::Orbit, &o, Point3::new(1.0, 2.0, 3.0), 0.0);
        assert!((cam.target - (Point3::new(1.0, 2.0, 3.0) + o.pan_m)).norm() < 1e-12);
    }
}
