#!/usr/bin/env python3
"""The baseline of `truss bench read`: Python `rosbags` (PyPI, not truss) reading an MCAP recording's
colour, depth, camera_info and odometry messages and deserialising each, images viewed as numpy arrays.

    python3 tools/bench_read_rosbags.py REC.mcap

Prints one JSON object: colour frames, seconds, frames per second, peak RSS (MB).
"""

import json
import resource
import sys
import time
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

TYPES = {"sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "nav_msgs/msg/Odometry"}


def main(path):
    start = time.perf_counter()
    frames = 0
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        connections = [c for c in reader.connections if c.msgtype in TYPES]
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.msgtype == "sensor_msgs/msg/Image":
                dtype = np.uint8 if msg.encoding == "rgb8" else np.dtype("<u2")
                pixels = np.frombuffer(msg.data, dtype=dtype).reshape(msg.height, msg.width, -1)
                if msg.encoding == "rgb8" and pixels.size:
                    frames += 1
    seconds = time.perf_counter() - start
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps({"frames": frames, "seconds": seconds, "frames_per_s": frames / seconds, "peak_rss_mb": rss_mb}))


if __name__ == "__main__":
    main(sys.argv[1])
