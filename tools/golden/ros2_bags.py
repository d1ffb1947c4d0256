#!/usr/bin/env python3
"""Golden values for truss-ros: every message of the rosbag2 fixtures in ../shared/data/ros2-bags/,
deserialised by the independent Python `rosbags` package (PyPI rosbags==0.11.9; containers read by PyPI
mcap==1.6.0 and Python's sqlite3), dumped as JSON.

    python3 tools/golden/ros2_bags.py [DATA_DIR] > crates/truss-ros/tests/fixtures/ros2_bags_golden.json

The .db3 files carry no message definitions: their types come from rosbags' own ROS 2 typestore, and the
test_msgs types (not in it) from the definitions stored in the MCAP twin of the same bag.
"""
import dataclasses
import json
import math
import sqlite3
import sys
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from mcap.reader import make_reader

BAGS = ["mcap-cdr_test", "sqlite3-cdr_test", "mcap-talker", "sqlite3-talker"]


def plain(v):
    """A deserialised value as JSON: numbers, strings, lists, objects by field name."""
    if isinstance(v, np.ndarray):
        return [plain(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return f
    if isinstance(v, str):
        return v
    if hasattr(v, "__dataclass_fields__"):
        return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)
                if f.name != "__msgtype__" and not f.name.isupper()}  # constants: ROS field names are lowercase
    raise TypeError(f"cannot dump {type(v)}")


def mcap_types(path):
    """Every type defined by the ros2msg schemas of an MCAP file, for rosbags' typestore."""
    types = {}
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    for schema in summary.schemas.values():
        text = schema.data.decode()
        parts = text.split("\n" + "=" * 80 + "\n")
        types.update(get_types_from_msg(parts[0], schema.name))
        for part in parts[1:]:
            head, _, body = part.partition("\n")
            name = head.removeprefix("MSG: ").strip()
            pkg, ty = name.split("/")
            types.update(get_types_from_msg(body, f"{pkg}/msg/{ty}"))
    return types


def raw_messages(bag):
    """(topic, type, log time, bytes) of every message, read with the `mcap` package or Python's sqlite3.

    rosbags' own bag readers yield no message of the talker bags (their metadata's time range), so
    rosbags deserialises here and the containers are read by these two independent readers."""
    (f,) = [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
    if f.suffix == ".mcap":
        with open(f, "rb") as fh:
            for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
                yield channel.topic, schema.name, message.log_time, message.data
        return
    db = sqlite3.connect(f"file:{f}?mode=ro", uri=True)
    topics = {i: (n, t) for i, n, t in db.execute("SELECT id, name, type FROM topics")}
    for tid, t, raw in db.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id"):
        yield topics[tid][0], topics[tid][1], t, bytes(raw)


def main():
    data = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[2] / "../shared/data/ros2-bags")
    out = {}
    for bag in BAGS:
        store = get_typestore(Stores.ROS2_FOXY)
        twin = data / bag.replace("sqlite3-", "mcap-")
        store.register(mcap_types(next(twin.glob("*.mcap"))))
        messages = []
        counts = {}
        for topic, msgtype, t, raw in raw_messages(data / bag):
            msg = store.deserialize_cdr(raw, msgtype)
            index = counts.get(topic, 0)
            counts[topic] = index + 1
            messages.append({"topic": topic, "index": index, "type": msgtype,
                             "log_time_ns": t, "value": plain(msg)})
        out[bag] = messages
    json.dump(out, sys.stdout, indent=0, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
