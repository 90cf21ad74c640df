#!/usr/bin/env python3
"""An independent Foxglove WebSocket client: the protocol (`foxglove.sdk.v1`) spoken with the
Python `websockets` library, the messages decoded with `foxglove-schemas-protobuf` and JSON,
and what arrived checked against the MCAP log of the same run, read with the `mcap` library.

    foxglove_live.py connect URL OUT.json [--topic T ...] [--timeout S] [--stall S]
        Connects (retrying until the server is up), subscribes to the topics and collects every
        message until the server closes the connection; writes what arrived to OUT.json.
        With --stall, the client stops reading after subscribing, for S seconds, then reads on.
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
    k = sub.add_parser("check")
    k.add_argument("got")
    k.add_argument("log")
    k.add_argument("--paced-from", type=float)
    k.add_argument("--speed", type=float, default=1.0)
    args = parser.parse_args()
    if args.command == "connect":
        args.topic = args.topic or DEFAULT_TOPICS
        asyncio.run(collect(args))
    else:
        check(args)


if __name__ == "__main__":
    main()
