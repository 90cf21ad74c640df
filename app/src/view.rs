//! The pilot's view of a flight as plain render data: the scene's obstacles where they are now,
//! the sensor points the assist saw, its SEPF shells, the command, velocity and reference
//! arrows, the flown path and the vehicle. This is the only place that knows both the link's
//! and the renderer's types.

use assist::{Shell, ShellRole};
use link::scene::{Scene, ShapeKind};
use link::sim::world::World;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use render::scene::{
    colors, Arrow, Grid, HalfShell, Point, PointColoring, PointSize, SceneFrame, ShellGeometry, ShellKind, Solid,
    SolidShape, Vehicle, Voxel,
};
use render::{Camera, CameraMode};

use crate::runner::Flight;

/// Which camera a picture uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraChoice {
    /// Orbiting the vehicle from behind and to the left.
    Orbit,
    /// Behind the vehicle, heading-locked.
    Follow,
    /// Straight down.
    Top,
    /// From the vehicle.
    FirstPerson,
}

/// The camera for a choice, around the vehicle's current pose.
pub fn camera(choice: CameraChoice, position: Point3<f64>, yaw_rad: f64) -> Camera {
    let mode = match choice {
        CameraChoice::Orbit => {
            CameraMode::Orbit { target: position, yaw_rad: yaw_rad + 2.5, pitch_rad: 0.55, distance_m: 11.0 }
        }
        CameraChoice::Follow => CameraMode::Follow { behind_m: 5.0, above_m: 2.5 },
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

/// The three arrows at the vehicle: `V_in` red, `v_r` blue, `V_ref` green.
pub fn arrows(
    origin: Point3<f64>,
    command: Vector3<f64>,
    velocity: Vector3<f64>,
    reference: Vector3<f64>,
) -> Vec<Arrow> {
    [(command, colors::COMMAND), (velocity, colors::VELOCITY), (reference, colors::REFERENCE)]
        .into_iter()
        .map(|(vector, color)| Arrow { origin, vector, color })
        .collect()
}

/// A map's occupied leaves as voxels (a pruned node as one larger cube); the renderer colours
/// them by height.
pub fn map_voxels(map: &assist::octree::OccupancyOctree) -> Vec<Voxel> {
    map.occupied_cubes()
        .into_iter()
        .map(|(c, edge)| Voxel { center: c.map(|v| v as f32), size_m: edge as f32 })
        .collect()
}

/// The whole picture of a flight at its last cycle.
pub fn scene_frame(scene: &Scene, flight: &Flight) -> SceneFrame {
    let state = flight.sim.state();
    let t = state.time_s;
    let mut frame = SceneFrame {
        time_s: t as f32,
        point_coloring: PointColoring::Height { z_min_m: 0.0, z_max_m: 3.0 },
        point_size: PointSize::Pixels(3.0),
        solids: solids(scene, flight.sim.world(), t),
        path: flight.run.trace.iter().step_by(5).map(|s| s.position_m).chain([state.position_m]).collect(),
        vehicle: Some(Vehicle {
            position: state.position_m,
            attitude: state.attitude,
            radius_m: scene.vehicle.radius_m,
        }),
        grid: Some(Grid { half_extent_m: 30.0, spacing_m: 1.0 }),
        ..Default::default()
    };
    if let Some(last) = &flight.last {
        let origin = last.state.position_m;
        frame.points = last
            .points
            .iter()
            .map(|p| {
                let w = origin + p.offset_m;
                Point { position: [w.x as f32, w.y as f32, w.z as f32], value: t as f32 }
            })
            .collect();
        frame.shells = last.output.shells.iter().map(|s| shell_geometry(s, state.position_m)).collect();
        frame.arrows = arrows(state.position_m, last.command_mps, state.velocity_mps, last.reference_mps);
    }
    if let Some(map) = &flight.map {
        frame.voxels = map_voxels(map);
    }
    frame
}
