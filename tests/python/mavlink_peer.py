"""pymavlink as an independent MAVLink peer for the link's wire format.

    mavlink_peer.py OURS.bin THEIRS.bin

Decodes every packet in OURS.bin (written by the ground station's encoder) and prints them as
JSON, one object per packet with its header and fields; then writes THEIRS.bin: packets an
autopilot would send (a PX4 HEARTBEAT, an OBSTACLE_DISTANCE, a LOCAL_POSITION_NED 1.3 m up and a
downward DISTANCE_SENSOR reading 1.3 m), encoded by pymavlink, for the ground station's decoder
and session.
"""

import json
import sys

from pymavlink.dialects.v20 import ardupilotmega as mavlink


def main():
    ours, theirs = sys.argv[1], sys.argv[2]
    reader = mavlink.MAVLink(None)
    reader.robust_parsing = False
    with open(ours, "rb") as f:
        data = f.read()
    decoded = []
    for message in reader.parse_buffer(data) or []:
        fields = message.to_dict()
        fields["_system"] = message.get_srcSystem()
        fields["_component"] = message.get_srcComponent()
        fields["_sequence"] = message.get_seq()
        decoded.append(fields)
    print(json.dumps(decoded))

    class Sink:
        def __init__(self):
            self.data = b""

        def write(self, data):
            self.data += data

    sink = Sink()
    px4 = mavlink.MAVLink(sink, srcSystem=1, srcComponent=1)
    px4.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                       mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                       6 << 16, mavlink.MAV_STATE_ACTIVE)
    distances = [65535] * 72
    distances[0] = 250
    distances[18] = 1001
    px4.obstacle_distance_send(123456, mavlink.MAV_DISTANCE_SENSOR_LASER, distances, 5, 20, 1000,
                               increment_f=0.0, angle_offset=0.0, frame=mavlink.MAV_FRAME_BODY_FRD)
    px4.local_position_ned_send(1000, 0.0, 0.0, -1.3, 0.0, 0.0, 0.0)
    px4.distance_sensor_send(1000, 10, 800, 130, mavlink.MAV_DISTANCE_SENSOR_LASER, 7,
                             mavlink.MAV_SENSOR_ROTATION_PITCH_270, 0)
    px4.distance_sensor_send(1000, 10, 800, 90, mavlink.MAV_DISTANCE_SENSOR_LASER, 8,
                             mavlink.MAV_SENSOR_ROTATION_PITCH_90, 0)
    with open(theirs, "wb") as f:
        f.write(sink.data)


if __name__ == "__main__":
    main()
