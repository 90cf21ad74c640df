"""Decodes every message of a groundstation MCAP log with readers no one here wrote.

The `mcap` package reads the file (summary, chunks, CRCs); `mcap-protobuf-support` decodes the
protobuf topics against the schemas in the file (Foxglove's well-known ones, checked against
`foxglove-schemas-protobuf`); JSON topics go through `json.loads` and are validated against the
JSON schema their channel carries with the `jsonschema` package. Prints one JSON object with the
message count per topic; exits non-zero on the first error.

Usage: python read_log.py LOG.mcap
"""

import json
import sys

import jsonschema

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from foxglove_schemas_protobuf import (
    CompressedVideo_pb2,
    FrameTransforms_pb2,
    PointCloud_pb2,
    PoseInFrame_pb2,
    SceneUpdate_pb2,
)

WELL_KNOWN = {
    "foxglove.CompressedVideo": CompressedVideo_pb2.CompressedVideo,
    "foxglove.FrameTransforms": FrameTransforms_pb2.FrameTransforms,
    "foxglove.PointCloud": PointCloud_pb2.PointCloud,
    "foxglove.PoseInFrame": PoseInFrame_pb2.PoseInFrame,
    "foxglove.SceneUpdate": SceneUpdate_pb2.SceneUpdate,
}


def main(path):
    counts = {}
    validators = {}
    factory = DecoderFactory()
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            raise SystemExit(f"{path}: no summary")
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "protobuf":
                decoder = factory.decoder_for(channel.message_encoding, schema)
                decoded = decoder(message.data)
                # The same bytes must parse as the published well-known schema too.
                reference = WELL_KNOWN[schema.name]()
                reference.ParseFromString(message.data)
                if schema.name == "foxglove.PointCloud" and len(reference.data) != reference.point_stride * (
                    len(reference.data) // max(reference.point_stride, 1)
                ):
                    raise SystemExit(f"{channel.topic}: data is not a whole number of points")
                del decoded
            elif channel.message_encoding == "json":
                if schema is None or schema.encoding != "jsonschema":
                    raise SystemExit(f"{channel.topic}: a JSON channel without a JSON schema")
                if schema.id not in validators:
                    document = json.loads(schema.data)
                    jsonschema.Draft7Validator.check_schema(document)
                    validators[schema.id] = jsonschema.Draft7Validator(document)
                errors = list(validators[schema.id].iter_errors(json.loads(message.data)))
                if errors:
                    raise SystemExit(f"{channel.topic} at {message.log_time} ns: {errors[0].message}")
            else:
                raise SystemExit(f"{channel.topic}: unexpected encoding {channel.message_encoding}")
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    print(json.dumps(counts, sort_keys=True))


if __name__ == "__main__":
    main(sys.argv[1])
