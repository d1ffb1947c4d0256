"""Golden CLEAR-MOT / IDF1 figures from py-motmetrics for truss-metrics' tests.

Writes tests/data/mot/{gt.txt, hyp.txt, golden.json}: a synthetic sequence of moving boxes with missed
detections, false positives, identity swaps and box noise, and py-motmetrics' figures on it (IoU distance,
matches at IoU >= 0.5). Run once, commit the outputs:

    python3 -m venv /tmp/venv && /tmp/venv/bin/pip install motmetrics numpy scipy pandas
    /tmp/venv/bin/python tools/golden/mot_golden.py
"""

import json
import pathlib

import numpy as np

# motmetrics 1.4 still calls np.asfarray, which NumPy 2 removed.
if not hasattr(np, "asfarray"):
    np.asfarray = lambda a, dtype=float: np.asarray(a, dtype=dtype)

import motmetrics as mm  # noqa: E402

OUT = pathlib.Path(__file__).resolve().parents[2] / "tests" / "data" / "mot"
rng = np.random.default_rng(20261213)

FRAMES, OBJECTS = 200, 25
rows_gt, rows_hyp = [], []
# Objects drift left like trusses past a moving camera; each lives for a stretch of frames.
start = rng.integers(0, FRAMES - 30, OBJECTS)
life = rng.integers(20, 60, OBJECTS)
x0 = rng.uniform(300, 1200, OBJECTS)
y0 = rng.uniform(50, 400, OBJECTS)
w = rng.uniform(120, 300, OBJECTS)
h = rng.uniform(150, 350, OBJECTS)
speed = rng.uniform(15, 40, OBJECTS)
hyp_id = {o: 100 + o for o in range(OBJECTS)}
next_id = 200
for f in range(1, FRAMES + 1):
    for o in range(OBJECTS):
        if not (start[o] <= f < start[o] + life[o]):
            continue
        x = x0[o] - speed[o] * (f - start[o])
        rows_gt.append((f, o + 1, x, y0[o], w[o], h[o]))
        if rng.random() < 0.08:  # missed
            continue
        if rng.random() < 0.02:  # identity switch: the tracker starts a new id
            hyp_id[o] = next_id
            next_id += 1
        n = rng.normal(0, 6, 4)
        rows_hyp.append((f, hyp_id[o], x + n[0], y0[o] + n[1], w[o] + n[2], h[o] + n[3]))
    if rng.random() < 0.15:  # a false positive somewhere
        rows_hyp.append((f, 900 + f, rng.uniform(0, 1000), rng.uniform(0, 500), 150.0, 200.0))

OUT.mkdir(parents=True, exist_ok=True)
fmt = lambda r: f"{r[0]},{r[1]},{r[2]:.2f},{r[3]:.2f},{r[4]:.2f},{r[5]:.2f},1,1,1.0\n"
(OUT / "gt.txt").write_text("".join(fmt(r) for r in rows_gt))
(OUT / "hyp.txt").write_text("".join(fmt(r) for r in rows_hyp))

# Read back the rounded files, so the golden figures are those of exactly what truss reads.
def load(path):
    a = np.loadtxt(path, delimiter=",")
    return {int(f): a[a[:, 0] == f] for f in np.unique(a[:, 0])}

gt, hyp = load(OUT / "gt.txt"), load(OUT / "hyp.txt")
acc = mm.MOTAccumulator(auto_id=False)
for f in sorted(set(gt) | set(hyp)):
    g = gt.get(f, np.zeros((0, 9)))
    hh = hyp.get(f, np.zeros((0, 9)))
    d = mm.distances.iou_matrix(g[:, 2:6], hh[:, 2:6], max_iou=0.5)
    acc.update(g[:, 1].astype(int).tolist(), hh[:, 1].astype(int).tolist(), d, frameid=f)
mh = mm.metrics.create()
s = mh.compute(acc, metrics=["num_frames", "mota", "motp", "idf1", "num_switches", "num_false_positives",
                             "num_misses", "num_objects", "num_matches"], name="seq")
golden = {k: float(s[k].iloc[0]) for k in s.columns}
golden["motmetrics_version"] = mm.__version__
(OUT / "golden.json").write_text(json.dumps(golden, indent=2) + "\n")
print(json.dumps(golden, indent=2))
