//! The pilot's view of a flight as plain render data: the scene's obstacles where they are now,
//! the sensor points the assist saw, its SEPF shells, the command, velocity and reference
//! arrows, the rangefinders' beams, the flown path and the vehicle. The off-screen pictures (`render SCENE`, `render
//! LOG`) and the console's 3-D view all build their frames from these pieces, one camera
//! choice and one frame default.

use assist::{ObstaclePoint, VerticalRanges};
use assist::{Shell, ShellRole};
use link::scene::{Scene, ShapeKind};
use link::sim::world::World;
use link::VehicleState;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use render::scene::{
    colors, Arrow, Grid, HalfShell, Point, PointColoring, PointSize, SceneFrame, Segment, ShellGeometry, ShellKind,
    Solid, SolidShape, Vehicle, Voxel,
};
use render::{Camera, CameraMode};

use crate::flight::map::Cube;
use crate::flight::CycleOutcome;

/// Half the edge of the ground grid drawn under every view.
pub const GRID_HALF_EXTENT_M: f64 = 30.0;

/// Which camera a view uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum CameraChoice {
    /// Orbiting the vehicle from behind and to the left (in the console: with the mouse).
    #[default]
    Orbit,
    /// Behind the vehicle, heading-locked.
    Follow,
    /// Straight down.
    Top,
    /// From the vehicle.
    #[value(name = "fpv")]
    FirstPerson,
}

impl CameraChoice {
    /// Every camera.
    pub const ALL: [Self; 4] = [Self::Orbit, Self::Follow, Self::Top, Self::FirstPerson];

    /// Its name, as the command line (`--camera`) has it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Orbit => "orbit",
            Self::Follow => "follow",
            Self::Top => "top",
            Self::FirstPerson => "fpv",
        }
    }
}

impl std::fmt::Display for CameraChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A frame with every view's defaults: points coloured by height over 0-3 m, 3 px, the ground
/// grid, and the vehicle in `state`.
pub fn frame(state: &VehicleState, radius_m: f64) -> SceneFrame {
    SceneFrame {
        time_s: state.time_s as f32,
        point_coloring: PointColoring::Height { z_min_m: 0.0, z_max_m: 3.0 },
        point_size: PointSize::Pixels(3.0),
        vehicle: Some(Vehicle { position: state.position_m, attitude: state.attitude, radius_m }),
        grid: Some(Grid { half_extent_m: GRID_HALF_EXTENT_M, spacing_m: 1.0 }),
        ..Default::default()
    }
}

/// World points as render points carrying `value` (a time, for colouring by age).
pub fn points(world: impl IntoIterator<Item = Point3<f64>>, value: f32) -> impl Iterator<Item = Point> {
    world.into_iter().map(move |w| Point { position: [w.x as f32, w.y as f32, w.z as f32], value })
}

/// The camera for a choice, around the vehicle's current pose.
pub fn camera(choice: CameraChoice, position: Point3<f64>, yaw_rad: f64) -> Camera {
    let mode = match choice {
        CameraChoice::Orbit => {
            CameraMode::Orbit { target: position, yaw_rad: yaw_rad + 2.5, pitch_rad: 0.55, distance_m: 11.0 }
        }
        // High enough (about 35 degrees down) that arrows along the ground read at their length.
        CameraChoice::Follow => CameraMode::Follow { behind_m: 5.0, above_m: 4.0 },
        CameraChoice::Top => CameraMode::Top { height_m: 22.0 },
        CameraChoice::FirstPerson => CameraMode::FirstPerson,
    };
    Camera::place(mode, position, yaw_rad)
}

fn half(s: &assist::SuperEllipsoid) -> HalfShell {
    HalfShell { a_m: s.a_m, b_m: s.b_m, c_m: s.c_m, n: s.n }
}

/// An assist shell as render data, centred on the vehicle.
pub fn shell_geometry(shell: &Shell, center: Point3<f64>) -> ShellGeometry {
    ShellGeometry {
        kind: match shell.role {
            ShellRole::Command => ShellKind::Command,
            ShellRole::Motion => ShellKind::Motion,
            ShellRole::Moving(_) => ShellKind::Moving,
        },
        center,
        world_from_local: shell.world_from_local,
        inner_front: half(&shell.shape.inner_front),
        inner_back: half(&shell.shape.inner_back),
        outer_front: half(&shell.shape.outer_front),
        outer_back: half(&shell.shape.outer_back),
    }
}

