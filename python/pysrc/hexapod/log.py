"""MCAP logs written by ``hexapodd`` as numpy arrays per topic (needs the ``mcap`` package)."""

import json
from typing import Dict

import numpy as np


def read(path: str, validate_crcs: bool = True) -> Dict[str, dict]:
    """Read every topic of a log: ``{topic: {"log_time": array of s, field: array}}``.

    JSON topics: numeric and boolean fields become arrays (nested lists become extra
    dimensions); other fields stay lists. Protobuf topics (Foxglove's scene, image, annotation
    and log messages): ``{"log_time", "schema": name, "data": list of bytes}``; decode them
    with the ``protobuf`` package from the schema in the file if needed. With pandas
    installed, ``to_frame(topic_dict)`` makes a DataFrame.
    """
    from mcap.reader import make_reader

    rows: Dict[str, list] = {}
    times: Dict[str, list] = {}
    binary: Dict[str, dict] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=validate_crcs)
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding != "json":
                b = binary.setdefault(channel.topic, {
                    "log_time": [], "schema": schema.name if schema else "", "data": []})
                b["log_time"].append(message.log_time * 1e-9)
                b["data"].append(bytes(message.data))
                continue
            rows.setdefault(channel.topic, []).append(json.loads(message.data))
            times.setdefault(channel.topic, []).append(message.log_time * 1e-9)
    out: Dict[str, dict] = {}
    for topic, b in binary.items():
        b["log_time"] = np.asarray(b["log_time"])
        out[topic] = b
    for topic, docs in rows.items():
        cols: dict = {"log_time": np.asarray(times[topic])}
        for key in docs[0]:
            values = [d.get(key) for d in docs]
            try:
                arr = np.asarray(values, dtype=float)
                cols[key] = arr
            except (TypeError, ValueError):
                cols[key] = values
        out[topic] = cols
    return out


def decode(path: str, topic: str) -> list:
    """Decode every message of a protobuf topic (``/scene/course``, ``/camera/image``,
    ``/camera/annotations``, ``/log``) with the schema stored in the log: a list of
    ``(log_time s, message)``. Needs the ``protobuf`` package."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.reader import make_reader

    out = []
    classes: dict = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=[topic]):
            if channel.message_encoding != "protobuf" or schema is None:
                raise ValueError(f"{path}: {topic} is not a protobuf topic")
            cls = classes.get(schema.id)
            if cls is None:
                pool = descriptor_pool.DescriptorPool()
                for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                    pool.Add(fd)
                cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
                classes[schema.id] = cls
            m = cls()
            m.ParseFromString(message.data)
            out.append((message.log_time * 1e-9, m))
    return out


def to_frame(columns: dict):
    """A pandas DataFrame of one topic's scalar columns (pandas must be installed)."""
    import pandas as pd

    return pd.DataFrame({k: v for k, v in columns.items()
                         if isinstance(v, np.ndarray) and v.ndim == 1})
