# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""Trains and exports truss-kpt, the keypoint refiner of `truss pick` (seed 001's five keypoints), on
`truss sim --export-yolo --task pose` folders, on the CPU, within a time budget.

    python tools/train/train_kpt.py --data /tmp/pkd/train-pose --minutes 45 --out /tmp/truss-pick/kpt.pt \
        --export ../../models/truss-kpt.onnx

The pose model finds each fruit and places its keypoints from a whole frame; the refiner looks again at
each fruit alone, top-down as SimpleBaseline does: a square crop around the fruit's box (side `MARGIN`
times the box's longer side), resampled to `CROP` x `CROP`, gives one heatmap per keypoint on a
`CROP / 4` grid, and each keypoint is the heatmap's soft-argmax (integral regression), in crop units.

Training samples each labelled fruit with its box jittered (the pose model's boxes are off by a few
per cent), flips half of them (keypoints swapped by `flip_idx`) and jitters colours; the loss is L1 in
crop units over the labelled keypoints (COCO visibility 1 and 2). The export takes `BATCH` crops side by
side as one `[1, 3, CROP, CROP * BATCH]` image (truss feeds models `[1, 3, H, W]`) and gives
`[1, BATCH, 5, 2]`: each keypoint's x, y in its crop, 0..1.
"""

from __future__ import annotations

import argparse
import copy
import math
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import truss_det as td

KEYPOINTS = 5  # seed 001: p1, p2 (calyx ring), bottom, left, right
FLIP_IDX = [1, 0, 2, 4, 3]
CROP = 64  # crop side, pixels: a close-up fruit of 100-200 px keeps 2-4 source pixels per crop pixel
MARGIN = 1.25  # crop side / the box's longer side: room for a box a few per cent off
BATCH = 1  # crops per run: tract runs several crops side by side slower per crop than one at a time (docs/pick.md, speed)
JITTER_SHIFT = 0.05  # box centre jitter, s.d. in box sides
JITTER_SCALE = 0.08  # box size jitter, s.d. of its log
MIN_SIDE = 10.0  # fruit boxes smaller than this (pixels) are not trained on
# Crops whose statistics the BatchNorms take when starting from an ONNX file (`--init-onnx`): a training
# batch's worth, so training mode starts close to the exported function (as truss_det.CALIB_IMAGES).
CALIB_CROPS = 128


def conv(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class KptNet(nn.Module):
    """A small encoder-decoder: 64 -> 32 -> 16 -> 8 -> 4, back up to 16 with skips, 5 heatmaps at 16 x 16
    (about 31 M multiply-adds per crop)."""

    def __init__(self):
        super().__init__()
        self.s2 = nn.Sequential(conv(3, 16, 2), conv(16, 16))
        self.s4 = nn.Sequential(conv(16, 32, 2), conv(32, 32))
        self.s8 = nn.Sequential(conv(32, 64, 2), conv(64, 64), conv(64, 64))
        self.s16 = nn.Sequential(conv(64, 96, 2), conv(96, 96))
        self.u8 = conv(96 + 64, 64)
        self.u4 = conv(64 + 32, 48)
        self.head = nn.Conv2d(48, KEYPOINTS, 1)

    def forward(self, x):
        a = self.s4(self.s2(x))
        b = self.s8(a)
        c = self.s16(b)
        b = self.u8(torch.cat([F.interpolate(c, scale_factor=2.0, mode="nearest"), b], 1))
        a = self.u4(torch.cat([F.interpolate(b, scale_factor=2.0, mode="nearest"), a], 1))
        return soft_argmax(self.head(a))


def soft_argmax(h: torch.Tensor) -> torch.Tensor:
    """[N, K, G, G] logits -> [N, K, 2] expected cell centres, in 0..1 of the crop."""
    n, k, g, _ = h.shape
    p = torch.softmax(h.reshape(n, k, g * g), -1).reshape(n, k, g, g)
    c = (torch.arange(g, dtype=h.dtype) + 0.5) / g
    return torch.stack([(p.sum(2) * c).sum(-1), (p.sum(3) * c).sum(-1)], -1)


class Exported(nn.Module):
    """`[1, 3, CROP, CROP * BATCH]` (crops side by side, RGB 0..1) -> `[1, BATCH, 5, 2]`."""

    def __init__(self, net: KptNet):
        super().__init__()
        self.net = net

    def forward(self, x):
        x = x.reshape(3, CROP, BATCH, CROP).permute(2, 0, 1, 3)
        return self.net(x).reshape(1, BATCH, KEYPOINTS, 2)


def crop(img: np.ndarray, x0: float, y0: float, side: float) -> np.ndarray:
    """The square [x0, x0 + side) x [y0, y0 + side) of `img` (HxWx3 uint8; pixel i spans [i, i + 1)),
    bilinear, CROP x CROP, zero outside: the sampling truss-pipeline's `pick_refine::sample_crop` does."""
    h, w, _ = img.shape
    t = (np.arange(CROP) + 0.5) * (side / CROP) - 0.5
    xs, ys = x0 + t, y0 + t
    xi, yi = np.floor(xs).astype(int), np.floor(ys).astype(int)
    fx, fy = (xs - xi)[None, :, None], (ys - yi)[:, None, None]

    def at(yy, xx):
        ok = ((yy >= 0) & (yy < h))[:, None] & ((xx >= 0) & (xx < w))[None, :]
        v = img[np.clip(yy, 0, h - 1)][:, np.clip(xx, 0, w - 1)].astype(np.float32)
        return v * ok[..., None]

    top = at(yi, xi) * (1 - fx) + at(yi, xi + 1) * fx
    bot = at(yi + 1, xi) * (1 - fx) + at(yi + 1, xi + 1) * fx
    return top * (1 - fy) + bot * fy


