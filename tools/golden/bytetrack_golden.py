"""Golden ByteTrack output from an independent implementation, for truss-count's ByteTrack test.

Reference: `supervision` 0.26.1's `ByteTrack` (MIT licence, roboflow/supervision; a port of the original
ifzhang/ByteTrack `BYTETracker`, MIT). Newer supervision releases moved trackers to roboflow `trackers`,
whose ByteTrack is a different re-implementation (box-corner Kalman state, no score fusion), so the pinned
version is the one faithful to the paper.

Writes crates/truss-count/tests/data/bytetrack/golden_mot.txt: the tracks' Kalman boxes (`STrack.tlbr`)
and ids that `update_with_tensors` outputs for every frame of detections.txt. With --make-fixture RUN it
first (re)writes detections.txt and gt.txt from a simulated run's first FRAMES frames: every target-ridge
truss box of gt/boxes.csv with visibility > 0 (the ground truth scores the target ridge only), missed at 5%, corners jittered by 4% of
the box size, scored by visibility (occluded trusses score low, so both association stages are
exercised), plus 3% spurious low-score boxes next to real ones; and the run's MOT ground truth of those
frames. Run once, commit the outputs:

    python3 -m venv /tmp/venv-sv && /tmp/venv-sv/bin/pip install supervision==0.26.1
    /tmp/venv-sv/bin/python tools/golden/bytetrack_golden.py --make-fixture /tmp/demo/run
"""

import argparse
import csv
import pathlib

import numpy as np

OUT = pathlib.Path(__file__).resolve().parents[2] / "crates" / "truss-count" / "tests" / "data" / "bytetrack"
FRAMES = 300
# The settings under test: ByteTrack's MOT17 defaults (track_thresh 0.5, track_buffer 30, match_thresh 0.8,
# 30 frames/s); supervision's min consecutive frames 1 is the original's activation on the second frame.
TRACK_THRESH, TRACK_BUFFER, MATCH_THRESH, FRAME_RATE = 0.5, 30, 0.8, 30


def make_fixture(run: pathlib.Path) -> None:
    rng = np.random.default_rng(20261213)
    rows = []
    with open(run / "gt" / "boxes.csv") as f:
        for r in csv.DictReader(f):
            if r["class"] != "truss" or r["ridge"] != "0" or int(r["frame"]) >= FRAMES or float(r["visibility"]) <= 0.0:
                continue
            if rng.random() < 0.05:  # missed
                continue
            x1, y1, x2, y2 = (float(r[k]) for k in ("x1", "y1", "x2", "y2"))
            w, h = x2 - x1, y2 - y1
            j = rng.normal(0.0, 0.04, 4) * np.array([w, h, w, h])
            score = float(np.clip(0.15 + 0.8 * float(r["visibility"]) + rng.normal(0.0, 0.05), 0.05, 0.99))
            frame = int(r["frame"]) + 1
            rows.append((frame, x1 + j[0], y1 + j[1], x2 + j[2], y2 + j[3], score))
            if rng.random() < 0.03:  # a spurious box beside it
                dx = rng.uniform(-0.6, 0.6) * w
                rows.append((frame, x1 + dx, y1, x2 + dx, y2, float(rng.uniform(0.1, 0.5))))
    rows.sort(key=lambda r: r[0])
    with open(OUT / "detections.txt", "w") as f:
        f.write("frame,x1,y1,x2,y2,score\n")
        for fr, x1, y1, x2, y2, s in rows:
            f.write(f"{fr},{x1:.2f},{y1:.2f},{x2:.2f},{y2:.2f},{s:.4f}\n")
    with open(run / "gt" / "trusses_mot.txt") as src, open(OUT / "gt.txt", "w") as dst:
        for line in src:
            if int(line.split(",")[0]) <= FRAMES:
                dst.write(line)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--make-fixture", type=pathlib.Path, metavar="RUN")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.make_fixture:
        make_fixture(args.make_fixture)

    import supervision as sv  # noqa: PLC0415

    assert sv.__version__ == "0.26.1", sv.__version__
    dets: dict[int, list[list[float]]] = {}
    with open(OUT / "detections.txt") as f:
        for r in csv.DictReader(f):
            dets.setdefault(int(r["frame"]), []).append([float(r[k]) for k in ("x1", "y1", "x2", "y2", "score")])
    tracker = sv.ByteTrack(
        track_activation_threshold=TRACK_THRESH,
        lost_track_buffer=TRACK_BUFFER,
        minimum_matching_threshold=MATCH_THRESH,
        frame_rate=FRAME_RATE,
        minimum_consecutive_frames=1,
    )
    n = 0
    with open(OUT / "golden_mot.txt", "w") as f:
        for frame in range(1, FRAMES + 1):
            t = np.array(dets.get(frame, []), dtype=np.float32).reshape(-1, 5)
            for track in tracker.update_with_tensors(tensors=t):
                x1, y1, x2, y2 = track.tlbr
                f.write(f"{frame},{track.internal_track_id},{x1:.3f},{y1:.3f},{x2 - x1:.3f},{y2 - y1:.3f},1,1,1\n")
                n += 1
    print(f"{n} track boxes over {FRAMES} frames -> {OUT / 'golden_mot.txt'}")


if __name__ == "__main__":
    main()
