#!/usr/bin/env python3
"""Golden values for truss's keypoint AP (crates/truss-metrics/src/keypoints.rs, `truss eval-pick`).

Writes crates/truss-metrics/tests/fixtures/coco_kpt_golden.json: a small made-up set of tomato labels
(COCO keypoint ground truth, 5 keypoints each) and keypoint detections (a COCO results list), and what
pycocotools' COCOeval gives for them with iouType='keypoints', its default keypoint parameters (OKS
0.50:0.05:0.95, 101 recall points, maxDets 20, area range `all`) and truss's tomato sigmas
(truss_metrics::keypoints::TOMATO_SIGMAS, repeated below):

  * per category: AP50, AP75, AP (`eval['precision']` at that category, area all, maxDets 20), and recall
    at OKS 0.5 (`eval['recall']`);
  * overall: `stats[0]`, `stats[1]`, `stats[2]` (means over categories);
  * class-agnostic: every category renamed to one (COCOeval's `useCats = 0` finds no OKS for keypoints:
    its computeOks reads `_gts[img, -1]`). Labels and detections are written grouped by image, then by
    category, so one category's order is truss's `Selection::Agnostic` order.

The set exercises what COCOeval does: two categories; fruit from 12 to 160 px; labels with every keypoint
visible, some hidden (v = 1) or unlabelled (v = 0), and some with none labelled (ignored: num_keypoints 0),
near which detections sit; detections at errors spread over the OKS thresholds, duplicates, the wrong
category, scores rounded to 0.05 (ties within and across images); an image with labels but no detections,
images with detections but no labels, one with neither, and one with more than 20 detections.
Keypoints are rounded to 1/64 px and areas are whole, so float64 JSON round-trips them exactly.

Run: python tools/golden/coco_kpt_ap.py   (needs pycocotools and numpy; `cargo test` needs neither)
"""

import contextlib
import copy
import io
import json
import math
import random
from pathlib import Path

import numpy as np
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

OUT = Path(__file__).resolve().parents[2] / "crates/truss-metrics/tests/fixtures/coco_kpt_golden.json"
SEED = 22
SIGMAS = [0.035, 0.035, 0.05, 0.05, 0.05]  # p1, p2, bottom, left, right (truss_core::TOMATO_KEYPOINT_NAMES)
NAMES = ["p1", "p2", "bottom", "left", "right"]
CATEGORIES = [
    {"id": 1, "name": "unripe", "keypoints": NAMES, "skeleton": [[1, 2], [2, 3], [3, 1]]},
    {"id": 2, "name": "ripe", "keypoints": NAMES, "skeleton": [[1, 2], [2, 3], [3, 1]]},
]
WIDTH, HEIGHT = 640, 480
IMAGES = 14
# Image roles (ids): labels without detections; detections without labels; neither; over 20 detections.
GT_ONLY, DT_ONLY, EMPTY, CROWDED = 3, (6, 11), 9, 8


def q(v):
    """Rounded to 1/64 px (exact in binary)."""
    return round(v * 64) / 64


def tomato(rng):
    """A fruit: centre, radius, growth angle; its 5 keypoints on the outline."""
    r = rng.choice([6, 10, 16, 24, 40, 60, 80]) * rng.uniform(0.8, 1.2)
    cx, cy = rng.uniform(r, WIDTH - r), rng.uniform(r, HEIGHT - r)
    a = rng.uniform(-0.8, 0.8)  # growth axis from vertical
    up = (math.sin(a), -math.cos(a))  # towards the calyx
    side = (math.cos(a), math.sin(a))
    calyx = 0.35  # half-width of the calyx on the outline, share of r
    pts = [
        (cx + r * (up[0] - calyx * side[0]), cy + r * (up[1] - calyx * side[1])),
        (cx + r * (up[0] + calyx * side[0]), cy + r * (up[1] + calyx * side[1])),
        (cx - r * up[0], cy - r * up[1]),
        (cx - r * side[0], cy - r * side[1]),
        (cx + r * side[0], cy + r * side[1]),
    ]
    box = [q(cx - r), q(cy - r), q(2 * r), q(2 * r)]
    return r, pts, box