/// The scene's obstacles at time `t`, translucent.
pub fn solids(scene: &Scene, world: &World, t_s: f64) -> Vec<Solid> {
    scene
        .obstacle
        .iter()
        .zip(&world.obstacles)
        .map(|(o, w)| {
            let [sx, sy, sz] = o.size;
            let shape = match o.shape {
                ShapeKind::Box => SolidShape::Box { half_extents_m: Vector3::new(sx, sy, sz) / 2.0 },
                ShapeKind::Sphere => SolidShape::Sphere { radius_m: sx },
                ShapeKind::Cylinder => SolidShape::Cylinder { radius_m: sx, half_height_m: sz / 2.0 },
            };
            let [r, p, y] = o.rotation_deg.map(f64::to_radians);
            let pose =
                Isometry3::from_parts(Translation3::from(w.center_at(t_s)), UnitQuaternion::from_euler_angles(r, p, y));
            let color = if w.is_moving() { [0.85, 0.45, 0.15, 0.55] } else { [0.55, 0.58, 0.66, 0.4] };
            Solid { shape, pose, color }
        })
        .collect()
}

/// The scene as a camera on the vehicle sees it (the emulators' video): the obstacles where
/// they are at `t_s`, opaque, over the ground grid; no vehicle, points or overlays.
pub fn onboard_view(scene: &Scene, world: &World, t_s: f64) -> SceneFrame {
    let solids =
        solids(scene, world, t_s).into_iter().map(|s| Solid { color: [s.color[0], s.color[1], s.color[2], 1.0], ..s });
    SceneFrame {
        time_s: t_s as f32,
        solids: solids.collect(),
        grid: Some(Grid { half_extent_m: GRID_HALF_EXTENT_M, spacing_m: 1.0 }),
        // A pale sky, so the horizon reads in the picture.
        background: [0.62, 0.72, 0.82, 1.0],
        ..Default::default()
    }
}

/// The renderer's camera for a camera on the vehicle (`link::video::camera`) at
/// `world_from_camera` (x right, y down, z along the optical axis).
pub fn onboard_camera(model: &link::video::camera::CameraModel, world_from_camera: &Isometry3<f64>) -> Camera {
    let eye = Point3::from(world_from_camera.translation.vector);
    let r = world_from_camera.rotation;
    Camera {
        eye,
        target: eye + r * Vector3::z(),
        up: r * -Vector3::y(),
        fov_y_rad: model.fov_y_rad(),
        near_m: 0.05,
        far_m: 500.0,
    }
}

/// How long an arrow is drawn per m/s, metres: long enough that 1 m/s reads at a glance at the
/// cameras' distances, in the console, the pictures and the log's `/assist/arrows` alike.
pub const ARROW_M_PER_MPS: f64 = 1.5;

/// The arrows' names and colours, as the legend shows them.
pub const ARROW_LEGEND: [(&str, render::scene::Rgba); 3] =
    [("V_in: stick", colors::COMMAND), ("v_r: velocity", colors::VELOCITY), ("V_ref: assist", colors::REFERENCE)];

/// The arrows' legend over a picture's top-left corner, in the console and the pictures alike:
/// each arrow's name in its colour, then `extra` rows (the console's what-if arrow), then the
/// length scale, on a dark panel; `scale` multiplies every size (the screen's pixels per point).
pub fn legend(extra: &[(&str, render::scene::Rgba)], scale: f32) -> Vec<render::scene::Overlay> {
    use render::scene::Overlay;
    let scale_row = format!("arrows: {} m per m/s", ARROW_M_PER_MPS);
    let rows: Vec<(&str, render::scene::Rgba)> =
        ARROW_LEGEND.iter().chain(extra).copied().chain([(scale_row.as_str(), [0.6, 0.6, 0.6, 1.0])]).collect();
    let (text_px, row_px, margin) = (13.0 * scale, 17.0 * scale, 6.0 * scale);
    let (x, y) = (10.0 * scale, 8.0 * scale);
    let width = rows.iter().map(|(t, _)| render::text::text_width_px(t, text_px)).fold(0.0, f32::max);
    let mut items = vec![Overlay::Panel {
        min_px: [x - margin, y - margin],
        size_px: [width + 2.0 * margin, row_px * rows.len() as f32 + margin],
        color: [0.0, 0.0, 0.0, 0.6],
    }];
    for (i, (text, color)) in rows.iter().enumerate() {
        items.push(Overlay::Text {
            at_px: [x, y + row_px * i as f32],
            text: (*text).to_owned(),
            height_px: text_px,
            color: *color,
        });
    }
    items
}

/// How opaque the `v_r` arrow's sleeve is.
pub const VELOCITY_SLEEVE_ALPHA: f32 = 0.45;

/// The three arrows at the vehicle: `V_in` red, `v_r` blue, `V_ref` green, each
/// [`ARROW_M_PER_MPS`] metres per m/s.
pub fn arrows(
    origin: Point3<f64>,
    command: Vector3<f64>,
    velocity: Vector3<f64>,
    reference: Vector3<f64>,
) -> Vec<Arrow> {
    // v_r is a wider, see-through sleeve: tracking well, it lies along V_ref, and the green
    // core still shows through it (an opaque sleeve would hide V_ref exactly when all is well).
    let [r, g, b, _] = colors::VELOCITY;
    let sleeve = [r, g, b, VELOCITY_SLEEVE_ALPHA];
    [(command, colors::COMMAND, 1.0), (velocity, sleeve, 1.8), (reference, colors::REFERENCE, 1.0)]
        .into_iter()
        .map(|(vector, color, width)| Arrow { origin, vector: vector * ARROW_M_PER_MPS, color, width })
        .collect()
}

