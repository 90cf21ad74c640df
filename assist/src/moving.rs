//! Moving obstacles (section 3.2): the points that approach the vehicle (`v_ro > 0`), grouped
//! by object, each object with its own SEPF on the direction of its nearest approaching point,
//! its points' `V_Dca` (3.2.16) combined per object, and one [`MovingAvoidance`] per object.

use std::collections::HashMap;

use nalgebra::Vector3;

use crate::combine::Combiner;
use crate::repulsion::moving_vector;
use crate::{
    AssistConfig, AssistOutput, MovingAvoidance, ObjectKey, ObstaclePoint, SepfFrame, SepfShape, Shell, ShellRole,
};

/// An approaching point set aside during the static pass.
#[derive(Debug, Clone, Copy)]
struct Entry {
    index: usize,
    group: usize,
    counted_active: bool,
    counted_inner: bool,
}

/// One object's nearest approaching point.
#[derive(Debug, Clone, Copy)]
struct Group {
    key: ObjectKey,
    nearest_offset_m: Vector3<f64>,
    nearest_norm_m: f64,
    nearest_closing_mps: f64,
}

/// The moving points of one cycle; buffers are reused across cycles.
#[derive(Debug, Clone, Default)]
pub struct MovingObstacles {
    entries: Vec<Entry>,
    groups: Vec<Group>,
    group_index: HashMap<ObjectKey, usize>,
    /// Each group's SEPF frame and combiner, kept so a warm cycle allocates nothing.
    frames: Vec<SepfFrame>,
    combiners: Vec<Combiner>,
}

/// Moving points without an object id are told apart by velocity, to the mm/s.
fn object_key(point: &ObstaclePoint, velocity: &Vector3<f64>) -> ObjectKey {
    match point.object_id {
        Some(id) => ObjectKey::Id(id),
        None => ObjectKey::Velocity([
            (velocity.x * 1000.0).round() as i64,
            (velocity.y * 1000.0).round() as i64,
            (velocity.z * 1000.0).round() as i64,
        ]),
    }
}

/// `sum V_Dca` over `points` for a vehicle at `vehicle_velocity` (velocity mode), computed by
/// the same per-object pass [`crate::Assist`] runs, for the benchmark's baselines.
pub(crate) fn avoidance(
    config: &AssistConfig,
    points: &[ObstaclePoint],
    vehicle_velocity: &Vector3<f64>,
) -> (Vector3<f64>, usize) {
    let mut moving = MovingObstacles::default();
    let threshold2 = config.moving_threshold_mps * config.moving_threshold_mps;
    for (index, point) in points.iter().enumerate() {
        let moves = point.velocity_mps.is_some_and(|v| v.norm_squared() > threshold2);
        if moves && point.offset_m.norm() > 1e-9 {
            moving.set_aside(index, point, vehicle_velocity, false, false);
        }
    }
    let mut out = AssistOutput::default();
    moving.evaluate(config, points, vehicle_velocity, 1.0, &mut out, &mut Vec::new());
    (out.moving_avoidance(), out.active_points)
}

impl MovingObstacles {
    /// Forgets the last cycle.
    pub fn clear(&mut self) {
        self.entries.clear();
        self.groups.clear();
        self.group_index.clear();
    }

    /// Remembers point `index` if it approaches a vehicle moving at `vehicle_velocity`; the
    /// flags say whether the static pass already counted it as active or inside an inner shell.
    pub fn set_aside(
        &mut self,
        index: usize,
        point: &ObstaclePoint,
        vehicle_velocity: &Vector3<f64>,
        counted_active: bool,
        counted_inner: bool,
    ) {
        let Some(v_o) = point.velocity_mps else { return };
        let p = point.offset_m;
        let norm = p.norm();
        let closing = (vehicle_velocity - v_o).dot(&p) / norm;
        if closing.is_nan() || closing <= 0.0 {
            return;
        }
        let key = object_key(point, &v_o);
        let groups = &mut self.groups;
        let group = *self.group_index.entry(key).or_insert_with(|| {
            groups.push(Group { key, nearest_offset_m: p, nearest_norm_m: norm, nearest_closing_mps: closing });
            groups.len() - 1
        });
        let g = &mut self.groups[group];
        if norm < g.nearest_norm_m {
            g.nearest_offset_m = p;
            g.nearest_norm_m = norm;
            g.nearest_closing_mps = closing;
        }
        self.entries.push(Entry { index, group, counted_active, counted_inner });
    }

    /// One SEPF per object, its points' vectors combined (in command units), one entry and one
    /// shell per object. Points inside an object's inner shell join `forbidden`.
    pub fn evaluate(
        &mut self,
        config: &AssistConfig,
        points: &[ObstaclePoint],
        vehicle_velocity: &Vector3<f64>,
        units: f64,
        out: &mut AssistOutput,
        forbidden: &mut Vec<Vector3<f64>>,
    ) {
        let Self { entries, groups, frames, combiners, .. } = self;
        frames.clear();
        frames.extend(groups.iter().map(|g| SepfFrame::along(&g.nearest_offset_m)));
        combiners.clear();
        combiners.resize(groups.len(), Combiner::new(config.combine));
        for entry in entries.iter() {
            let point = &points[entry.index];
            let v_o = point.velocity_mps.unwrap_or_else(Vector3::zeros);
            let Some(mv) = moving_vector(config, &frames[entry.group], &point.offset_m, &(vehicle_velocity - v_o))
            else {
                continue;
            };
            combiners[entry.group].add(&(mv.total() * units));
            out.active_points += usize::from(!entry.counted_active);
            if mv.sample.inside_inner && !entry.counted_inner {
                out.inner_points += 1;
                forbidden.push(point.offset_m);
            }
        }
        for ((g, frame), combiner) in groups.iter().zip(frames.iter()).zip(combiners.iter()) {
            let shape = SepfShape::moving_case(config, g.nearest_closing_mps);
            out.inner_clamped |= shape.inner_clamped;
            out.shells.push(Shell {
                role: ShellRole::Moving(g.key),
                world_from_local: frame.world_from_local(),
                shape,
            });
            out.moving.push(MovingAvoidance {
                object: g.key,
                vector: combiner.finish(),
                closing_speed_mps: g.nearest_closing_mps,
                active_points: combiner.count(),
            });
        }
    }
}
