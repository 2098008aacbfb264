"""MCAP logs written by ``hexapodd`` as numpy arrays per topic (needs the ``mcap`` package)."""

import json
from typing import Dict

import numpy as np


def read(path: str, validate_crcs: bool = True) -> Dict[str, dict]:
    """Read every JSON topic of a log: ``{topic: {"log_time": array of s, field: array}}``.

    Numeric and boolean fields become arrays (nested lists become extra dimensions); other
    fields stay lists. With pandas installed, ``to_frame(topic_dict)`` makes a DataFrame.
    """
    from mcap.reader import make_reader

    rows: Dict[str, list] = {}
    times: Dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=validate_crcs)
        for _schema, channel, message in reader.iter_messages():
            if channel.message_encoding != "json":
                continue
            rows.setdefault(channel.topic, []).append(json.loads(message.data))
            times.setdefault(channel.topic, []).append(message.log_time * 1e-9)
    out: Dict[str, dict] = {}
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


def to_frame(columns: dict):
    """A pandas DataFrame of one topic's scalar columns (pandas must be installed)."""
    import pandas as pd

    return pd.DataFrame({k: v for k, v in columns.items()
                         if isinstance(v, np.ndarray) and v.ndim == 1})
