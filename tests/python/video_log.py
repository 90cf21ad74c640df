"""Decodes every frame of a groundstation log's `/camera/front` with PyAV (FFmpeg's H.264
decoder, from the `av` wheel), after reading the messages with the `mcap` package and parsing
them as `foxglove.CompressedVideo` with `foxglove-schemas-protobuf`.

Checks what Foxglove's video player needs: format `h264`, one access unit per message in Annex B
(each decodes to exactly one picture), the first message a keyframe with its SPS, timestamps
that do not go backwards. Prints one JSON object (frame count, picture size, keyframes, the
first and last times); exits non-zero on the first failure.

Usage: python video_log.py LOG.mcap
"""

import json
import sys

import av
from foxglove_schemas_protobuf import CompressedVideo_pb2
from mcap.reader import make_reader

TOPIC = "/camera/front"


def nal_types(data):
    types = set()
    i = 0
    while i + 3 < len(data):
        if data[i] == 0 and data[i + 1] == 0 and data[i + 2] == 1:
            types.add(data[i + 3] & 0x1F)
            i += 3
        else:
            i += 1
    return types


def main(path):
    codec = av.CodecContext.create("h264", "r")
    # One thread: FFmpeg's frame threads hold pictures back, and each message must give its own.
    codec.thread_count = 1
    frames, keyframes, sizes, times = 0, 0, set(), []
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, message in reader.iter_messages(topics=[TOPIC]):
            if schema.name != "foxglove.CompressedVideo":
                raise SystemExit(f"{TOPIC}: schema {schema.name}")
            video = CompressedVideo_pb2.CompressedVideo()
            video.ParseFromString(message.data)
            if video.format != "h264":
                raise SystemExit(f"{TOPIC}: format {video.format!r}")
            types = nal_types(video.data)
            if frames == 0 and not {5, 7, 8} <= types:
                raise SystemExit(f"{TOPIC}: the first message is not a keyframe with SPS and PPS: {sorted(types)}")
            if 5 in types:
                keyframes += 1
                if 7 not in types:
                    raise SystemExit(f"{TOPIC} message {frames}: a keyframe without its SPS")
            t = video.timestamp.seconds + video.timestamp.nanos * 1e-9
            if times and t < times[-1]:
                raise SystemExit(f"{TOPIC} message {frames}: time {t} before {times[-1]}")
            times.append(t)
            pictures = codec.decode(av.Packet(video.data))
            if len(pictures) != 1:
                raise SystemExit(f"{TOPIC} message {frames}: {len(pictures)} pictures, expected one")
            sizes.add((pictures[0].width, pictures[0].height))
            frames += 1
    if frames == 0:
        raise SystemExit(f"{path}: no {TOPIC} messages")
    print(json.dumps({"frames": frames, "keyframes": keyframes, "sizes": sorted(sizes), "first_s": times[0], "last_s": times[-1]}))


if __name__ == "__main__":
    main(sys.argv[1])