/// Occupied cubes as voxels (a pruned node as one larger cube); the renderer colours them by
/// height.
pub fn map_voxels(cubes: &[Cube]) -> Vec<Voxel> {
    cubes.iter().map(|(c, edge)| Voxel { center: [c.x as f32, c.y as f32, c.z as f32], size_m: *edge as f32 }).collect()
}

/// A simulated flight at one cycle, as [`scene_frame`] draws it.
pub struct FlightPicture<'a> {
    /// The scene flown.
    pub scene: &'a Scene,
    /// Its world (the obstacles' motion).
    pub world: &'a World,
    /// The vehicle now.
    pub state: VehicleState,
    /// The flown path.
    pub path: Vec<Point3<f64>>,
    /// The last cycle's position, the latest scan's points carried to its time (offsets from
    /// that position) and what it decided.
    pub last: Option<(Point3<f64>, Vec<ObstaclePoint>, &'a CycleOutcome)>,
    /// The occupancy map's cubes.
    pub map: Option<Vec<Cube>>,
}

/// Half the width of the cross drawn where a rangefinder's beam meets its surface.
const RANGE_CROSS_HALF_M: f64 = 0.25;

/// The vertical rangefinders' beams from the vehicle's centre at `position_m`: a line to each
/// surface read (the floor below, the ceiling above, as the guard keeps them) and a cross
/// lying on it.
pub fn rangefinder_beams(position_m: Point3<f64>, ranges: &VerticalRanges) -> Vec<Segment> {
    let color = colors::RANGEFINDER;
    let mut out = Vec::new();
    for (d, direction) in ranges.surfaces().into_iter().flatten() {
        let hit = position_m + direction * d;
        out.push(Segment { a: position_m, b: hit, color });
        for side in [Vector3::x(), Vector3::y()] {
            let half = side * RANGE_CROSS_HALF_M;
            out.push(Segment { a: hit - half, b: hit + half, color });
        }
    }
    out
}

/// The whole picture of a simulated flight at one cycle.
pub fn scene_frame(p: &FlightPicture<'_>) -> SceneFrame {
    let state = &p.state;
    let t = state.time_s;
    let mut frame = frame(state, p.scene.vehicle.radius_m);
    frame.solids = solids(p.scene, p.world, t);
    frame.path = p.path.iter().copied().chain([state.position_m]).collect();
    if let Some((origin, offsets, outcome)) = &p.last {
        let origin = *origin;
        frame.points = points(offsets.iter().map(|o| origin + o.offset_m), t as f32).collect();
        frame.shells = outcome.output.shells.iter().map(|s| shell_geometry(s, state.position_m)).collect();
        frame.arrows = arrows(state.position_m, outcome.command_mps, state.velocity_mps, outcome.reference_mps);
        frame.segments = rangefinder_beams(state.position_m, &outcome.ranges);
        frame.overlay = legend(&[], 1.0);
    }
    if let Some(cubes) = &p.map {
        frame.voxels = map_voxels(cubes);
    }
    frame
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rangefinders_beams_reach_each_surface_read() {
        let at = Point3::new(1.0, 2.0, 1.5);
        assert!(rangefinder_beams(at, &VerticalRanges::default()).is_empty());
        let nonsense = VerticalRanges { ground_m: Some(f64::NAN), ceiling_m: Some(-1.0) };
        assert!(rangefinder_beams(at, &nonsense).is_empty());
        let both = rangefinder_beams(at, &VerticalRanges { ground_m: Some(1.5), ceiling_m: Some(0.8) });
        assert_eq!(both.len(), 6, "a beam and a cross each");
        assert_eq!((both[0].a, both[0].b), (at, Point3::new(1.0, 2.0, 0.0)), "down to the floor");
        assert_eq!(both[3].a, at);
        assert!((both[3].b - Point3::new(1.0, 2.0, 2.3)).norm() < 1e-12, "up to the ceiling: {:?}", both[3]);
        // The crosses lie flat on the surfaces, centred on the beams' ends.
        for (cross, z) in [(&both[1..3], 0.0), (&both[4..6], 2.3)] {
            for s in cross {
                assert!((s.a.z - z).abs() < 1e-12 && (s.b.z - z).abs() < 1e-12, "{s:?}");
                assert!(((s.a.coords + s.b.coords) / 2.0 - Vector3::new(1.0, 2.0, z)).norm() < 1e-12);
                assert!(((s.b - s.a).norm() - 2.0 * RANGE_CROSS_HALF_M).abs() < 1e-12);
            }
        }
    }
}
