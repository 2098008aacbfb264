#!/usr/bin/env python3
"""Check an MCAP log written by hexapodd: it reads back with the `mcap` package with CRCs
validated, every channel has a JSON Schema, and every JSON message is valid against it.

    python3 scripts/check_mcap.py LOG.mcap [--expect-topic /tf ...]

Exits 1 with one line saying what is wrong.
"""
import json
import sys

import jsonschema
from mcap.reader import make_reader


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
            if schema is None or schema.encoding != "jsonschema":
                print(f"{path}: channel {channel.topic} has no JSON Schema", file=sys.stderr)
                return 1
            if channel.message_encoding != "json":
                print(f"{path}: channel {channel.topic} is not JSON", file=sys.stderr)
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
