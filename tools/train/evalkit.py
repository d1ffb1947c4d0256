# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""The numpy half of truss's detector tools: letterbox, YOLO labels and the dataset cache, the decoder's
NMS, and AP50. `evaluate.py` needs only this, numpy, pillow and onnxruntime (no torch); `truss_det`
re-exports it for training and export.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

NAMES = ["truss", "fruit_mature", "fruit_immature"]
PAD_VALUE = 114  # ultralytics letterbox grey


def onnx_imgsz(path: str) -> tuple[int, int]:
    """The input size (H, W) an exported model's `imgsz` metadata gives (`export.py` writes it)."""
    import ast

    import onnx

    h, w = ast.literal_eval({p.key: p.value for p in onnx.load(path).metadata_props}["imgsz"])
    return h, w


def letterbox_params(h0: int, w0: int, h: int, w: int):
    """ultralytics LetterBox (center, no auto): scale, new size and the top-left padding."""
    r = min(h / h0, w / w0)
    nw, nh = int(round(w0 * r)), int(round(h0 * r))
    dw, dh = (w - nw) / 2, (h - nh) / 2
    left, top = int(round(dw - 0.1)), int(round(dh - 0.1))
    return r, nw, nh, left, top


def letterbox(img, h: int, w: int):
    """PIL image to a uint8 HxWx3 letterboxed array; returns (array, scale, left, top)."""
    from PIL import Image

    w0, h0 = img.size
    r, nw, nh, left, top = letterbox_params(h0, w0, h, w)
    if (nw, nh) != (w0, h0):
        img = img.resize((nw, nh), Image.BILINEAR)
    out = np.full((h, w, 3), PAD_VALUE, np.uint8)
    out[top : top + nh, left : left + nw] = np.asarray(img.convert("RGB"))
    return out, r, left, top


def read_yolo(path: Path):
    """YOLO label file to an array [n, 5] (cls, cx, cy, w, h normalised)."""
    if not path.exists():
        return np.zeros((0, 5), np.float32)
    rows = [l.split() for l in path.read_text().splitlines() if l.strip()]
    return np.array(rows, np.float32).reshape(-1, 5)


def yolo_to_xyxy(lab, w0: int, h0: int, r: float, left: int, top: int):
    """Normalised labels to xyxy in letterboxed input pixels."""
    cx, cy, bw, bh = lab[:, 1] * w0, lab[:, 2] * h0, lab[:, 3] * w0, lab[:, 4] * h0
    xyxy = np.stack([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], 1) * r
    xyxy[:, [0, 2]] += left
    xyxy[:, [1, 3]] += top
    return xyxy.astype(np.float32)


def build_cache(dirs, h: int, w: int, cache: Path | None = None, class_map=None, label_dir="labels"):
    """Letterboxes every image of YOLO export folders once: {'images': uint8 [n,h,w,3], 'boxes': list of
    [k,5] (cls, x1, y1, x2, y2 input pixels), 'ignore': same, 'names': stems}. Cached in an .npz."""
    from PIL import Image

    if cache is not None and cache.exists():
        z = np.load(cache, allow_pickle=True)
        return {k: (z[k] if k == "images" else list(z[k])) for k in z.files}
    files = []
    for d in dirs:
        d = Path(d)
        files += sorted((d / "images").glob("*.[pj][np]g")) + sorted((d / "images").glob("*.JPG"))
    images = np.zeros((len(files), h, w, 3), np.uint8)
    boxes, ignore, names = [], [], []
    for i, f in enumerate(files):
        with Image.open(f) as im:
            im = im.convert("RGB")
            w0, h0 = im.size
            images[i], r, left, top = letterbox(im, h, w)
        out = []
        for sub, dst in ((label_dir, boxes), ("ignore", ignore)):
            lab = read_yolo(f.parent.parent / sub / (f.stem + ".txt"))
            if class_map is not None and len(lab):
                lab[:, 0] = [class_map[int(c)] for c in lab[:, 0]]
            xyxy = yolo_to_xyxy(lab, w0, h0, r, left, top)
            dst.append(np.concatenate([lab[:, :1], xyxy], 1).astype(np.float32))
        names.append(f.stem)
    data = {"images": images, "boxes": boxes, "ignore": ignore, "names": names}
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez(
            cache,
            images=images,
            boxes=np.array(boxes + [None], dtype=object)[:-1],
            ignore=np.array(ignore + [None], dtype=object)[:-1],
            names=np.array(names),
        )
    return data


