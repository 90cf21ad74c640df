//! Our types as Foxglove's well-known messages and back: times, poses, the point cloud (x, y, z
//! float32 in the body frame at capture, placed in `world` by the capture pose, plus each
//! return's surface velocity and obstacle id so a replay feeds the assist what it saw), arrows,
//! the rangefinders' beams and cubes.

use foxglove::messages::packed_element_field::NumericType;
use foxglove::messages::{
    line_primitive, ArrowPrimitive, Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive,
    PackedElementField, Point3 as FoxPoint3, PointCloud, Pose, PoseInFrame, Quaternion, SceneEntity, SceneUpdate,
    Timestamp, TriangleListPrimitive, Vector3 as FoxVector3,
};
use link::{Scan, ScanPoint, VehicleState};
use nalgebra::{Point3, UnitQuaternion, Vector3};

/// The world frame's name.
pub const WORLD: &str = "world";
/// The vehicle's frame's name.
pub const BASE_LINK: &str = "base_link";
/// Bytes per logged point.
pub const POINT_STRIDE: u32 = 28;
/// The obstacle id of a ground return.
const GROUND_ID: u32 = u32::MAX;

/// Seconds as a Foxglove timestamp, to the nearest nanosecond (negative clamps to zero).
pub fn timestamp(t_s: f64) -> Timestamp {
    let ns = nanos(t_s);
    Timestamp::new(u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX), (ns % 1_000_000_000) as u32)
}

/// Seconds as log-time nanoseconds.
pub fn nanos(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

/// Log-time nanoseconds as seconds.
pub fn seconds(ns: u64) -> f64 {
    ns as f64 / 1e9
}

fn fox_vector(v: &Vector3<f64>) -> FoxVector3 {
    FoxVector3 { x: v.x, y: v.y, z: v.z }
}

fn fox_quaternion(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
}

/// A position and attitude as a Foxglove pose.
pub fn pose(position: &Point3<f64>, attitude: &UnitQuaternion<f64>) -> Pose {
    Pose { position: Some(fox_vector(&position.coords)), orientation: Some(fox_quaternion(attitude)) }
}

/// A Foxglove pose back (identity where a part is missing).
pub fn from_pose(p: Option<&Pose>) -> (Point3<f64>, UnitQuaternion<f64>) {
    from_parts(p.and_then(|p| p.position.as_ref()), p.and_then(|p| p.orientation.as_ref()))
}

/// A Foxglove translation and rotation back (origin and identity where missing).
pub fn from_parts(position: Option<&FoxVector3>, rotation: Option<&Quaternion>) -> (Point3<f64>, UnitQuaternion<f64>) {
    let position = position.map_or(Point3::origin(), |v| Point3::new(v.x, v.y, v.z));
    let attitude = rotation.map_or(UnitQuaternion::identity(), |q| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z))
    });
    (position, attitude)
}

/// `/tf`: world -> base_link.
pub fn transforms(state: &VehicleState) -> FrameTransforms {
    FrameTransforms {
        transforms: vec![FrameTransform {
            timestamp: Some(timestamp(state.time_s)),
            parent_frame_id: WORLD.into(),
            child_frame_id: BASE_LINK.into(),
            translation: Some(fox_vector(&state.position_m.coords)),
            rotation: Some(fox_quaternion(&state.attitude)),
        }],
    }
}

/// `/vehicle/pose`.
pub fn vehicle_pose(state: &VehicleState) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(state.time_s)),
        frame_id: WORLD.into(),
        pose: Some(pose(&state.position_m, &state.attitude)),
    }
}

