# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""Trains truss's detector on `truss sim --export-yolo` folders, on the CPU, within a time budget.

    python tools/train/train.py --data /tmp/yolo/train --val /tmp/yolo/val --imgsz 288 480 \
        --minutes 40 --out /tmp/truss-det/ckpt.pt

The learning rate follows a cosine over the time budget, so the run ends when the budget does (or, with
`--iters N`, over N iterations: runs that compare recipes on a shared machine then do the same work).
Letterboxed images are cached once as a numpy array (`--cache`), so PNGs are decoded once.
A run can start from a checkpoint (`--init`) or from an ONNX file `export.py` wrote (`--init-onnx`, e.g.
the bundled model: its folded BatchNorms are unfolded so that training continues from its function).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

import truss_det as td

# The real photos' label ids (tomato-plant-factory: 0 green, 1 red) as truss's classes.
REAL_CLASSES = {0: 2, 1: 1}
# A mosaic's centre, as a share of each side: every quarter keeps at least 30% of the side, no sliver.
MOSAIC_CENTRE = (0.3, 0.7)
# A mosaic tile's scale: half to all of the cached photo's size (ultralytics' default scale gain, 0.5).
MOSAIC_SCALE = (0.5, 1.0)


def moved(b: np.ndarray, s: float, dx: float, dy: float) -> np.ndarray:
    """A copy of boxes [k, 5] (cls, x1, y1, x2, y2) scaled by `s` about the origin, then shifted by (dx, dy)."""
    b = b.copy()
    b[:, 1:] *= s
    b[:, [1, 3]] += dx
    b[:, [2, 4]] += dy
    return b


def place(img: torch.Tensor, boxes: np.ndarray, ign: np.ndarray, s: float, h: int, w: int, rng: np.random.Generator):
    """`img` scaled by `s` onto an h x w canvas of the letterbox grey at a random offset (cropped where it
    is larger), its boxes moved with it: a box keeping under half its area is ignored instead."""
    nh, nw = int(round(img.shape[1] * s)), int(round(img.shape[2] * s))
    z = F.interpolate(img[None], size=(nh, nw), mode="bilinear", align_corners=False)[0]
    ox = int(rng.integers(min(0, w - nw), max(0, w - nw) + 1))
    oy = int(rng.integers(min(0, h - nh), max(0, h - nh) + 1))
    canvas = torch.full((3, h, w), td.PAD_VALUE / 255.0)
    sx0, sy0 = max(0, -ox), max(0, -oy)
    dx0, dy0 = max(0, ox), max(0, oy)
    cw, ch = min(nw - sx0, w - dx0), min(nh - sy0, h - dy0)
    canvas[:, dy0 : dy0 + ch, dx0 : dx0 + cw] = z[:, sy0 : sy0 + ch, sx0 : sx0 + cw]
    boxes, ign = moved(boxes, s, ox, oy), moved(ign, s, ox, oy)
    (boxes, cut), (kept_ign, cut_ign) = clip_boxes(boxes, 0, 0, w, h), clip_boxes(ign, 0, 0, w, h)
    return canvas, boxes, np.concatenate([kept_ign, cut, cut_ign])


def augment(img: torch.Tensor, boxes: np.ndarray, ign: np.ndarray, rng: np.random.Generator):
    """One image [3, H, W] in 0..1 with boxes [k, 5]: flip, zoom/shift, then `td.colour_jitter`."""
    _, h, w = img.shape
    boxes, ign = boxes.copy(), ign.copy()
    if rng.random() < 0.5:
        img = img.flip(2)
        for b in (boxes, ign):
            b[:, [1, 3]] = w - b[:, [3, 1]]
    if rng.random() < 0.5:  # zoom in or out about a random point, padding with the letterbox grey
        s = float(np.exp(rng.uniform(np.log(0.7), np.log(2.0))))
        img, boxes, ign = place(img, boxes, ign, s, h, w, rng)
    return td.colour_jitter(img, rng), boxes, ign


def clip_boxes(b: np.ndarray, x0: float, y0: float, x1: float, y1: float):
    """Boxes [k, 5] clipped to a window: (those keeping over half their area, the other parts left in it)."""
    area0 = (b[:, 3] - b[:, 1]) * (b[:, 4] - b[:, 2])
    c = b.copy()
    c[:, [1, 3]] = c[:, [1, 3]].clip(x0, x1)
    c[:, [2, 4]] = c[:, [2, 4]].clip(y0, y1)
    area1 = (c[:, 3] - c[:, 1]) * (c[:, 4] - c[:, 2])
    keep = (area1 > 0.5 * np.maximum(area0, 1e-6)) & (c[:, 3] - c[:, 1] > 2) & (c[:, 4] - c[:, 2] > 2)
    return c[keep], c[~keep & (area1 > 0)]


