#!/usr/bin/env python3
"""Golden values for truss's detection AP (crates/truss-metrics/src/detection.rs, `truss val`).

Writes crates/truss-metrics/tests/fixtures/coco_golden.json: a small made-up set of labels (COCO ground
truth) and detections (a COCO results list), and what pycocotools' COCOeval gives for them with its
default box parameters (IoU 0.50:0.05:0.95, 101 recall points, area `all`, maxDets 100):

  * per category: AP50, AP50-95 (means of `eval['precision']` at that category, area all, maxDets 100),
    recall at IoU 0.5 (`eval['recall']`);
  * overall: `stats[0]`, `stats[1]` (the mean over categories);
  * class-agnostic: the same with `params.useCats = 0`.

The set is built to exercise what COCOeval does: three categories, no crowd boxes, boxes from 6 to 300 px,
scores rounded to 0.05 (ties within and across images), detections of the wrong category, duplicates,
loose boxes (IoU between thresholds), an image with labels but no detections, images with detections but
no labels, an image without either, and one image with more than 100 detections. Coordinates are whole
pixels, so float32 (truss's boxes) holds them exactly.

Run: python tools/golden/coco_ap.py   (needs pycocotools and numpy; `cargo test` needs neither)
"""

import contextlib
import io
import json
import random
from pathlib import Path

import numpy as np
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

OUT = Path(__file__).resolve().parents[2] / "crates/truss-metrics/tests/fixtures/coco_golden.json"
SEED = 24
CATEGORIES = [{"id": 1, "name": "green"}, {"id": 2, "name": "red"}, {"id": 3, "name": "yellow"}]
WIDTH, HEIGHT = 640, 480
IMAGES = 14
# Image roles (ids): labels without detections; detections without labels; neither; over 100 detections.
GT_ONLY, DT_ONLY, EMPTY, CROWDED = 4, (7, 12), 10, 9


def make_set(rng):
    images = [{"id": i, "file_name": f"{i:04}.png", "width": WIDTH, "height": HEIGHT} for i in range(1, IMAGES + 1)]
    gts, dts = [], []
    for img in images:
        i = img["id"]
        if i in DT_ONLY or i == EMPTY:
            labels = []
        else:
            labels = []
            for _ in range(rng.randint(1, 9)):
                side = rng.choice([6, 10, 16, 24, 40, 64, 100, 160, 300])
                w = max(4, int(side * rng.uniform(0.7, 1.3)))
                h = max(4, int(side * rng.uniform(0.7, 1.3)))
                x, y = rng.randint(0, WIDTH - w), rng.randint(0, HEIGHT - h)
                labels.append((rng.choice([1, 1, 2, 2, 3]), [x, y, w, h]))
        for cat, box in labels:
            gts.append({"image_id": i, "category_id": cat, "bbox": box, "area": box[2] * box[3], "iscrowd": 0})
        if i == GT_ONLY or i == EMPTY:
            continue
        for cat, (x, y, w, h) in labels:
            if rng.random() < 0.2:
                continue  # missed
            for _ in range(2 if rng.random() < 0.15 else 1):  # sometimes a duplicate
                j = max(1, int(0.15 * max(w, h)))
                dx, dy, dw, dh = (rng.randint(-j, j) for _ in range(4))
                box = [x + dx, y + dy, max(2, w + dw), max(2, h + dh)]
                c = cat if rng.random() < 0.8 else rng.choice([1, 2, 3])
                dts.append({"image_id": i, "category_id": c, "bbox": box, "score": round(rng.randint(1, 20) * 0.05, 2)})
        spurious = 130 if i == CROWDED else rng.randint(0, 5)
        for _ in range(spurious):
            w, h = rng.randint(5, 120), rng.randint(5, 120)
            box = [rng.randint(0, WIDTH - w), rng.randint(0, HEIGHT - h), w, h]
            dts.append({"image_id": i, "category_id": rng.choice([1, 2, 3]), "bbox": box,
                        "score": round(rng.randint(1, 20) * 0.05, 2)})
    for k, g in enumerate(gts, 1):
        g["id"] = k
    return {"images": images, "annotations": gts, "categories": CATEGORIES}, dts


def evaluate(gt, dts, use_cats):
    with contextlib.redirect_stdout(io.StringIO()):
        coco = COCO()
        coco.dataset = json.loads(json.dumps(gt))
        coco.createIndex()
        res = coco.loadRes(json.loads(json.dumps(dts)))
        e = COCOeval(coco, res, "bbox")
        e.params.useCats = use_cats
        e.evaluate()
        e.accumulate()
        e.summarize()
    return e


def mean_valid(a):
    a = a[a > -1]
    return float(np.mean(a)) if a.size else -1.0


def main():
    gt, dts = make_set(random.Random(SEED))
    e = evaluate(gt, dts, 1)
    p = e.eval["precision"]  # [T, R, K, A, M]
    r = e.eval["recall"]  # [T, K, A, M]
    classes = {}
    for k, cat in enumerate(e.params.catIds):
        name = next(c["name"] for c in CATEGORIES if c["id"] == cat)
        classes[name] = {
            "ap50": mean_valid(p[0, :, k, 0, -1]),
            "ap50_95": mean_valid(p[:, :, k, 0, -1]),
            "recall50": float(r[0, k, 0, -1]),
        }
    a = evaluate(gt, dts, 0)
    expected = {
        "classes": classes,
        "mean": {"ap50": float(e.stats[1]), "ap50_95": float(e.stats[0])},
        "agnostic": {
            "ap50": float(a.stats[1]),
            "ap50_95": float(a.stats[0]),
            "recall50": float(a.eval["recall"][0, 0, 0, -1]),
        },
    }
    import pycocotools

    doc = {
        "about": "written by tools/golden/coco_ap.py: pycocotools COCOeval (bbox, default parameters) on a made-up set",
        "pycocotools": getattr(pycocotools, "__version__", "unknown"),
        "numpy": np.__version__,
        "ground_truth": gt,
        "detections": dts,
        "expected": expected,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=None, separators=(",", ":")) + "\n")
    print(f"{OUT}: {len(gt['annotations'])} labels, {len(dts)} detections")
    print(json.dumps(expected, indent=1))


if __name__ == "__main__":
    main()