def load(folder: str):
    """Every image of an export folder (HxWx3 uint8) and its fruit: (image, box xyxy, keypoints [5, 3] px)."""
    from PIL import Image

    images, fruit = [], []
    for f in sorted((Path(folder) / "images").glob("*.png")):
        with Image.open(f) as im:
            a = np.asarray(im.convert("RGB"))
        h, w, _ = a.shape
        lab = f.parent.parent / "labels" / (f.stem + ".txt")
        for line in lab.read_text().splitlines() if lab.exists() else []:
            r = np.array(line.split(), np.float32)
            cx, cy, bw, bh = r[1] * w, r[2] * h, r[3] * w, r[4] * h
            k = r[5:].reshape(KEYPOINTS, 3).copy()
            k[:, 0] *= w
            k[:, 1] *= h
            if max(bw, bh) >= MIN_SIDE and (k[:, 2] > 0).sum() >= 2:
                fruit.append((len(images), np.array([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2]), k))
        images.append(a)
    return images, fruit


def batch(images, fruit, idx, rng):
    """Crops and targets of `fruit[idx]`: boxes jittered, half flipped, colours jittered."""
    xs, ts, ms = [], [], []
    for i in idx:
        im, b, k = fruit[i]
        s = max(b[2] - b[0], b[3] - b[1])
        cx = (b[0] + b[2]) / 2 + rng.normal(0, JITTER_SHIFT) * s
        cy = (b[1] + b[3]) / 2 + rng.normal(0, JITTER_SHIFT) * s
        side = MARGIN * s * math.exp(rng.normal(0, JITTER_SCALE))
        x0, y0 = cx - side / 2, cy - side / 2
        c = crop(images[im], x0, y0, side)
        t = np.stack([(k[:, 0] - x0) / side, (k[:, 1] - y0) / side], 1)
        m = (k[:, 2] > 0).astype(np.float32)
        if rng.random() < 0.5:
            c = c[:, ::-1]
            t = t[FLIP_IDX]
            t[:, 0] = 1.0 - t[:, 0]
            m = m[FLIP_IDX]
        x = torch.from_numpy(np.ascontiguousarray(c, dtype=np.float32)).permute(2, 0, 1) / 255.0
        xs.append(td.colour_jitter(x, rng).clamp(0, 1))
        ts.append(t)
        ms.append(m)
    return torch.stack(xs), torch.from_numpy(np.array(ts, np.float32)), torch.from_numpy(np.array(ms))


def evaluate(net, images, fruit, rng, n=2000):
    """Median keypoint error (box sides) and PCK@0.05 on `n` fruit, boxes jittered as in training."""
    net.eval()
    idx = rng.choice(len(fruit), min(n, len(fruit)), replace=False)
    errs = []
    with torch.no_grad():
        for j in range(0, len(idx), 256):
            x, t, m = batch(images, fruit, idx[j : j + 256], rng)
            d = (net(x) - t).norm(dim=-1) * MARGIN
            errs.append(d[m > 0])
    e = torch.cat(errs)
    return float(e.median()), float((e < 0.05).float().mean())