fn field(name: &str, offset: u32, kind: NumericType) -> PackedElementField {
    PackedElementField { name: name.into(), offset, r#type: kind as i32 }
}

/// `/sensor/points`.
pub fn point_cloud(scan: &Scan) -> PointCloud {
    let mut data = Vec::with_capacity(scan.points.len() * POINT_STRIDE as usize);
    for p in &scan.points {
        let values = [p.position_body_m.x, p.position_body_m.y, p.position_body_m.z].into_iter().chain([
            p.velocity_world_mps.x,
            p.velocity_world_mps.y,
            p.velocity_world_mps.z,
        ]);
        for v in values {
            data.extend_from_slice(&(v as f32).to_le_bytes());
        }
        data.extend_from_slice(&p.object_id.unwrap_or(GROUND_ID).to_le_bytes());
    }
    PointCloud {
        timestamp: Some(timestamp(scan.capture_time_s)),
        frame_id: WORLD.into(),
        pose: Some(pose(&scan.world_from_body_position_m, &scan.world_from_body_rotation)),
        point_stride: POINT_STRIDE,
        fields: vec![
            field("x", 0, NumericType::Float32),
            field("y", 4, NumericType::Float32),
            field("z", 8, NumericType::Float32),
            field("vx", 12, NumericType::Float32),
            field("vy", 16, NumericType::Float32),
            field("vz", 20, NumericType::Float32),
            field("object_id", 24, NumericType::Uint32),
        ],
        data: data.into(),
    }
}

/// A logged point cloud back as a scan; `None` if its layout is not ours.
pub fn scan(cloud: &PointCloud) -> Option<Scan> {
    if cloud.point_stride != POINT_STRIDE || !cloud.data.len().is_multiple_of(POINT_STRIDE as usize) {
        return None;
    }
    let (position, attitude) = from_pose(cloud.pose.as_ref());
    let f = |b: &[u8], i: usize| f64::from(f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]));
    let points = cloud
        .data
        .chunks_exact(POINT_STRIDE as usize)
        .map(|b| {
            let id = u32::from_le_bytes([b[24], b[25], b[26], b[27]]);
            ScanPoint {
                position_body_m: Vector3::new(f(b, 0), f(b, 4), f(b, 8)),
                velocity_world_mps: Vector3::new(f(b, 12), f(b, 16), f(b, 20)),
                object_id: (id != GROUND_ID).then_some(id),
            }
        })
        .collect();
    let capture_time_s = cloud.timestamp.map_or(0.0, |t| seconds(t.total_nanos()));
    Some(Scan { capture_time_s, world_from_body_position_m: position, world_from_body_rotation: attitude, points })
}

/// A scene update of one entity in `world`, stamped and named.
fn update(time_s: f64, id: &str, entity: SceneEntity) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(time_s)),
            frame_id: WORLD.into(),
            id: id.into(),
            ..entity
        }],
    }
}

/// One of the view's arrows as Foxglove's: the same length and colour, thick enough to read in
/// its 3-D panel at the usual distances (it has no on-screen floor like ours).
fn arrow(a: &render::scene::Arrow) -> Option<ArrowPrimitive> {
    let length = a.vector.norm();
    if length < 1e-6 {
        return None;
    }
    let turn = UnitQuaternion::rotation_between(&Vector3::x(), &a.vector)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI));
    let [r, g, b, alpha] = a.color.map(f64::from);
    let head = (0.3 * length).min(0.3);
    Some(ArrowPrimitive {
        pose: Some(pose(&a.origin, &turn)),
        shaft_length: length - head,
        shaft_diameter: 0.06,
        head_length: head,
        head_diameter: 0.16,
        color: Some(Color { r, g, b, a: alpha }),
    })
}

/// `/assist/arrows`: the view's arrows ([`crate::view::arrows`]: `V_in` red, `v_r` blue,
/// `V_ref` green, from the vehicle, at the view's scale).
pub fn arrows(state: &VehicleState, v_in: &Vector3<f64>, v_ref: &Vector3<f64>) -> SceneUpdate {
    let view = crate::view::arrows(state.position_m, *v_in, state.velocity_mps, *v_ref);
    let arrows = view.iter().filter_map(arrow).collect();
    update(state.time_s, "arrows", SceneEntity { arrows, ..Default::default() })
}

