//! A log's 3-D view at one time, as the renderer draws it (`groundstation render LOG.mcap --at
//! T`, and the replay console): the newest cloud by then in the world, the occupied map logged
//! by then, the path so far, the vehicle, the `V_in` / `v_r` / `V_ref` arrows, and the SEPF
//! shells, which come from re-running the assist on that cycle with the settings in force.

use assist::{AssistInput, ObstaclePoint};
use render::scene::{Grid, Point, PointColoring, PointSize, SceneFrame, Vehicle};

use super::reader::Log;
use super::record::vector;
use crate::held::HeldScan;
use crate::view;

/// The frame at `t_s`, with a vehicle of `radius_m`.
pub fn frame_at(log: &Log, t_s: f64, radius_m: f64) -> anyhow::Result<SceneFrame> {
    anyhow::ensure!(!log.cycles.is_empty(), "{}: the log has no whole control cycle", log.path.display());
    let i = log.cycle_at(t_s);
    let c = &log.cycles[i];
    let state = c.state;
    let mut frame = SceneFrame {
        time_s: state.time_s as f32,
        point_coloring: PointColoring::Height { z_min_m: 0.0, z_max_m: 3.0 },
        point_size: PointSize::Pixels(3.0),
        path: log.cycles[..=i].iter().step_by(5).map(|c| c.state.position_m).chain([state.position_m]).collect(),
        vehicle: Some(Vehicle { position: state.position_m, attitude: state.attitude, radius_m }),
        grid: Some(Grid { half_extent_m: 30.0, spacing_m: 1.0 }),
        ..Default::default()
    };
    frame.arrows =
        view::arrows(state.position_m, vector(&c.input.v_in), state.velocity_mps, vector(&c.reference.v_ref));
    if let Some((_, scan)) = log.scan_at(state.time_s)? {
        let mut held = HeldScan::default();
        held.replace(&scan);
        frame.points = held
            .points()
            .iter()
            .map(|p| Point {
                position: [p.position_m.x as f32, p.position_m.y as f32, p.position_m.z as f32],
                value: 0.0,
            })
            .collect();
        if let Some((_, config)) = log.configs.iter().rev().find(|(at, _)| *at <= state.time_s).or(log.configs.first())
        {
            let mut points: Vec<ObstaclePoint> = Vec::new();
            held.offsets_into(&state, &mut points);
            let command = c.input.assist_command();
            let mut assist = assist::build_avoidance(config.clone())?;
            let out = assist.step(&AssistInput { command, vehicle_velocity_mps: state.velocity_mps, points: &points });
            frame.shells = out.shells.iter().map(|s| view::shell_geometry(s, state.position_m)).collect();
        }
    }
    if let Some((_, voxels)) = log.maps.iter().rev().find(|(at, _)| *at <= state.time_s) {
        frame.voxels = voxels
            .iter()
            .map(|(c, edge)| render::scene::Voxel {
                center: [c.x as f32, c.y as f32, c.z as f32],
                size_m: *edge as f32,
            })
            .collect();
    }
    Ok(frame)
}
