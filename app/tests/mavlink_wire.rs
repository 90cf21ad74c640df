//! The MAVLink wire format against pymavlink (`tests/python/mavlink_peer.py`), a MAVLink
//! implementation no one here wrote: it decodes what our encoder sends (HEARTBEAT, a velocity
//! setpoint, commands) field by field, and our decoder reads what it sends as an autopilot
//! (a PX4 HEARTBEAT and OBSTACLE_DISTANCE), and our session takes its downward
//! DISTANCE_SENSOR as the ground and its upward one as the ceiling.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

#[path = "support/python.rs"]
mod python;

use link::mavlink::obstacle::Reading;
use link::mavlink::sequence::Sender;
use link::mavlink::session::{Incoming, Session, SessionConfig};
use link::mavlink::setpoint::Autopilot;
use link::mavlink::wire;
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage};
use nalgebra::Vector3;

#[test]
fn pymavlink_reads_what_we_send_and_we_read_what_it_sends() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("mavlink-wire");
    std::fs::create_dir_all(&dir).unwrap();
    let (ours, theirs) = (dir.join("ours.bin"), dir.join("theirs.bin"));
    let px4 = Sender { system: 1, component: 1 };
    let messages = [
        wire::gcs_heartbeat(),
        wire::velocity_setpoint(px4, 4321, &Vector3::new(1.5, 0.5, -0.25), 0.2),
        wire::command_long(px4, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0),
        wire::message_interval(px4, 330, 0.05, 1),
    ];
    let bytes: Vec<u8> = messages.iter().enumerate().flat_map(|(i, m)| wire::encode(i as u8, m)).collect();
    std::fs::write(&ours, &bytes).unwrap();

    let python = python::python_with_tools();
    let script = format!("{}/../tests/python/mavlink_peer.py", env!("CARGO_MANIFEST_DIR"));
    let out = std::process::Command::new(&python).args([&script]).arg(&ours).arg(&theirs).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let decoded: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(decoded.len(), 4, "{decoded:?}");
    for (i, d) in decoded.iter().enumerate() {
        assert_eq!((d["_system"].as_u64(), d["_component"].as_u64()), (Some(255), Some(190)));
        assert_eq!(d["_sequence"].as_u64(), Some(i as u64));
    }
    assert_eq!(decoded[0]["mavpackettype"], "HEARTBEAT");
    assert_eq!(decoded[0]["type"], 6, "MAV_TYPE_GCS");
    assert_eq!(decoded[0]["autopilot"], 8, "MAV_AUTOPILOT_INVALID");
    let s = &decoded[1];
    assert_eq!(s["mavpackettype"], "SET_POSITION_TARGET_LOCAL_NED");
    assert_eq!((s["type_mask"].as_u64(), s["coordinate_frame"].as_u64()), (Some(1479), Some(1)));
    let f = |k: &str| s[k].as_f64().unwrap();
    // Our north 1.5, west 0.5, down 0.25 (z -0.25 up) as NED: 1.5, -0.5, 0.25; yaw rate flips.
    assert_eq!((f("vx"), f("vy"), f("vz")), (1.5, -0.5, 0.25));
    assert!((f("yaw_rate") + 0.2).abs() < 1e-6);
    assert_eq!((s["target_system"].as_u64(), s["time_boot_ms"].as_u64()), (Some(1), Some(4321)));
    assert_eq!(decoded[2]["command"], 400, "MAV_CMD_COMPONENT_ARM_DISARM");
    assert_eq!(decoded[2]["param1"], 1.0);
    assert_eq!((decoded[3]["command"].as_u64(), decoded[3]["confirmation"].as_u64()), (Some(511), Some(1)));
    assert_eq!((decoded[3]["param1"].as_f64(), decoded[3]["param2"].as_f64()), (Some(330.0), Some(50_000.0)));

    let packets = wire::decode_all(&std::fs::read(&theirs).unwrap()).unwrap();
    assert_eq!(packets.len(), 5);
    let MavMessage::HEARTBEAT(hb) = &packets[0].1 else { panic!("{:?}", packets[0]) };
    assert_eq!(wire::autopilot(hb), Some(Autopilot::Px4));
    assert_eq!(
        link::mavlink::mode::FlightMode::decode(Autopilot::Px4, hb.custom_mode).name(Autopilot::Px4),
        "OFFBOARD"
    );
    assert!(link::mavlink::mode::armed(hb.base_mode.bits()));
    let MavMessage::OBSTACLE_DISTANCE(od) = &packets[1].1 else { panic!("{:?}", packets[1]) };
    let sectors = wire::obstacle_distance(od).sectors(0.0).unwrap();
    assert_eq!(sectors[0].reading, Reading::Obstacle(2.5));
    assert_eq!(sectors[18].reading, Reading::Free(10.0));
    assert_eq!(sectors[1].reading, Reading::Unknown);
    assert_eq!(packets[1].0.system_id, 1);
    // pymavlink's downward DISTANCE_SENSOR is the session's ground, 1.3 m below the centre, and
    // its upward one the ceiling, 0.9 m above.
    let mut session = Session::new(SessionConfig::default());
    let from: std::net::SocketAddr = "127.0.0.1:14580".parse().unwrap();
    for (header, message) in &packets {
        session.receive(0.1, &Incoming { from, header: *header, message: message.clone() });
    }
    assert_eq!(session.ranges(0.1), assist::VerticalRanges { ground_m: Some(1.3), ceiling_m: Some(0.9) });
}
