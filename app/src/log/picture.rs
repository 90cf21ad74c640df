//! A log's 3-D view at one time, as the renderer draws it (`groundstation render LOG.mcap --at
//! T`): the newest cloud by then in the world, the occupied map logged by then, the path so far,
//! the vehicle, the `V_in` / `v_r` / `V_ref` arrows, and the SEPF shells, which come from
//! deciding that cycle again in a flight cycle with the settings in force (on that cloud); and
//! the camera's picture at that time, decoded from the IDR before it ([`camera_at`]), set into
//! the picture's corner ([`inset`]).

use render::scene::SceneFrame;

use super::reader::Log;
use super::whatif::cycle_for;
use crate::flight::record::vector;
use crate::flight::PilotDemand;
use crate::view;

/// The camera's picture shown at `t_s`: the units from the newest IDR at or before it up to it,
/// decoded; with the log time of the last. `None` for a log without video by then.
pub fn camera_at(log: &Log, t_s: f64) -> anyhow::Result<Option<(f64, link::video::Picture)>> {
    let t_ns = super::convert::nanos(t_s);
    let Some(mut cursor) = log.video_cursor_at(t_ns)? else { return Ok(None) };
    let mut decoder = link::video::decode::H264Decoder::new()?;
    let mut shown = None;
    for (at, unit) in cursor.video_until(t_ns)? {
        if let Some(picture) = decoder.decode(&unit, None)? {
            shown = Some((super::convert::seconds(at), picture));
        }
    }
    Ok(shown)
}

/// Sets `picture` into the top-right corner of `image`, a third of its width, framed.
pub fn inset(image: &mut image::RgbaImage, picture: &link::video::Picture) -> anyhow::Result<()> {
    let camera = image::RgbaImage::from_raw(picture.width, picture.height, picture.rgba.clone()).ok_or_else(|| {
        anyhow::anyhow!("a camera picture of {} x {} with {} bytes", picture.width, picture.height, picture.rgba.len())
    })?;
    let width = (image.width() / 3).max(1);
    let height = (u64::from(width) * u64::from(picture.height) / u64::from(picture.width.max(1))).max(1) as u32;
    let scaled = image::imageops::resize(&camera, width, height, image::imageops::FilterType::Triangle);
    let (x, y) = (i64::from(image.width() - width) - 12, 12);
    let border = image::RgbaImage::from_pixel(width + 4, height + 4, image::Rgba([230, 230, 230, 255]));
    image::imageops::overlay(image, &border, x - 2, y - 2);
    image::imageops::overlay(image, &scaled, x, y);
    Ok(())
}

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
            let decided = cycle.decide(&state, c.reference.ranges(), &PilotDemand::logged(&c.input, &c.reference));
            frame.shells = decided.output.shells.iter().map(|s| view::shell_geometry(s, state.position_m)).collect();
        }
        frame.points = view::points(scan.points.iter().map(|p| scan.world_point(p)), 0.0).collect();
    }
    if let Some((_, cubes)) = log.maps.iter().rev().find(|(at, _)| *at <= state.time_s) {
        frame.voxels = view::map_voxels(cubes);
    }
    Ok(frame)
}
