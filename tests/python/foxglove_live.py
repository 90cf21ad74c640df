#!/usr/bin/env python3
"""An independent Foxglove WebSocket client: the protocol (`foxglove.sdk.v1`) spoken with the
Python `websockets` library, the messages decoded with `foxglove-schemas-protobuf` and JSON,
and what arrived checked against the MCAP log of the same run, read with the `mcap` library.

    foxglove_live.py connect URL OUT.json [--topic T ...] [--timeout S] [--stall S]
        Connects (retrying until the server is up), subscribes to the topics and collects every
        message until the server closes the connection; writes what arrived to OUT.json.
        With --stall, the client stops reading after subscribing, for S seconds, then reads on.
        URL `-`: the URL is read from the first line of standard input, so a test can start the
        client (and pay for its imports) before the flight it watches.
    foxglove_live.py playback URL
        Against `replay LOG --foxglove`: the server offers playback control over the log's time
        range; the client pauses it, seeks to the middle and plays at 2x, and checks the states
        that come back and that `/tf` then streams from the seek at about twice real time.
        Prints a JSON summary.
    foxglove_live.py check OUT.json LOG.mcap [--paced-from UNIX_S --speed X]
        Checks each topic: the messages that arrived are the log's messages in the span the
        client was connected for, the same count, the same bytes and the same decoded values.
        Prints a JSON summary (counts, and with --paced-from the latency from each cycle's start
        to its /tf message arriving).
"""

import argparse
import asyncio
import base64
import json
import struct
import sys
import time

import websockets
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader

SUBPROTOCOL = "foxglove.sdk.v1"
DEFAULT_TOPICS = ["/tf", "/sensor/points", "/assist/arrows", "/cmd/reference"]
PROTOBUF = {
    "foxglove.FrameTransforms": FrameTransforms,
    "foxglove.PointCloud": PointCloud,
    "foxglove.SceneUpdate": SceneUpdate,
}
OP_MESSAGE_DATA = 1
OP_TIME = 2
OP_PLAYBACK_STATE = 5
OP_PLAYBACK_CONTROL_REQUEST = 3
PLAY, PAUSE = 0, 1
PLAYING, PAUSED = 0, 1


async def connect(url, retry_until):
    while True:
        try:
            return await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=2)
        except (OSError, websockets.InvalidHandshake, asyncio.TimeoutError):
            if time.monotonic() > retry_until:
                raise
            await asyncio.sleep(0.05)


async def collect(args):
    deadline = time.monotonic() + args.timeout
    ws = await connect(args.url, deadline)
    if ws.subprotocol != SUBPROTOCOL:
        sys.exit(f"the server chose subprotocol {ws.subprotocol!r}, not {SUBPROTOCOL}")
    info, channels, subscriptions = None, {}, {}
    received = {topic: [] for topic in args.topic}
    times, statuses = [], []
    stalled = args.stall is None
    try:
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                sys.exit(f"the server did not close the connection within {args.timeout} s")
            try:
                frame = await asyncio.wait_for(ws.recv(), remaining)
            except websockets.ConnectionClosedOK:
                break
            arrived = time.time()
            if isinstance(frame, str):
                message = json.loads(frame)
                op = message["op"]
                if op == "serverInfo":
                    info = message
                elif op == "advertise":
                    wanted = []
                    for channel in message["channels"]:
                        channels[channel["id"]] = channel
                        if channel["topic"] in received:
                            sub = len(subscriptions) + 1
                            subscriptions[sub] = channel
                            wanted.append({"id": sub, "channelId": channel["id"]})
                    if wanted:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
                    if not stalled:
                        # A client that stops reading: the server must drop, not wait.
                        stalled = True
                        await asyncio.sleep(args.stall)
                elif op == "status":
                    statuses.append(message)
            else:
                if frame[0] == OP_MESSAGE_DATA:
                    sub, log_time = struct.unpack_from("<IQ", frame, 1)
                    channel = subscriptions[sub]
                    payload = frame[13:]
                    received[channel["topic"]].append([log_time, base64.b64encode(payload).decode(), arrived])
                elif frame[0] == OP_TIME:
                    (stamp,) = struct.unpack_from("<Q", frame, 1)
                    times.append(stamp)
    finally:
        await ws.close()
    if info is None:
        sys.exit("no serverInfo came")
    advertised = {c["topic"]: c for c in channels.values()}
    with open(args.out, "w") as f:
        json.dump({"server": info, "channels": advertised, "received": received, "times": times,
                   "statuses": statuses}, f)


