# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""AP50 per class and CPU latency of an exported detector, with onnxruntime.

    python tools/train/evaluate.py --model models/truss-det.onnx --sim /tmp/truss-data/heldout \
        --real ../shared/data/tomato-plant-factory

AP50: all-point interpolated AP (VOC 2010+/COCO style) at IoU 0.5, detections above conf 0.001 after
per-class NMS at IoU 0.45 (trusses: `--truss-nms-iou`, default the same 0.45 that truss decodes with), at
most 300 per image, matched greedily by score to the best unmatched
ground truth; an unmatched detection overlapping one of the export's ignored boxes (too occluded or
small to demand, `ignore/`) by IoU >= 0.5 is dropped rather than counted false. The real photos
(`labels_yolo/`: 0 green -> fruit_immature, 1 red -> fruit_mature) have no truss labels: fruit only.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import evalkit as ek


def run(sess, images):
    outs = []
    for im in images:
        x = (im.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
        outs.append(sess.run(None, {"images": np.ascontiguousarray(x)})[0][0])
    return outs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="models/truss-det.onnx")
    ap.add_argument("--sim", nargs="*", default=[], help="held-out export folders (images/, labels/, ignore/)")
    ap.add_argument("--real", default=None, help="tomato-plant-factory folder (images/, labels_yolo/)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default=None, help="also write the figures here")
    ap.add_argument("--truss-nms-iou", type=float, default=0.45, help="NMS IoU of the truss class")
    ap.add_argument("--truss-confident", default="none", metavar="SCORE:IOU",
                    help="truss boxes scoring SCORE or more are dropped only above NMS IoU IOU (truss count did "
                         "so on the previous simulator, with 0.65:0.65); default 'none': plain NMS, as truss count "
                         "decodes")
    args = ap.parse_args()
    import onnxruntime as ort

    h, w = ek.onnx_imgsz(args.model)
    so = ort.SessionOptions()
    so.intra_op_num_threads = args.threads
    so.inter_op_num_threads = 1
    sess = ort.InferenceSession(args.model, so, providers=["CPUExecutionProvider"])
    report = {"model": args.model, "imgsz": [h, w], "nms_iou": 0.45, "truss_nms_iou": args.truss_nms_iou, "conf": 0.001}
    class_iou = {0: args.truss_nms_iou}
    confident = None if args.truss_confident == "none" else tuple(map(float, args.truss_confident.split(":")))
    report["truss_confident"] = confident
    class_confident = {0: confident} if confident else None

    if args.sim:
        data = ek.build_cache(args.sim, h, w)
        dets = [ek.postprocess(o, class_iou=class_iou, class_confident=class_confident) for o in run(sess, data["images"])]
        res = {}
        for c, name in enumerate(ek.NAMES):
            a, n = ek.ap50(dets, data["boxes"], data["ignore"], c)
            res[name] = {"ap50": a, "boxes": n}
        report["sim"] = {"images": len(data["images"]), "classes": res}
        print(f"held-out sim ({len(data['images'])} images):")
        for k, v in res.items():
            print(f"  {k:15s} AP50 {v['ap50']:.3f} ({v['boxes']} boxes)")

    if args.real:
        # 0 = green (immature), 1 = red (mature).
        data = ek.build_cache([args.real], h, w, class_map={0: 2, 1: 1}, label_dir="labels_yolo")
        dets = [ek.postprocess(o) for o in run(sess, data["images"])]
        res = {}
        for c in (1, 2):
            a, n = ek.ap50(dets, data["boxes"], data["ignore"], c)
            res[ek.NAMES[c]] = {"ap50": a, "boxes": n}
        # Maturity aside: any fruit box against any fruit label.
        merged = [d[d[:, 5] > 0] for d in dets]
        for d in merged:
            d[:, 5] = 1
        gts = []
        for g in data["boxes"]:
            g = g.copy()
            g[:, 0] = 1
            gts.append(g)
        # Both fruit classes of one fruit may survive per-class NMS; merge them again class-agnostically.
        merged = [d[ek.nms(d[:, :4], d[:, 4], 0.45)] if len(d) else d for d in merged]
        a, n = ek.ap50(merged, gts, data["ignore"], 1)
        res["fruit_any"] = {"ap50": a, "boxes": n}
        report["real"] = {"images": len(data["images"]), "classes": res}
        print(f"tomato-plant-factory ({len(data['images'])} real photos; no truss labels):")
        for k, v in res.items():
            print(f"  {k:15s} AP50 {v['ap50']:.3f} ({v['boxes']} boxes)")

    x = np.random.default_rng(0).random((1, 3, h, w), dtype=np.float32)
    for _ in range(5):
        sess.run(None, {"images": x})
    n, t = 50, time.perf_counter()
    for _ in range(n):
        sess.run(None, {"images": x})
    ms = (time.perf_counter() - t) / n * 1e3
    report["onnxruntime_ms_per_frame"] = ms
    report["threads"] = args.threads
    print(f"onnxruntime {ort.__version__}: {ms:.1f} ms/frame at {h}x{w}, {args.threads} threads")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)


if __name__ == "__main__":
    main()