def mosaic(images, boxes, ignores, picks, rng: np.random.Generator):
    """Four cached images [H, W, 3] (uint8) tiled about a random centre, each scaled by `MOSAIC_SCALE` and
    cropped at random into its quadrant (ultralytics' mosaic, on one canvas of the input size): new neighbours and
    scales for the few real photos. Returns ([3, H, W] in 0..1, boxes, ignored boxes)."""
    h, w = images[picks[0]].shape[:2]
    xc, yc = int(rng.uniform(*MOSAIC_CENTRE) * w), int(rng.uniform(*MOSAIC_CENTRE) * h)
    canvas = torch.full((3, h, w), td.PAD_VALUE / 255.0)
    kept, ign = [], []
    for q, i in enumerate(picks):
        qx0, qy0 = (0, xc)[q % 2], (0, yc)[q // 2]
        qw, qh = (xc, w - xc)[q % 2], (yc, h - yc)[q // 2]
        s = float(rng.uniform(*MOSAIC_SCALE))
        nh, nw = int(round(h * s)), int(round(w * s))
        img = torch.from_numpy(images[i]).permute(2, 0, 1).float() / 255.0
        img = F.interpolate(img[None], size=(nh, nw), mode="bilinear", align_corners=False, antialias=True)[0]
        sx = int(rng.integers(0, max(0, nw - qw) + 1))
        sy = int(rng.integers(0, max(0, nh - qh) + 1))
        cw, ch = min(qw, nw - sx), min(qh, nh - sy)
        canvas[:, qy0 : qy0 + ch, qx0 : qx0 + cw] = img[:, sy : sy + ch, sx : sx + cw]
        for src, dst in ((boxes[i], kept), (ignores[i], ign)):
            b = moved(src, s, qx0 - sx, qy0 - sy)
            k, rest = clip_boxes(b, qx0, qy0, qx0 + cw, qy0 + ch)
            dst.append(k)
            ign.append(rest)
    return canvas, np.concatenate(kept), np.concatenate(ign)


def evaluate(model, data, bs=16):
    model.eval()
    dets = []
    with torch.no_grad():
        for i in range(0, len(data["images"]), bs):
            x = torch.from_numpy(data["images"][i : i + bs]).permute(0, 3, 1, 2).float() / 255.0
            dist, logits, pts, strides = model(x)
            boxes = td.decode(dist, pts, strides)
            for b, l in zip(boxes, logits.sigmoid()):
                xywh = torch.cat([(b[:, :2] + b[:, 2:]) / 2, b[:, 2:] - b[:, :2]], 1)
                dets.append(td.postprocess(torch.cat([xywh, l], 1).T.numpy()))
    model.train()
    return [td.ap50(dets, data["boxes"], data["ignore"], c)[0] for c in range(td.NUM_CLASSES)]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", nargs="+", required=True, help="export folders to train on")
    ap.add_argument("--val", nargs="*", default=[], help="export folders to validate on")
    ap.add_argument("--imgsz", nargs=2, type=int, default=[288, 480], metavar=("H", "W"))
    ap.add_argument("--cache", default="/tmp/truss-det/cache", help="folder of the letterboxed-image caches")
    ap.add_argument("--minutes", type=float, default=40.0, help="training time budget")
    ap.add_argument("--iters", type=int, default=0, help="train this many iterations instead (the cosine over them; 0: the time budget)")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument(
        "--small", nargs=2, type=int, default=[224, 384], metavar=("H", "W"),
        help="size most batches are shrunk to (cheaper steps; a scale augmentation too)",
    )
    ap.add_argument("--small-share", type=float, default=0.75, help="share of batches trained at --small")
    ap.add_argument("--warmup", type=int, default=40, help="warm-up iterations")
    ap.add_argument("--real", default=None, help="tomato-plant-factory folder (images/, labels_yolo/: green, red)")
    ap.add_argument("--real-repeat", type=int, default=20, help="times each real photo is seen per pass over the sim data's share")
    ap.add_argument("--real-mosaic", type=float, default=0.0, help="share of real samples made a mosaic of four real photos")
    ap.add_argument("--folds", type=int, default=0, help="split the real photos into this many folds (by image, sorted names)")
    ap.add_argument("--fold", type=int, default=-1, help="the fold held out of training (-1: none)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="/tmp/truss-det/ckpt.pt")
    ap.add_argument("--init", default=None, help="start from this checkpoint's weights (a continued run)")
    ap.add_argument(
        "--init-onnx", default=None,
        help="start from the weights of an ONNX file export.py wrote (e.g. the bundled model of an earlier release)",
    )
    args = ap.parse_args()
    td.set_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    h, w = args.imgsz
    cache = Path(args.cache)
    t0 = time.time()
    train = td.build_cache(args.data, h, w, cache / f"train-{h}x{w}.npz")
    val = td.build_cache(args.val, h, w, cache / f"val-{h}x{w}.npz") if args.val else None
    n_sim = len(train["images"])
    labelled = [torch.ones(td.NUM_CLASSES)] * n_sim
    if args.real:
        real = td.build_cache([args.real], h, w, cache / f"real-{h}x{w}.npz", class_map=REAL_CLASSES, label_dir="labels_yolo")
        keep = [i for i in range(len(real["images"])) if args.folds <= 0 or i % args.folds != args.fold]
        held = [str(real["names"][i]) for i in range(len(real["images"])) if i not in keep]
        print(f"real: {len(keep)} photos trained on, {len(held)} held out: {' '.join(held)}", flush=True)
        reps = [i for i in keep for _ in range(args.real_repeat)]
        train = {
            "images": np.concatenate([train["images"], real["images"][reps]]),
            "boxes": list(train["boxes"]) + [real["boxes"][i] for i in reps],
            "ignore": list(train["ignore"]) + [real["ignore"][i] for i in reps],
        }
        no_truss = torch.tensor([0.0] + [1.0] * (td.NUM_CLASSES - 1))
        labelled = labelled + [no_truss] * len(reps)
    n = len(train["images"])
    counts = np.bincount(np.concatenate([b[:, 0] for b in train["boxes"]]).astype(int), minlength=3)
    print(f"train: {n} images, labels per class {counts.tolist()} (cache {time.time() - t0:.0f} s)", flush=True)

    model = td.TrussDet()
    if args.init:
        model.load_state_dict(torch.load(args.init, map_location="cpu")["model"])
    elif args.init_onnx:
        td.load_exported_onnx(model, args.init_onnx, h, w)
        calib = torch.from_numpy(train["images"][rng.choice(n, td.CALIB_IMAGES, replace=False)])
        td.reinflate_batchnorm(model, calib.permute(0, 3, 1, 2).float() / 255.0)
    print(f"params: {sum(p.numel() for p in model.parameters()) / 1e6:.3f} M", flush=True)
    ema = td.ema_copy(model)
    decay_params = [p for n_, p in model.named_parameters() if p.ndim > 1]
    other = [p for n_, p in model.named_parameters() if p.ndim <= 1]
    opt = torch.optim.AdamW([{"params": decay_params, "weight_decay": 5e-4}, {"params": other, "weight_decay": 0}], lr=args.lr)
    budget = args.minutes * 60.0
    start = time.time()
    it, epoch, warmup = 0, 0, args.warmup
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = False
    run = [0.0, 0.0]  # the losses summed since the last log line (across epochs: each line is 50 iterations)
    while not done:
        perm = rng.permutation(n)
        epoch += 1
        for bi in range(0, n - args.batch + 1, args.batch):
            frac = it / args.iters if args.iters > 0 else (time.time() - start) / budget
            if frac >= 1.0:
                done = True
                break
            lr = args.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * frac)))
            if it < warmup:
                lr *= (it + 1) / warmup
            for g in opt.param_groups:
                g["lr"] = lr
            idx = perm[bi : bi + args.batch]
            imgs, gts, igns = [], [], []
            lab = [labelled[i] for i in idx]
            for i in idx:
                if args.real_mosaic > 0 and i >= n_sim and rng.random() < args.real_mosaic:
                    picks = [i] + list(rng.integers(n_sim, n, 3))
                    x, b, ig = mosaic(train["images"], train["boxes"], train["ignore"], picks, rng)
                    x, b, ig = augment(x, b, ig, rng)
                else:
                    x = torch.from_numpy(train["images"][i]).permute(2, 0, 1).float() / 255.0
                    x, b, ig = augment(x, train["boxes"][i], train["ignore"][i], rng)
                imgs.append(x)
                gts.append(torch.from_numpy(np.ascontiguousarray(b, dtype=np.float32)))
                igns.append(torch.from_numpy(np.ascontiguousarray(ig, dtype=np.float32)))
            x = torch.stack(imgs)
            if rng.random() < args.small_share:
                sh, sw = args.small
                x = F.interpolate(x, size=(sh, sw), mode="bilinear", align_corners=False, antialias=True)
                scale = torch.tensor([1.0, sw / w, sh / h, sw / w, sh / h])
                gts = [g * scale for g in gts]
                igns = [g * scale for g in igns]
            cls_l, box_l = td.losses(model(x), gts, igns, labelled=lab)
            loss = cls_l + box_l
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            td.ema_update(ema, model, it)
            run[0] += float(cls_l.detach())
            run[1] += float(box_l.detach())
            it += 1
            if it % 50 == 0:
                el = time.time() - start
                print(
                    f"it {it} ep {epoch} {el / 60:.1f} min lr {lr:.2e} cls {run[0] / 50:.3f} box {run[1] / 50:.3f}"
                    f" ({el / it:.2f} s/it)",
                    flush=True,
                )
                run = [0.0, 0.0]
        torch.save({"model": ema.state_dict(), "imgsz": [h, w], "epoch": epoch, "iters": it}, out)
    print(f"trained {it} iterations ({epoch} epochs, {(time.time() - start) / 60:.1f} min) -> {out}", flush=True)
    if val is not None:
        aps = evaluate(ema, val)
        print("val AP50 " + ", ".join(f"{nm} {a:.3f}" for nm, a in zip(td.NAMES, aps)), flush=True)


if __name__ == "__main__":
    main()