def playback_request(command, speed, seek_ns, request_id):
    rid = request_id.encode()
    return (struct.pack("<BBfB", OP_PLAYBACK_CONTROL_REQUEST, command, speed, seek_ns is not None)
            + struct.pack("<QI", seek_ns or 0, len(rid)) + rid)


def parse_playback_state(frame):
    status, current, speed, did_seek, n = struct.unpack_from("<BQfBI", frame, 1)
    rid = frame[19:19 + n].decode()
    return {"status": status, "time_ns": current, "speed": speed, "did_seek": bool(did_seek), "request_id": rid}


async def playback(args):
    deadline = time.monotonic() + args.timeout
    ws = await connect(args.url, deadline)
    info, tf_channel, states = None, None, []
    tf = []  # (log time, arrival)
    phase, seek_ns = "start", None
    summary = {}

    async def next_frame():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            sys.exit(f"playback: timed out in phase {phase}: {summary} states {states}")
        return await asyncio.wait_for(ws.recv(), remaining)

    while True:
        frame = await next_frame()
        now = time.monotonic()
        if isinstance(frame, str):
            message = json.loads(frame)
            if message["op"] == "serverInfo":
                info = message
                caps = info.get("capabilities", [])
                if "playbackControl" not in caps:
                    sys.exit(f"no playbackControl capability: {caps}")
                start, end = info["dataStartTime"], info["dataEndTime"]
                start_ns = start["sec"] * 10**9 + start["nsec"]
                end_ns = end["sec"] * 10**9 + end["nsec"]
                summary["range_ns"] = [start_ns, end_ns]
            elif message["op"] == "advertise":
                for channel in message["channels"]:
                    if channel["topic"] == "/tf":
                        tf_channel = channel["id"]
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": tf_channel}]}))
                        await ws.send(playback_request(PAUSE, 1.0, None, "pause"))
                        phase = "pausing"
        elif frame[0] == OP_PLAYBACK_STATE:
            state = parse_playback_state(frame)
            states.append(state)
            if state["request_id"] == "pause":
                if state["status"] != PAUSED:
                    sys.exit(f"pause answered {state}")
                seek_ns = (summary["range_ns"][0] + summary["range_ns"][1]) // 2
                await ws.send(playback_request(PLAY, 2.0, seek_ns, "seek"))
                phase = "seeking"
            elif state["request_id"] == "seek":
                if state["status"] != PLAYING or not state["did_seek"] or state["time_ns"] != seek_ns \
                        or abs(state["speed"] - 2.0) > 1e-6:
                    sys.exit(f"seek-and-play answered {state}")
                phase = "playing"
                tf.clear()
        elif frame[0] == OP_MESSAGE_DATA and phase == "playing":
            (log_time,) = struct.unpack_from("<Q", frame, 5)
            # The answer comes on the control queue, ahead of data queued before the seek.
            if not tf and log_time < seek_ns:
                summary["stale_after_answer"] = summary.get("stale_after_answer", 0) + 1
                continue
            tf.append((log_time, now))
            if tf[-1][1] - tf[0][1] > 2.0:
                break
    await ws.close()
    first, last = tf[0], tf[-1]
    summary["first_after_seek_ns"] = first[0] - seek_ns
    summary["rate"] = (last[0] - first[0]) / 1e9 / (last[1] - first[1])
    summary["states"] = len(states)
    if not 0 <= summary["first_after_seek_ns"] < 500_000_000:
        sys.exit(f"after the seek /tf began at {summary['first_after_seek_ns']} ns from it: {summary}")
    if not 1.5 < summary["rate"] < 2.5:
        sys.exit(f"at 2x the log advanced {summary['rate']:.2f} s per second: {summary}")
    print(json.dumps(summary))