def make_set(rng):
    images = [{"id": i, "file_name": f"{i:04}.png", "width": WIDTH, "height": HEIGHT} for i in range(1, IMAGES + 1)]
    gts, dts = [], []
    for img in images:
        i = img["id"]
        labels = [] if (i in DT_ONLY or i == EMPTY) else [tomato(rng) for _ in range(rng.randint(1, 7))]
        mine = []
        for r, pts, box in labels:
            cat = rng.choice([1, 2])
            roll = rng.random()
            if roll < 0.12:
                vis = [0] * 5  # ignored
            elif roll < 0.45:
                vis = [rng.choice([0, 1, 2, 2]) for _ in range(5)]
            else:
                vis = [2] * 5
            kps = []
            for (x, y), v in zip(pts, vis):
                kps += [q(x), q(y), v] if v > 0 else [0, 0, 0]
            area = float(round(math.pi * r * r))
            mine.append({"image_id": i, "category_id": cat, "keypoints": kps, "num_keypoints": sum(v > 0 for v in vis),
                         "bbox": box, "area": area, "iscrowd": 0, "_pts": pts, "_r": r})
        gts += mine
        if i == GT_ONLY or i == EMPTY:
            continue
        for g in mine:
            if rng.random() < 0.15:
                continue  # missed
            for _ in range(2 if rng.random() < 0.15 else 1):  # sometimes a duplicate
                err = g["_r"] * rng.choice([0.003, 0.01, 0.02, 0.03, 0.05, 0.08, 0.2])
                kps = []
                for x, y in g["_pts"]:
                    kps += [q(x + rng.gauss(0, err)), q(y + rng.gauss(0, err)), round(rng.uniform(0.3, 1.0), 2)]
                c = g["category_id"] if rng.random() < 0.85 else rng.choice([1, 2])
                dts.append({"image_id": i, "category_id": c, "keypoints": kps, "score": round(rng.randint(1, 20) * 0.05, 2)})
        spurious = 26 if i == CROWDED else rng.randint(0, 3)
        for _ in range(spurious):
            _, pts, _ = tomato(rng)
            kps = []
            for x, y in pts:
                kps += [q(x), q(y), 0.5]
            dts.append({"image_id": i, "category_id": rng.choice([1, 2]), "keypoints": kps,
                        "score": round(rng.randint(1, 20) * 0.05, 2)})
    for g in gts:
        del g["_pts"], g["_r"]
    # Grouped by image, then category (stable), so the agnostic order is truss's.
    gts.sort(key=lambda a: (a["image_id"], a["category_id"]))
    dts.sort(key=lambda d: (d["image_id"], d["category_id"]))
    for k, g in enumerate(gts, 1):
        g["id"] = k
    return {"images": images, "annotations": gts, "categories": CATEGORIES}, dts


def evaluate(gt, dts):
    with contextlib.redirect_stdout(io.StringIO()):
        coco = COCO()
        coco.dataset = copy.deepcopy(gt)
        coco.createIndex()
        res = coco.loadRes(copy.deepcopy(dts))
        e = COCOeval(coco, res, "keypoints")
        e.params.kpt_oks_sigmas = np.array(SIGMAS)
        e.evaluate()
        e.accumulate()
        e.summarize()
    return e


def mean_valid(a):
    a = a[a > -1]
    return float(np.mean(a)) if a.size else -1.0


def main():
    gt, dts = make_set(random.Random(SEED))
    e = evaluate(gt, dts)
    assert e.params.maxDets == [20]
    p = e.eval["precision"]  # [T, R, K, A, M]
    r = e.eval["recall"]  # [T, K, A, M]
    classes = {}
    for k, cat in enumerate(e.params.catIds):
        name = next(c["name"] for c in CATEGORIES if c["id"] == cat)
        classes[name] = {
            "ap50": mean_valid(p[0, :, k, 0, -1]),
            "ap75": mean_valid(p[5, :, k, 0, -1]),
            "ap50_95": mean_valid(p[:, :, k, 0, -1]),
            "recall50": float(r[0, k, 0, -1]),
        }
    one = copy.deepcopy(gt)
    one["categories"] = [dict(CATEGORIES[0], name="tomato")]
    for a in one["annotations"]:
        a["category_id"] = 1
    one_dts = [dict(d, category_id=1) for d in dts]
    a = evaluate(one, one_dts)
    expected = {
        "classes": classes,
        "mean": {"ap50_95": float(e.stats[0]), "ap50": float(e.stats[1]), "ap75": float(e.stats[2])},
        "agnostic": {
            "ap50_95": float(a.stats[0]),
            "ap50": float(a.stats[1]),
            "ap75": float(a.stats[2]),
            "recall50": float(a.eval["recall"][0, 0, 0, -1]),
        },
    }
    from importlib.metadata import version

    doc = {
        "about": "written by tools/golden/coco_kpt_ap.py: pycocotools COCOeval (keypoints, default keypoint "
                 "parameters, truss's tomato sigmas) on a made-up set",
        "pycocotools": version("pycocotools"),
        "numpy": np.__version__,
        "sigmas": SIGMAS,
        "ground_truth": gt,
        "detections": dts,
        "expected": expected,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=None, separators=(",", ":")) + "\n")
    ignored = sum(a["num_keypoints"] == 0 for a in gt["annotations"])
    print(f"{OUT}: {len(gt['annotations'])} labels ({ignored} ignored), {len(dts)} detections")
    print(json.dumps(expected, indent=1))


if __name__ == "__main__":
    main()
