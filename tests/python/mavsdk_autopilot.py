"""MAVSDK-Python (4.x) as the autopilot side of a flight with our console.

The vehicle is MAVSDK's own server plugins: ActionServer answers arm, take-off, land and mode
changes; TelemetryServer publishes position, attitude, landed state, battery and a distance
sensor; MavlinkDirectServer decodes everything the console sends. A kinematic body stands in
for the airframe: it climbs to the take-off altitude the command asked for, follows velocity
setpoints while in OFFBOARD and descends when told to land.

usage: mavsdk_autopilot.py GCS_PORT OUT.json SECONDS

It sends to 127.0.0.1:GCS_PORT (where the console listens with udpin), runs for SECONDS (or
until landed and disarmed after a flight), and writes what it received as JSON.
"""

import json
import math
import sys
import threading
import time

from mavsdk.component_type import ComponentType
from mavsdk.mavsdk import Configuration, Mavsdk
from mavsdk.plugins.action_server.action_server import ActionServer, AllowableFlightModes, FlightMode
from mavsdk.plugins.mavlink_direct_server.mavlink_direct_server import MavlinkDirectServer
from mavsdk.plugins.telemetry_server import telemetry_server as ts

port, out_path, seconds = int(sys.argv[1]), sys.argv[2], float(sys.argv[3])
HOME_LAT, HOME_LON, HOME_AMSL = 47.397742, 8.545594, 488.0

config = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
mavsdk = Mavsdk(config)
result = mavsdk.add_any_connection(f"udpout://127.0.0.1:{port}")
server = mavsdk.server_component()
action = ActionServer(server)
telemetry = ts.TelemetryServer(server)
direct = MavlinkDirectServer(server)

lock = threading.Lock()
seen = {
    "connection": int(result),
    "setpoints": [],
    "commands": [],
    "arm": [],
    "takeoff": 0,
    "land": 0,
    "modes": [],
    "gcs_heartbeats": 0,
    "problems": [],
}
body = {"n": 0.0, "e": 0.0, "d": 0.0, "vn": 0.0, "ve": 0.0, "vd": 0.0, "task": "ground", "target_h": None,
        "armed": False, "offboard": False, "flew": False}


def problem(text):
    with lock:
        if text not in seen["problems"]:
            seen["problems"].append(text)


def on_setpoint(message, _):
    f = json.loads(message.fields_json)
    with lock:
        seen["setpoints"].append({"t": time.time(), "vx": f["vx"], "vy": f["vy"], "vz": f["vz"],
                                  "yaw_rate": f["yaw_rate"], "type_mask": f["type_mask"],
                                  "frame": f["coordinate_frame"], "target_system": f["target_system"],
                                  "target_component": f["target_component"], "source": message.system_id})
        if f["type_mask"] != 1479 or f["coordinate_frame"] != 1:
            problem(f"setpoint type_mask {f['type_mask']} frame {f['coordinate_frame']}")
        if body["offboard"]:
            body["vn"], body["ve"], body["vd"] = f["vx"], f["vy"], f["vz"]


def on_command(message, _):
    f = json.loads(message.fields_json)
    with lock:
        seen["commands"].append({"command": f["command"], "param1": f["param1"], "param2": f["param2"],
                                 "param7": f["param7"], "confirmation": f["confirmation"]})
        if f["command"] == 22 and math.isfinite(f["param7"]):  # MAV_CMD_NAV_TAKEOFF, altitude AMSL
            body["target_h"] = f["param7"] - HOME_AMSL
        if f["command"] == 21 and body["task"] != "land":  # MAV_CMD_NAV_LAND
            # MAVSDK's ActionServer answers it; the body stands in for PX4's AUTO.LAND.
            seen["land"] += 1
            body["task"] = "land"
            body["offboard"] = False


def on_heartbeat(message, _):
    f = json.loads(message.fields_json)
    if f.get("type") == 6:  # MAV_TYPE_GCS
        with lock:
            seen["gcs_heartbeats"] += 1


def on_arm(result, arm, _):
    with lock:
        seen["arm"].append({"arm": arm.arm, "force": arm.force, "result": int(result)})
        body["armed"] = arm.arm
        if not arm.arm and arm.force and body["task"] != "ground":
            body["task"] = "falling"