/// `/sensor/ranges`: the view's rangefinder beams ([`crate::view::rangefinder_beams`]: a line
/// from the vehicle's centre to the floor and the ceiling each vertical rangefinder reads, a
/// cross on each), one line list in the view's colour; no lines without a reading.
pub fn ranges(state: &VehicleState, ranges: &assist::VerticalRanges) -> SceneUpdate {
    let beams = crate::view::rangefinder_beams(state.position_m, ranges);
    let lines = beams
        .first()
        .map(|first| {
            let [r, g, b, a] = first.color.map(f64::from);
            LinePrimitive {
                r#type: line_primitive::Type::LineList as i32,
                pose: Some(pose(&Point3::origin(), &UnitQuaternion::identity())),
                thickness: 2.0,
                scale_invariant: true,
                points: beams.iter().flat_map(|s| [s.a, s.b]).map(|p| FoxPoint3 { x: p.x, y: p.y, z: p.z }).collect(),
                color: Some(Color { r, g, b, a }),
                colors: Vec::new(),
                indices: Vec::new(),
            }
        })
        .into_iter()
        .collect();
    update(state.time_s, "ranges", SceneEntity { lines, ..Default::default() })
}

/// One shell's surface (inner or outer: the front half for local x >= 0, the back half
/// behind) as a triangle list on a 12 x 24 latitude-longitude grid of directions.
fn shell_triangles(shell: &assist::Shell, center: &Point3<f64>, inner: bool) -> TriangleListPrimitive {
    let (front, back) = if inner {
        (shell.shape.inner_front, shell.shape.inner_back)
    } else {
        (shell.shape.outer_front, shell.shape.outer_back)
    };
    let (rows, cols) = (12usize, 24usize);
    let direction = |i: usize, j: usize| {
        let polar = std::f64::consts::PI * i as f64 / rows as f64;
        let azimuth = std::f64::consts::TAU * j as f64 / cols as f64;
        Vector3::new(polar.cos(), polar.sin() * azimuth.cos(), polar.sin() * azimuth.sin())
    };
    let vertex = |i: usize, j: usize| {
        let u = direction(i, j);
        let r = if u.x >= 0.0 { front.radius(&u) } else { back.radius(&u) };
        let p = center + shell.world_from_local * (u * r);
        FoxPoint3 { x: p.x, y: p.y, z: p.z }
    };
    let grid: Vec<Vec<FoxPoint3>> = (0..=rows).map(|i| (0..=cols).map(|j| vertex(i, j)).collect()).collect();
    let mut points = Vec::with_capacity(rows * cols * 6);
    for i in 0..rows {
        for j in 0..cols {
            let (a, b, c, d) = (&grid[i][j], &grid[i + 1][j], &grid[i + 1][j + 1], &grid[i][j + 1]);
            points.extend([a, b, c, a, c, d].into_iter().cloned());
        }
    }
    let color =
        if inner { Color { r: 0.95, g: 0.45, b: 0.2, a: 0.35 } } else { Color { r: 0.4, g: 0.7, b: 0.95, a: 0.15 } };
    TriangleListPrimitive {
        pose: Some(pose(&Point3::origin(), &UnitQuaternion::identity())),
        points,
        color: Some(color),
        ..Default::default()
    }
}

/// `/assist/shells`: every SEPF in use, inner and outer surfaces, around the vehicle.
pub fn shells(state: &VehicleState, shells: &[assist::Shell]) -> SceneUpdate {
    let triangles = shells
        .iter()
        .flat_map(|s| [shell_triangles(s, &state.position_m, true), shell_triangles(s, &state.position_m, false)])
        .collect();
    update(state.time_s, "shells", SceneEntity { triangles, ..Default::default() })
}

