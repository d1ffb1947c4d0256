#!/usr/bin/env python3
"""A stereo camera's recording of a simulated stereo run, written by PyPI `mcap` 1.6.0 + `mcap-ros2-support`
0.6.0 (not truss's writer), for `truss stereo REC`.

    truss sim --seed 9 --length-m 0.06 --ridge-distance-m 0.3 --stereo-baseline-m 0.06 --width 160 --height 90 \\
        --out /tmp/rosstereo/run
    python3 tools/golden/ros_stereo.py /tmp/rosstereo/run crates/truss-ros/tests/fixtures/recordings

Writes stereo.mcap (zstd chunks, summary), `stereo_image_proc`'s topic names: /stereo/left/image_raw (raw
rgb8) and /stereo/left/camera_info; /stereo/right/image_raw/compressed (PNG) and /stereo/right/camera_info.
The run's pair is rectified, so both camera_infos have R = I; the right P carries -fx * baseline (the ROS
stereo convention). Right images are stamped RIGHT_LAG_S after their left images (a driver that stamps each
camera on its own), and the recording starts with a right image that has no left partner.
"""
import sys
from pathlib import Path

import numpy as np
from PIL import Image
from mcap.writer import CompressionType

import ros_recordings as rr

RIGHT_LAG_S = 0.0005


def read_stereo_run(run):
    cam = rr.read_camera(run)
    baseline = float(cam["baseline_m"])
    frames = []
    for line in (run / "frames.csv").read_text().splitlines()[1:]:
        f, t, rgb = line.split(",")[:3]
        right = rgb.replace("rgb/", "right/")
        frames.append({"t": float(t), "left": np.array(Image.open(run / rgb).convert("RGB")),
                       "right": np.array(Image.open(run / right).convert("RGB"))})
    return cam, baseline, frames


def messages(cam, baseline, frames):
    w, h, fx, fy, cx, cy = rr.intrinsics(cam)
    out = []
    for i, f in enumerate(frames):
        t, tr = f["t"], f["t"] + RIGHT_LAG_S
        left_info = rr.camera_info(t, "stereo_left", w, h, fx, fy, cx, cy)
        right_info = rr.camera_info(tr, "stereo_right", w, h, fx, fy, cx, cy)
        right_info["p"][3] = -fx * baseline
        if i == 0:
            # A right image before any left one: the reader must skip it, not pair it.
            out.append(("/stereo/right/image_raw/compressed", "sensor_msgs/CompressedImage", rr.stamp(t - 0.1)[1],
                        {"header": rr.header(t - 0.1, "stereo_right"), "format": "rgb8; png compressed rgb8",
                         "data": rr.png(f["right"])}))
        ns = rr.stamp(t)[1]
        out.append(("/stereo/left/camera_info", "sensor_msgs/CameraInfo", ns, left_info))
        out.append(("/stereo/left/image_raw", "sensor_msgs/Image", ns + 1000,
                    rr.image(t, "stereo_left", f["left"], "rgb8")))
        nr = rr.stamp(tr)[1]
        out.append(("/stereo/right/camera_info", "sensor_msgs/CameraInfo", nr, right_info))
        out.append(("/stereo/right/image_raw/compressed", "sensor_msgs/CompressedImage", nr + 1000,
                    {"header": rr.header(tr, "stereo_right"), "format": "rgb8; png compressed rgb8",
                     "data": rr.png(f["right"])}))
    return out


def main():
    run, out = Path(sys.argv[1]), Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    cam, baseline, frames = read_stereo_run(run)
    rr.write_mcap(out / "stereo.mcap", messages(cam, baseline, frames), CompressionType.ZSTD, True)


if __name__ == "__main__":
    main()