def on_takeoff(result, value, _):
    with lock:
        seen["takeoff"] += 1
        body["task"] = "takeoff"
        body["flew"] = True


def on_land(result, value, _):
    with lock:
        if body["task"] != "land":
            seen["land"] += 1
        body["task"] = "land"
        body["offboard"] = False


def on_mode(result, mode, _):
    with lock:
        seen["modes"].append(int(mode))
        body["offboard"] = mode == FlightMode.OFFBOARD
        if body["offboard"]:
            body["task"] = "offboard"


subscriptions = [
    direct.subscribe_message("SET_POSITION_TARGET_LOCAL_NED", on_setpoint),
    direct.subscribe_message("COMMAND_LONG", on_command),
    direct.subscribe_message("HEARTBEAT", on_heartbeat),
    action.subscribe_arm_disarm(on_arm),
    action.subscribe_takeoff(on_takeoff),
    action.subscribe_land(on_land),
    action.subscribe_flight_mode_change(on_mode),
]
action.set_armable(True, True)
action.set_disarmable(True, True)
action.set_allow_takeoff(True)
action.set_allowable_flight_modes(AllowableFlightModes(True, True, True, True, True, True, True))
telemetry.publish_home(ts.Position(HOME_LAT, HOME_LON, HOME_AMSL, 0.0))

start = time.time()
last = start
while time.time() - start < seconds:
    time.sleep(0.02)
    now = time.time()
    dt, last = now - last, now
    with lock:
        b = dict(body)
    h = -b["d"]
    if b["task"] == "takeoff":
        target = b["target_h"] if b["target_h"] is not None else 2.5
        b["vn"], b["ve"], b["vd"] = 0.0, 0.0, -min(1.0, max(0.1, target - h))
        if h >= target - 0.02:
            b["vd"] = 0.0
    elif b["task"] == "land":
        b["vn"], b["ve"], b["vd"] = 0.0, 0.0, 0.5
    elif b["task"] == "falling":
        b["vd"] = min(b["vd"] + 9.81 * dt, 5.0)
    elif b["task"] == "ground" or not b["armed"]:
        b["vn"], b["ve"], b["vd"] = 0.0, 0.0, 0.0 if b["task"] != "falling" else b["vd"]
    b["n"] += b["vn"] * dt
    b["e"] += b["ve"] * dt
    b["d"] = min(0.0, b["d"] + b["vd"] * dt)
    landed = b["d"] >= 0.0
    if landed and b["task"] in ("land", "falling"):
        b["task"], b["vn"], b["ve"], b["vd"] = "ground", 0.0, 0.0, 0.0
        if b["armed"]:
            b["armed"] = False
            action.set_armed_state(False)
    with lock:
        body.update(b)
    telemetry.publish_position_velocity_ned(
        ts.PositionVelocityNed(ts.PositionNed(b["n"], b["e"], b["d"]), ts.VelocityNed(b["vn"], b["ve"], b["vd"])))
    telemetry.publish_position(
        ts.Position(HOME_LAT + b["n"] / 111320.0, HOME_LON, HOME_AMSL - b["d"], -b["d"]),
        ts.VelocityNed(b["vn"], b["ve"], b["vd"]), ts.Heading(0.0))
    telemetry.publish_attitude(ts.EulerAngle(0.0, 0.0, 0.0, int(now * 1e6)), ts.AngularVelocityBody(0.0, 0.0, 0.0))
    state = ts.LandedState.ON_GROUND if landed else (
        ts.LandedState.TAKING_OFF if b["task"] == "takeoff" else
        ts.LandedState.LANDING if b["task"] == "land" else ts.LandedState.IN_AIR)
    telemetry.publish_extended_sys_state(ts.VtolState.UNDEFINED, state)
    telemetry.publish_distance_sensor(ts.DistanceSensor(0.2, 10.0, 4.0 - b["n"]))
    if b["flew"] and landed and not b["armed"] and b["task"] == "ground":
        break

with lock:
    seen["final"] = {k: body[k] for k in ("n", "e", "d", "armed", "task")}
    with open(out_path, "w") as f:
        json.dump(seen, f)
print(json.dumps({k: (len(v) if isinstance(v, list) else v) for k, v in seen.items()}), flush=True)
