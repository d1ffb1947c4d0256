# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""Gathers the close-up frames of simulated pick runs into one run directory, for `truss bench pick` on
seed 001's close-ups alone (issue 22's speed bar is for 640x480 close-ups).

    python3 tools/pick_closeups.py /tmp/pk/run31 /tmp/pk/run32 ... --out /tmp/pk/closeups
    truss bench pick /tmp/pk/closeups --repeat 1

A pick run's overview pass keeps the camera at the track's height and distance (`gt/pick_cameras.csv`'s
`z_m` is 0); its close-ups move toward a truss. The frames are copied in run order and numbered again;
the runs must share one camera (the pick preset's). Standard library only.
"""

from __future__ import annotations

import argparse
import csv
import shutil
from pathlib import Path


FRAME_INTERVAL_S = 0.2  # the new timestamps' step: the pick preset's 5 frames/s


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="simulated pick runs (truss sim --preset pick)")
    ap.add_argument("--out", type=Path, required=True, help="the new run directory (must not exist)")
    args = ap.parse_args()
    camera = (args.runs[0] / "camera.yaml").read_text()
    for run in args.runs:
        if (run / "camera.yaml").read_text() != camera:
            raise SystemExit(f"{run}: its camera differs from {args.runs[0]}'s")
    out = args.out
    (out / "rgb").mkdir(parents=True)
    (out / "depth").mkdir()
    (out / "camera.yaml").write_text(camera)
    rows = []
    for run in args.runs:
        with open(run / "gt" / "pick_cameras.csv", newline="") as f:
            overview = {r["frame"] for r in csv.DictReader(f) if float(r["z_m"]) == 0.0}
        with open(run / "frames.csv", newline="") as f:
            for r in csv.DictReader(f):
                if r["frame"] in overview:
                    continue
                i = len(rows)
                shutil.copy(run / r["rgb"], out / "rgb" / f"{i:06}.png")
                shutil.copy(run / r["depth"], out / "depth" / f"{i:06}.png")
                rows.append([i, f"{FRAME_INTERVAL_S * i:.6f}", f"rgb/{i:06}.png", f"depth/{i:06}.png", r["odom_x_m"], r["odom_y_m"], r["odom_yaw_rad"]])
    with open(out / "frames.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "timestamp_s", "rgb", "depth", "odom_x_m", "odom_y_m", "odom_yaw_rad"])
        w.writerows(rows)
    print(f"{out}: {len(rows)} close-up frames of {len(args.runs)} runs")


if __name__ == "__main__":
    main()