def export(net: KptNet, out: Path) -> None:
    """Writes the ONNX refiner with its metadata, checked against torch by onnxruntime."""
    import onnxruntime as ort

    graph = Exported(copy.deepcopy(net).eval()).eval()
    x = torch.rand(1, 3, CROP, CROP * BATCH)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(graph, (x,), str(out), opset_version=12, input_names=["images"], output_names=["keypoints"],
                      do_constant_folding=True, dynamo=False)
    meta = {
        "description": "truss-kpt: truss's keypoint refiner for seed 001's five fruit keypoints (tools/train)",
        "author": "truss",
        "license": "MIT OR Apache-2.0",
        "task": "keypoint-refine",
        "crop": str(CROP),
        "margin": str(MARGIN),
        "batch": str(BATCH),
        "kpt_shape": f"[{KEYPOINTS}, 2]",
    }
    td.write_onnx_metadata(str(out), meta, "truss tools/train/train_kpt.py")
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    err = float(np.abs(sess.run(None, {"images": x.numpy()})[0] - graph(x).detach().numpy()).max())
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB); onnxruntime vs torch max |diff| {err:.2e}", flush=True)
    assert err < 1e-4, "onnxruntime disagrees with torch"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="an export folder (truss sim --export-yolo --task pose)")
    ap.add_argument("--val", default=None, help="an export folder to report the error on")
    ap.add_argument("--minutes", type=float, default=45.0, help="0 with --init and --export: export only")
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--init-onnx", default=None, help="continue from a refiner this script exported (BatchNorm folded)")
    td.add_run_args(ap)
    args = ap.parse_args()
    rng = td.start_run(args)
    if args.minutes <= 0 and args.init and args.export:  # export a checkpoint as it is
        net = KptNet()
        net.load_state_dict(torch.load(args.init, map_location="cpu")["model"])
        export(net, Path(args.export))
        return
    t0 = time.time()
    images, fruit = load(args.data)
    val = load(args.val) if args.val else None
    print(f"{len(images)} images, {len(fruit)} fruit ({time.time() - t0:.0f} s)", flush=True)
    net = KptNet()
    if args.init:
        net.load_state_dict(torch.load(args.init, map_location="cpu")["model"])
    elif args.init_onnx:
        td.load_exported_onnx(net, args.init_onnx, CROP, CROP * BATCH, graph=Exported(net))
        calib, _, _ = batch(images, fruit, rng.integers(0, len(fruit), CALIB_CROPS), rng)
        td.reinflate_batchnorm(net, calib)
        if val:
            med, pck = evaluate(net, *val, np.random.default_rng(1))
            print(f"{args.init_onnx}: val median {med:.4f} box sides, pck05 {pck:.3f}", flush=True)
    print(f"params: {sum(p.numel() for p in net.parameters()) / 1e6:.3f} M", flush=True)
    ema = td.ema_copy(net)
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=5e-4)
    budget, start, it, run = args.minutes * 60.0, time.time(), 0, 0.0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    while (frac := (time.time() - start) / budget) < 1.0:
        lr = args.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * frac))) * min(1.0, (it + 1) / 50)
        for g in opt.param_groups:
            g["lr"] = lr
        net.train()
        x, t, m = batch(images, fruit, rng.integers(0, len(fruit), args.batch), rng)
        loss = ((net(x) - t).abs().sum(-1) * m).sum() / m.sum().clamp(min=1)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        td.ema_update(ema, net, it)
        run += float(loss.detach())
        it += 1
        if it % 100 == 0:
            el = time.time() - start
            line = f"it {it} {el / 60:.1f} min lr {lr:.2e} loss {run / 100:.4f} ({el / it:.2f} s/it)"
            if val and it % 500 == 0:
                med, pck = evaluate(ema, *val, np.random.default_rng(1))
                line += f" val median {med:.4f} pck05 {pck:.3f}"
                torch.save({"model": ema.state_dict(), "iters": it}, out)
            print(line, flush=True)
            run = 0.0
    torch.save({"model": ema.state_dict(), "iters": it}, out)
    print(f"trained {it} iterations ({(time.time() - start) / 60:.1f} min) -> {out}", flush=True)
    if val:
        med, pck = evaluate(ema, *val, np.random.default_rng(1))
        print(f"val median {med:.4f} box sides, pck05 {pck:.3f}", flush=True)
    if args.export:
        export(ema, Path(args.export))


if __name__ == "__main__":
    main()