def decode(channel, payload):
    if channel["encoding"] == "json":
        return json.loads(payload)
    message = PROTOBUF[channel["schemaName"]]()
    message.ParseFromString(payload)
    return message


def percentile(values, p):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(p / 100 * (len(ordered) - 1))))]


def check(args):
    with open(args.got) as f:
        got = json.load(f)
    assert "Time" in got["server"].get("capabilities", []) or "time" in got["server"].get("capabilities", []), \
        f"the server does not announce the Time capability: {got['server']}"
    logged, schemas = {}, {}
    with open(args.log, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            logged.setdefault(channel.topic, []).append((message.log_time, message.data))
            schemas[channel.topic] = (schema.name, schema.encoding, schema.data, channel.message_encoding)
    summary = {"topics": {}}
    for topic, arrivals in got["received"].items():
        assert arrivals, f"{topic}: nothing arrived"
        channel = got["channels"][topic]
        name, encoding, data, message_encoding = schemas[topic]
        assert channel["schemaName"] == name, f"{topic}: schema {channel['schemaName']} live, {name} in the log"
        assert channel["encoding"] == message_encoding, f"{topic}: encoding {channel['encoding']} vs {message_encoding}"
        live_schema = base64.b64decode(channel["schema"]) if encoding == "protobuf" else channel["schema"].encode()
        assert live_schema == data, f"{topic}: the live schema differs from the log's"
        first, last = arrivals[0][0], arrivals[-1][0]
        expected = [(t, d) for t, d in logged.get(topic, []) if first <= t <= last]
        assert len(expected) == len(arrivals), \
            f"{topic}: {len(arrivals)} arrived, the log has {len(expected)} in [{first}, {last}] ns"
        for (t_log, d_log), (t_live, b64, _) in zip(expected, arrivals):
            d_live = base64.b64decode(b64)
            assert t_log == t_live, f"{topic}: log time {t_live} live, {t_log} in the log"
            assert decode(channel, d_live) == decode(channel, d_log), f"{topic} at {t_live} ns: values differ"
            assert d_live == d_log, f"{topic} at {t_live} ns: bytes differ"
        summary["topics"][topic] = {"arrived": len(arrivals), "logged_in_span": len(expected),
                                    "logged": len(logged.get(topic, [])), "span_ns": [first, last]}
    assert got["times"], "no Time messages"
    assert got["times"] == sorted(got["times"]), "the broadcast time went backwards"
    if args.paced_from is not None:
        latencies = [arrived - (args.paced_from + t / 1e9 / args.speed) for t, _, arrived in got["received"]["/tf"]]
        summary["tf_latency_ms"] = {"p50": percentile(latencies, 50) * 1e3, "p99": percentile(latencies, 99) * 1e3,
                                    "max": max(latencies) * 1e3, "n": len(latencies)}
    print(json.dumps(summary))


def main():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("connect")
    c.add_argument("url")
    c.add_argument("out")
    c.add_argument("--topic", action="append")
    c.add_argument("--timeout", type=float, default=60.0)
    c.add_argument("--stall", type=float)
    p = sub.add_parser("playback")
    p.add_argument("url")
    p.add_argument("--timeout", type=float, default=40.0)
    k = sub.add_parser("check")
    k.add_argument("got")
    k.add_argument("log")
    k.add_argument("--paced-from", type=float)
    k.add_argument("--speed", type=float, default=1.0)
    args = parser.parse_args()
    if args.command == "connect":
        args.topic = args.topic or DEFAULT_TOPICS
        if args.url == "-":
            args.url = sys.stdin.readline().strip()
        asyncio.run(collect(args))
    elif args.command == "playback":
        asyncio.run(playback(args))
    else:
        check(args)


if __name__ == "__main__":
    main()
