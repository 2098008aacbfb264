#!/usr/bin/env python3
"""Check an MCAP log written by hexapodd: it reads back with the `mcap` package with CRCs
validated, every JSON channel has a JSON Schema and every JSON message is valid against it,
and every protobuf channel has a protobuf schema (a FileDescriptorSet) its messages decode
with (the `protobuf` package).

    python3 scripts/check_mcap.py LOG.mcap [--expect-topic /tf ...]

Exits 1 with one line saying what is wrong.
"""
import json
import sys

import jsonschema
from mcap.reader import make_reader


def protobuf_class(schema):
    """The message class of a protobuf schema (a FileDescriptorSet named by its full type)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def main(argv):
    if not argv:
        print("usage: check_mcap.py LOG.mcap [--expect-topic TOPIC ...]", file=sys.stderr)
        return 2
    path = argv[0]
    expected = [argv[i + 1] for i, a in enumerate(argv) if a == "--expect-topic"]
    counts = {}
    validators = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "protobuf":
                if schema is None or schema.encoding != "protobuf" or not schema.data:
                    print(f"{path}: channel {channel.topic} has no protobuf schema",
                          file=sys.stderr)
                    return 1
                cls = validators.get(("pb", schema.id))
                if cls is None:
                    cls = protobuf_class(schema)
                    validators[("pb", schema.id)] = cls
                m = cls()
                try:
                    m.ParseFromString(message.data)
                except Exception as e:  # noqa: BLE001 - any decode failure is the finding
                    print(f"{path}: {channel.topic} at {message.log_time} ns: {e}",
                          file=sys.stderr)
                    return 1
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                continue
            if schema is None or schema.encoding != "jsonschema":
                print(f"{path}: channel {channel.topic} has no JSON Schema", file=sys.stderr)
                return 1
            if channel.message_encoding != "json":
                print(f"{path}: channel {channel.topic} is neither JSON nor protobuf",
                      file=sys.stderr)
                return 1
            v = validators.get(schema.id)
            if v is None:
                v = jsonschema.Draft202012Validator(json.loads(schema.data))
                validators[schema.id] = v
            doc = json.loads(message.data)
            errors = sorted(v.iter_errors(doc), key=lambda e: e.path)
            if errors:
                print(f"{path}: {channel.topic} at {message.log_time} ns: {errors[0].message}",
                      file=sys.stderr)
                return 1
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    for t in expected:
        if counts.get(t, 0) == 0:
            print(f"{path}: no messages on {t}", file=sys.stderr)
            return 1
    print(f"{path}: {sum(counts.values())} messages valid: "
          + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
