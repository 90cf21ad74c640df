"""pymavlink as a ground station against `groundstation emulate-mavlink`: heartbeat, streams,
arm, take off, the autopilot's external-control mode with velocity setpoints, OBSTACLE_DISTANCE,
land. Prints one JSON object of what it saw; exits non-zero naming the first step that failed.

usage: mavlink_gcs.py HOST:PORT px4|ardupilot [SIGNING_PASSPHRASE]

With a passphrase, pymavlink signs what it sends (MAVLink 2 signing) with its SHA-256 as the
key, as MAVProxy's `signing setup` derives it, and refuses unsigned packets.
"""

import hashlib
import json
import os
import sys
import time

# MAVLink 2 throughout (pymavlink's MAVLink 1 module reads MAVLink 2 frames but cannot sign).
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

address, autopilot = sys.argv[1], sys.argv[2]
m = mavutil.mavlink_connection(f"udpout:{address}", source_system=250, source_component=190, dialect="ardupilotmega")
mav = mavutil.mavlink
if len(sys.argv) > 3:
    key = hashlib.sha256(sys.argv[3].encode("utf-8")).digest()
    m.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None)
seen = {"statustext": [], "acks": {}}


def fail(step):
    print(json.dumps(seen), flush=True)
    sys.exit(f"step failed: {step}")


def gcs_heartbeat():
    m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)


def pump(seconds, setpoint=None):
    """Reads for `seconds`, keeping the latest of each message; streams a setpoint at 20 Hz."""
    end = time.time() + seconds
    next_sp = 0.0
    while time.time() < end:
        now = time.time()
        if setpoint is not None and now >= next_sp:
            vx, vy, vz = setpoint
            m.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 1479, 0, 0, 0, vx, vy, vz, 0, 0, 0, 0, 0)
            next_sp = now + 0.05
        msg = m.recv_match(blocking=True, timeout=0.02)
        if msg is None:
            continue
        t = msg.get_type()
        if t == "STATUSTEXT":
            seen["statustext"].append(msg.text)
        elif t == "COMMAND_ACK":
            seen["acks"][str(msg.command)] = msg.result
        latest[t] = msg


def command(cmd, params, what, setpoint=None):
    seen["acks"].pop(str(cmd), None)
    m.mav.command_long_send(1, 1, cmd, 0, *params)
    for _ in range(40):
        pump(0.05, setpoint)
        if str(cmd) in seen["acks"]:
            break
    result = seen["acks"].get(str(cmd))
    if result != mav.MAV_RESULT_ACCEPTED:
        fail(f"{what}: result {result}")


latest = {}
gcs_heartbeat()
hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
if hb is None:
    fail("no HEARTBEAT")
seen["autopilot"] = hb.autopilot
seen["signed"] = hb.get_signed()
seen["type"] = hb.type
seen["system"] = m.target_system
for msg_id, us in [(32, 20000), (330, 50000), (245, 200000)]:
    command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, [msg_id, us, 0, 0, 0, 0, 0], f"interval {msg_id}")
pump(0.5)
if "LOCAL_POSITION_NED" not in latest:
    fail("no LOCAL_POSITION_NED after asking for it")
if autopilot == "ardupilot":
    command(mav.MAV_CMD_DO_SET_MODE, [1, 4, 0, 0, 0, 0, 0], "GUIDED")
command(mav.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0], "arm")
altitude = 488.0 + 1.5 if autopilot == "px4" else 1.5
command(mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, float("nan"), float("nan"), float("nan"), altitude], "take-off")
pump(3.0)
seen["takeoff_z"] = latest["LOCAL_POSITION_NED"].z
if seen["takeoff_z"] > -1.3:
    fail(f"take-off reached z = {seen['takeoff_z']}")
x0 = latest["LOCAL_POSITION_NED"].x
if autopilot == "px4":
    pump(1.2, (0.0, 0.0, 0.0))  # PX4 wants the setpoints streaming before OFFBOARD
    command(mav.MAV_CMD_DO_SET_MODE, [1, 6, 0, 0, 0, 0, 0], "OFFBOARD", (0.0, 0.0, 0.0))
pump(3.0, (1.0, 0.0, 0.0))
seen["flown_m"] = latest["LOCAL_POSITION_NED"].x - x0
od = latest.get("OBSTACLE_DISTANCE")
if od is None:
    fail("no OBSTACLE_DISTANCE")
seen["obstacle"] = {"frame": od.frame, "increment_f": od.increment_f, "bins": len(od.distances),
                    "max_distance": od.max_distance, "ahead_cm": od.distances[0]}
if autopilot == "px4":
    command(mav.MAV_CMD_NAV_LAND, [0, 0, 0, float("nan"), float("nan"), float("nan"), float("nan")], "land")
else:
    command(mav.MAV_CMD_DO_SET_MODE, [1, 9, 0, 0, 0, 0, 0], "LAND")
for _ in range(100):
    pump(0.1)
    hb = latest.get("HEARTBEAT")
    if hb is not None and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED:
        break
seen["disarmed"] = not latest["HEARTBEAT"].base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
seen["landed_state"] = latest["EXTENDED_SYS_STATE"].landed_state if "EXTENDED_SYS_STATE" in latest else None
print(json.dumps(seen), flush=True)
