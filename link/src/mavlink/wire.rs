//! Messages on the wire, through the `mavlink` crate (dialect `ardupilotmega`, which includes
//! `common`): what the link sends, built from our types, and what it reads, turned into them.
//! Frames are converted here and only here, by [`super::frame`].

use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag, MavState, MavType, PositionTargetTypemask,
    COMMAND_LONG_DATA, HEARTBEAT_DATA, OBSTACLE_DISTANCE_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mavlink::{MavHeader, MavlinkVersion};
use nalgebra::Vector3;

use crate::mavlink::frame::{flip_yaw_rate, ned_from_world};
use crate::mavlink::obstacle::{BinFrame, ObstacleDistance};
use crate::mavlink::sequence::Sender;
use crate::mavlink::setpoint::Autopilot;

/// The dialect's generated types, for the link's users (benchmarks, tests) that build packets.
pub use mavlink::dialects::ardupilotmega as dialect;

/// A message of the dialect.
pub type Message = MavMessage;

/// The ground station's system id, as QGroundControl's.
pub const GCS_SYSTEM_ID: u8 = 255;
/// `MAV_COMP_ID_MISSIONPLANNER`, the component id ground stations use.
pub const GCS_COMPONENT_ID: u8 = 190;

/// Velocity and yaw rate only: position, acceleration and yaw ignored (1479).
pub fn velocity_type_mask() -> PositionTargetTypemask {
    PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AY_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE
}

/// Our 1 Hz HEARTBEAT: a ground station, not an autopilot.
pub fn gcs_heartbeat() -> Message {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// `V_ref` (our world frame) and a yaw rate (ours, counter-clockwise) as a local-NED velocity
/// setpoint for `target`.
pub fn velocity_setpoint(target: Sender, time_boot_ms: u32, velocity_mps: &Vector3<f64>, yaw_rate_rps: f64) -> Message {
    let [vx, vy, vz] = ned_from_world(velocity_mps);
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        vx,
        vy,
        vz,
        yaw_rate: flip_yaw_rate(yaw_rate_rps) as f32,
        type_mask: velocity_type_mask(),
        target_system: target.system,
        target_component: target.component,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

/// `COMMAND_LONG` `command` with its seven parameters.
pub fn command_long(target: Sender, command: MavCmd, params: [f32; 7], confirmation: u8) -> Message {
    let [param1, param2, param3, param4, param5, param6, param7] = params;
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        command,
        target_system: target.system,
        target_component: target.component,
        confirmation,
    })
}

/// `MAV_CMD_SET_MESSAGE_INTERVAL` for message `id` every `interval_s`.
pub fn message_interval(target: Sender, id: u32, interval_s: f64, confirmation: u8) -> Message {
    let mut params = [0.0f32; 7];
    params[0] = id as f32;
    params[1] = (interval_s * 1e6) as f32;
    command_long(target, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, params, confirmation)
}

/// The autopilot a HEARTBEAT comes from, or `None` for ground stations, companions and other
/// components that are not a flight controller. A heartbeat that names no autopilot
/// (`MAV_AUTOPILOT_GENERIC`, as MAVSDK's server components send) is flown as `generic_as`,
/// when the pilot said how.
pub fn autopilot_or(heartbeat: &HEARTBEAT_DATA, generic_as: Option<Autopilot>) -> Option<Autopilot> {
    if matches!(heartbeat.mavtype, MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER) {
        return None;
    }
    match heartbeat.autopilot {
        MavAutopilot::MAV_AUTOPILOT_PX4 => Some(Autopilot::Px4),
        MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Some(Autopilot::ArduPilot),
        MavAutopilot::MAV_AUTOPILOT_GENERIC => generic_as,
        _ => None,
    }
}

/// [`autopilot_or`] with no rule for generic autopilots.
pub fn autopilot(heartbeat: &HEARTBEAT_DATA) -> Option<Autopilot> {
    autopilot_or(heartbeat, None)
}

/// `OBSTACLE_DISTANCE` as [`ObstacleDistance`].
pub fn obstacle_distance(m: &OBSTACLE_DISTANCE_DATA) -> ObstacleDistance {
    ObstacleDistance {
        distances_cm: m.distances,
        min_distance_cm: m.min_distance,
        max_distance_cm: m.max_distance,
        increment_deg: m.increment,
        increment_f_deg: m.increment_f,
        angle_offset_deg: m.angle_offset,
        frame: if m.frame == MavFrame::MAV_FRAME_BODY_FRD { BinFrame::Body } else { BinFrame::North },
    }
}

/// One message as a MAVLink 2 packet from the ground station.
pub fn encode(sequence: u8, message: &Message) -> Vec<u8> {
    encode_from(Sender { system: GCS_SYSTEM_ID, component: GCS_COMPONENT_ID }, sequence, message)
}

/// One message as a MAVLink 2 packet from `sender`.
pub fn encode_from(sender: Sender, sequence: u8, message: &Message) -> Vec<u8> {
    encode_signed(sender, sequence, message, None)
}

/// MAVLink 2 signing with a 32-byte secret key, as QGroundControl, MAVProxy and pymavlink set it
/// up: every packet out signed on `link_id`, and packets in believed only with a valid signature
/// and a newer timestamp than the last from their stream.
pub fn signing(secret_key: [u8; 32], link_id: u8) -> mavlink::SigningData {
    mavlink::SigningData::from_config(mavlink::SigningConfig::new(secret_key, link_id, true, false))
}