def nms(boxes, scores, iou_thr, confident=None):
    """Greedy NMS on numpy xyxy; returns kept indices. `confident` = (score, iou): a box scoring at least
    `score` is dropped only when it overlaps a kept box by more than `iou` (truss's `--confident-iou`)."""
    order = scores.argsort()[::-1]
    keep = []
    x1, y1, x2, y2 = boxes.T
    area = (x2 - x1).clip(0) * (y2 - y1).clip(0)
    while order.size:
        i = order[0]
        keep.append(i)
        if order.size == 1:
            break
        rest = order[1:]
        iw = (np.minimum(x2[i], x2[rest]) - np.maximum(x1[i], x1[rest])).clip(0)
        ih = (np.minimum(y2[i], y2[rest]) - np.maximum(y1[i], y1[rest])).clip(0)
        inter = iw * ih
        iou = inter / (area[i] + area[rest] - inter + 1e-9)
        limit = np.full(rest.size, iou_thr)
        if confident is not None:
            limit[scores[rest] >= confident[0]] = max(iou_thr, confident[1])
        order = rest[iou <= limit]
    return np.array(keep, dtype=np.int64)


def postprocess(out, conf=0.001, iou=0.45, max_det=300, class_iou=None, class_confident=None):
    """[4 + C, N] layout (one image) to per-class-NMS detections [k, 6] (x1, y1, x2, y2, score, cls);
    `class_iou` maps a class id to its own NMS IoU instead of `iou`, `class_confident` to the
    (score, iou) of `nms`'s `confident`."""
    box, prob = out[:4].T, out[4:].T
    xyxy = np.concatenate([box[:, :2] - box[:, 2:] / 2, box[:, :2] + box[:, 2:] / 2], 1)
    dets = []
    for c in range(prob.shape[1]):
        m = prob[:, c] > conf
        if not m.any():
            continue
        b, s = xyxy[m], prob[m, c]
        if len(s) > 3000:
            top = np.argsort(s)[::-1][:3000]
            b, s = b[top], s[top]
        k = nms(b, s, (class_iou or {}).get(c, iou), (class_confident or {}).get(c))
        dets.append(np.concatenate([b[k], s[k, None], np.full((len(k), 1), c)], 1))
    if not dets:
        return np.zeros((0, 6), np.float32)
    d = np.concatenate(dets)
    return d[np.argsort(d[:, 4])[::-1][:max_det]]


def iou_matrix(a, b):
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = (rb - lt).clip(0).prod(2)
    aa = (a[:, 2:] - a[:, :2]).clip(0).prod(1)
    ab = (b[:, 2:] - b[:, :2]).clip(0).prod(1)
    return inter / (aa[:, None] + ab[None] - inter + 1e-9)


def ap50(all_dets, all_gts, all_igns, cls, thr=0.5):
    """VOC/COCO all-point interpolated AP at IoU `thr` for one class. Detections are matched greedily
    by score to unmatched ground truth; unmatched detections overlapping an ignored box by IoU >= thr
    are discarded (COCO's crowd rule), not counted as false positives."""
    recs, n_gt = [], 0
    for dets, gts, igns in zip(all_dets, all_gts, all_igns):
        d = dets[dets[:, 5] == cls]
        g = gts[gts[:, 0] == cls][:, 1:]
        ig = igns[igns[:, 0] == cls][:, 1:] if len(igns) else np.zeros((0, 4))
        n_gt += len(g)
        used = np.zeros(len(g), bool)
        ious = iou_matrix(d[:, :4], g) if len(g) and len(d) else np.zeros((len(d), len(g)))
        iig = iou_matrix(d[:, :4], ig) if len(ig) and len(d) else np.zeros((len(d), 0))
        for j in np.argsort(-d[:, 4]):
            if len(g):
                cand = np.where(~used, ious[j], -1)
                k = int(cand.argmax())
                if cand[k] >= thr:
                    used[k] = True
                    recs.append((d[j, 4], 1))
                    continue
            if iig.shape[1] and iig[j].max() >= thr:
                continue
            recs.append((d[j, 4], 0))
    if n_gt == 0:
        return float("nan"), 0
    recs.sort(key=lambda r: -r[0])
    tp = np.cumsum([r[1] for r in recs]) if recs else np.zeros(0)
    fp = np.cumsum([1 - r[1] for r in recs]) if recs else np.zeros(0)
    recall = tp / n_gt
    precision = tp / np.maximum(tp + fp, 1e-9)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[1.0], precision, [0.0]])
    mpre = np.flip(np.maximum.accumulate(np.flip(mpre)))
    i = np.where(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[i + 1] - mrec[i]) * mpre[i + 1])), n_gt