/// `/map/occupied`: one cube per occupied voxel (centre, edge), coloured by height.
pub fn occupied(time_s: f64, voxels: &[(Point3<f64>, f64)]) -> SceneUpdate {
    let cubes = voxels
        .iter()
        .map(|(c, edge)| {
            let h = (c.z / 3.0).clamp(0.0, 1.0);
            CubePrimitive {
                pose: Some(pose(c, &UnitQuaternion::identity())),
                size: Some(FoxVector3 { x: *edge, y: *edge, z: *edge }),
                color: Some(Color { r: h, g: 0.4, b: 1.0 - h, a: 0.8 }),
            }
        })
        .collect();
    update(time_s, "occupied", SceneEntity { cubes, ..Default::default() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scan_round_trips_through_the_point_cloud() {
        let scan = Scan {
            capture_time_s: 12.34,
            world_from_body_position_m: Point3::new(1.0, -2.0, 1.5),
            world_from_body_rotation: UnitQuaternion::from_euler_angles(0.1, -0.05, 1.2),
            points: vec![
                ScanPoint {
                    position_body_m: Vector3::new(3.0, 0.5, -0.25),
                    velocity_world_mps: Vector3::zeros(),
                    object_id: Some(4),
                },
                ScanPoint {
                    position_body_m: Vector3::new(1.0, 0.0, -1.5),
                    velocity_world_mps: Vector3::new(0.0, 1.0, 0.0),
                    object_id: None,
                },
            ],
        };
        let back = super::scan(&point_cloud(&scan)).unwrap();
        assert!((back.capture_time_s - 12.34).abs() < 1e-9, "{}", back.capture_time_s);
        assert!((back.world_from_body_position_m - scan.world_from_body_position_m).norm() < 1e-12);
        assert!(back.world_from_body_rotation.angle_to(&scan.world_from_body_rotation) < 1e-12);
        assert_eq!(back.points.len(), 2);
        assert_eq!((back.points[0].object_id, back.points[1].object_id), (Some(4), None));
        assert!((back.points[1].velocity_world_mps - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-6);
        assert!((back.points[0].position_body_m - scan.points[0].position_body_m).norm() < 1e-6, "float32");
    }

    #[test]
    fn the_rangefinders_beams_are_one_line_list_to_each_surface() {
        let state = VehicleState {
            time_s: 2.0,
            position_m: Point3::new(1.0, 0.0, 1.5),
            attitude: UnitQuaternion::identity(),
            velocity_mps: Vector3::zeros(),
        };
        let none = ranges(&state, &assist::VerticalRanges::default());
        assert!(none.entities[0].lines.is_empty(), "no reading, no lines");
        let both = ranges(&state, &assist::VerticalRanges { ground_m: Some(1.5), ceiling_m: Some(1.0) });
        let lines = &both.entities[0].lines;
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].r#type, line_primitive::Type::LineList as i32);
        let z: Vec<f64> = lines[0].points.iter().map(|p| p.z).collect();
        assert_eq!(z.len(), 12, "a beam and a cross's two strokes each, two points a segment");
        assert_eq!((z[0], z[1]), (1.5, 0.0), "the centre down to the floor");
        assert_eq!((z[6], z[7]), (1.5, 2.5), "up to the ceiling");
        assert_eq!(both.entities[0].frame_id, WORLD);
    }

    #[test]
    fn arrows_point_along_their_vectors() {
        let state = VehicleState {
            time_s: 1.0,
            position_m: Point3::new(0.0, 0.0, 1.0),
            attitude: UnitQuaternion::identity(),
            velocity_mps: Vector3::zeros(),
        };
        let update = arrows(&state, &Vector3::new(0.0, 2.0, 0.0), &Vector3::new(-1.0, 0.0, 0.0));
        let a = &update.entities[0].arrows;
        assert_eq!(a.len(), 2, "a zero v_r draws nothing");
        let (_, turn) = from_pose(a[0].pose.as_ref());
        assert!((turn * Vector3::x() - Vector3::y()).norm() < 1e-9);
        let drawn = 2.0 * crate::view::ARROW_M_PER_MPS;
        assert!((a[0].shaft_length + a[0].head_length - drawn).abs() < 1e-12, "the view's length per m/s");
        assert_eq!(a[0].color.as_ref().map(|c| c.g), Some(f64::from(render::scene::colors::COMMAND[1])));
        let (_, back) = from_pose(a[1].pose.as_ref());
        assert!((back * Vector3::x() + Vector3::x()).norm() < 1e-9, "straight back");
    }
}
