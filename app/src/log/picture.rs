//! A log's 3-D view at one time, as the renderer draws it (`groundstation render LOG.mcap --at
//! T`): the newest cloud by then in the world, the occupied map logged by then, the path so far,
//! the vehicle, the `V_in` / `v_r` / `V_ref` arrows, and the SEPF shells, which come from
//! deciding that cycle again in a flight cycle with the settings in force (on that cloud).

use render::scene::SceneFrame;

use super::reader::Log;
use super::whatif::cycle_for;
use crate::flight::record::vector;
use crate::flight::PilotDemand;
use crate::view;

/// The frame at `t_s`, with a vehicle of `radius_m`.
pub fn frame_at(log: &Log, t_s: f64, radius_m: f64) -> anyhow::Result<SceneFrame> {
    anyhow::ensure!(!log.cycles.is_empty(), "{}: the log has no whole control cycle", log.path.display());
    let i = log.cycle_at(t_s);
    let c = &log.cycles[i];
    let state = c.state;
    let mut frame = view::frame(&state, radius_m);
    frame.path = log.cycles[..=i].iter().step_by(5).map(|c| c.state.position_m).chain([state.position_m]).collect();
    frame.arrows =
        view::arrows(state.position_m, vector(&c.input.v_in), state.velocity_mps, vector(&c.reference.v_ref));
    if let Some((_, scan)) = log.scan_at(state.time_s)? {
        let settings = log.configs.iter().rev().find(|(at, _)| *at <= state.time_s).or(log.configs.first());
        if let Some((_, settings)) = settings {
            let mut cycle = cycle_for(settings, &[])?;
            cycle.receive(&scan);
            let decided = cycle.decide(&state, &PilotDemand::logged(&c.input, &c.reference));
            frame.shells = decided.output.shells.iter().map(|s| view::shell_geometry(s, state.position_m)).collect();
        }
        frame.points = view::points(scan.points.iter().map(|p| scan.world_point(p)), 0.0).collect();
    }
    if let Some((_, cubes)) = log.maps.iter().rev().find(|(at, _)| *at <= state.time_s) {
        frame.voxels = view::map_voxels(cubes);
    }
    Ok(frame)
}