/// One message as a MAVLink 2 packet from `sender`, signed when `signing` is given.
pub fn encode_signed(
    sender: Sender,
    sequence: u8,
    message: &Message,
    signing: Option<&mavlink::SigningData>,
) -> Vec<u8> {
    let header = MavHeader { system_id: u32::from(sender.system), component_id: sender.component, sequence };
    let mut out = Vec::with_capacity(80);
    // Writing into a Vec cannot fail.
    mavlink::write_v2_msg_signed(&mut out, header, message, signing)
        .unwrap_or_else(|e| unreachable!("a Vec takes any packet: {e}"));
    out
}

/// The first packet in `bytes`, with its header.
pub fn decode(bytes: &[u8]) -> Result<(MavHeader, Message), String> {
    let mut reader = mavlink::MavlinkReader::new(bytes);
    reader.read_message::<Message>(MavlinkVersion::V2).map_err(|e| format!("MAVLink packet: {e}"))
}

/// Every packet in `bytes` (a capture, a `.tlog` body without timestamps), in order.
pub fn decode_all(bytes: &[u8]) -> Result<Vec<(MavHeader, Message)>, String> {
    decode_all_signed(bytes, None)
}

/// Every packet in `bytes` that `signing` verifies (all, without signing), in order; a packet
/// unsigned or badly signed is skipped.
pub fn decode_all_signed(
    bytes: &[u8],
    signing: Option<&mavlink::SigningData>,
) -> Result<Vec<(MavHeader, Message)>, String> {
    let mut reader = mavlink::MavlinkReader::new(bytes);
    let mut out = Vec::new();
    loop {
        match reader.read_message_signed::<Message>(MavlinkVersion::V2, signing) {
            Ok(packet) => out.push(packet),
            Err(mavlink::error::MessageReadError::Io(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                return Ok(out)
            }
            Err(e) => return Err(format!("MAVLink packet {}: {e}", out.len() + 1)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PX4: Sender = Sender { system: 1, component: 1 };

    #[test]
    fn signed_packets_verify_and_unsigned_or_forged_ones_do_not() {
        let key = [7u8; 32];
        let (ours, theirs) = (signing(key, 1), signing(key, 2));
        let hb = gcs_heartbeat();
        let signed = encode_signed(PX4, 1, &hb, Some(&ours));
        assert_eq!(signed.len(), encode_from(PX4, 1, &hb).len() + 13, "a 13-byte signature");
        assert_eq!(decode_all_signed(&signed, Some(&theirs)).unwrap().len(), 1);
        assert!(decode_all_signed(&encode_from(PX4, 2, &hb), Some(&theirs)).unwrap().is_empty(), "unsigned");
        let forged = encode_signed(PX4, 3, &hb, Some(&signing([8u8; 32], 1)));
        assert!(decode_all_signed(&forged, Some(&theirs)).unwrap().is_empty(), "another key");
        assert!(decode_all_signed(&signed, Some(&theirs)).unwrap().is_empty(), "a replay: its timestamp is old");
    }

    #[test]
    fn a_velocity_setpoint_is_local_ned_with_only_velocity_and_yaw_rate() {
        let m = velocity_setpoint(PX4, 1234, &Vector3::new(1.0, 0.5, 0.25), 0.3);
        let bytes = encode(7, &m);
        let (header, back) = decode(&bytes).unwrap();
        assert_eq!((header.system_id, header.component_id, header.sequence), (255, 190, 7));
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) = back else { panic!("{back:?}") };
        assert_eq!(s.type_mask.bits(), 1479);
        assert_eq!(s.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
        // North 1, west 0.5 (east -0.5), up 0.25 (down -0.25); counter-clockwise 0.3 is -0.3.
        assert_eq!((s.vx, s.vy, s.vz, s.yaw_rate), (1.0, -0.5, -0.25, -0.3));
        assert_eq!((s.target_system, s.target_component, s.time_boot_ms), (1, 1, 1234));
    }

    #[test]
    fn heartbeats_tell_autopilots_from_ground_stations() {
        let MavMessage::HEARTBEAT(ours) = gcs_heartbeat() else { unreachable!() };
        assert_eq!(autopilot(&ours), None);
        let px4 =
            HEARTBEAT_DATA { mavtype: MavType::MAV_TYPE_QUADROTOR, autopilot: MavAutopilot::MAV_AUTOPILOT_PX4, ..ours };
        assert_eq!(autopilot(&px4), Some(Autopilot::Px4));
        let ardu = HEARTBEAT_DATA { autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, ..px4 };
        assert_eq!(autopilot(&ardu), Some(Autopilot::ArduPilot));
    }

    #[test]
    fn message_intervals_and_obstacle_bins_carry_their_fields() {
        let MavMessage::COMMAND_LONG(c) = message_interval(PX4, 330, 0.1, 0) else { unreachable!() };
        assert_eq!((c.command, c.param1, c.param2), (MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 330.0, 100_000.0));
        let mut bins = OBSTACLE_DISTANCE_DATA {
            frame: MavFrame::MAV_FRAME_BODY_FRD,
            increment: 5,
            max_distance: 1000,
            min_distance: 20,
            ..Default::default()
        };
        bins.distances = [u16::MAX; 72];
        bins.distances[0] = 250;
        let o = obstacle_distance(&bins);
        assert_eq!(o.frame, BinFrame::Body);
        assert_eq!(o.sectors(0.0).unwrap()[0].reading, crate::mavlink::obstacle::Reading::Obstacle(2.5));
        assert!(decode(&[0xfd, 1, 2]).is_err(), "a short packet is an error, not a panic");
    }
}
