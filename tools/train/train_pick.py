# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""Trains and exports truss's picking models (`pick_nets`) on `truss sim --export-yolo --task pose|seg`
folders, on the CPU, within a time budget.

    python tools/train/train_pick.py --task pose --data /tmp/pkd/train-pose --imgsz 384 512 \
        --minutes 40 --out /tmp/truss-pick/pose.pt --export ../../models/truss-pose.onnx

The learning rate follows a cosine over the budget. Letterboxed images (and, for seg, each pedicel's
coverage of the prototype grid) are cached once in an .npz (`--cache`). Augmentation: horizontal flip
(keypoints swapped by `flip_idx`), a light's colour cast, brightness, contrast, saturation, blur, noise.
`--export` writes the ONNX file in the ultralytics layout and checks it against torch with onnxruntime.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import torch

import pick_nets as pn
import truss_det as td
from evalkit import letterbox, read_yolo, yolo_to_xyxy



def read_rows(path: Path):
    """The float rows of a label file (ragged for polygons)."""
    if not path.exists():
        return []
    return [np.array(l.split(), np.float32) for l in path.read_text().splitlines() if l.strip()]


def coverage(poly: np.ndarray, h: int, w: int) -> np.ndarray:
    """A polygon's (input pixels) coverage of each prototype pixel, uint8 0..255."""
    from PIL import Image, ImageDraw

    im = Image.new("L", (w, h), 0)
    ImageDraw.Draw(im).polygon([tuple(p) for p in poly], fill=255, outline=255)
    a = np.asarray(im, np.float32).reshape(h // pn.PROTO_STRIDE, pn.PROTO_STRIDE, w // pn.PROTO_STRIDE, pn.PROTO_STRIDE)
    return a.mean((1, 3)).astype(np.uint8)


def build(folder: str, task: str, h: int, w: int, cache: Path):
    """Every image of an export folder letterboxed to h x w with its labels in input pixels."""
    from PIL import Image

    if cache.exists():
        z = np.load(cache, allow_pickle=True)
        return {k: (z[k] if k == "images" else list(z[k])) for k in z.files}
    files = sorted((Path(folder) / "images").glob("*.png"))
    images = np.zeros((len(files), h, w, 3), np.uint8)
    boxes, extra, ignore = [], [], []
    for i, f in enumerate(files):
        with Image.open(f) as im:
            w0, h0 = im.size
            images[i], r, left, top = letterbox(im.convert("RGB"), h, w)
        rows = read_rows(f.parent.parent / "labels" / (f.stem + ".txt"))
        b, e = [], []
        for row in rows:
            if task == "pose":
                k = row[5:].reshape(pn.KEYPOINTS, 3).copy()
                k[:, 0] = k[:, 0] * w0 * r + left
                k[:, 1] = k[:, 1] * h0 * r + top
                xyxy = yolo_to_xyxy(row[None, :5], w0, h0, r, left, top)[0]
                e.append(k)
            else:
                poly = row[1:].reshape(-1, 2) * [w0 * r, h0 * r] + [left, top]
                xyxy = np.concatenate([poly.min(0), poly.max(0)])
                e.append(coverage(poly, h, w))
            b.append(np.concatenate([row[:1], xyxy]))
        boxes.append(np.array(b, np.float32).reshape(-1, 5))
        if task == "pose":
            extra.append(np.array(e, np.float32).reshape(-1, pn.KEYPOINTS, 3))
        else:
            extra.append(np.array(e, np.uint8).reshape(-1, h // pn.PROTO_STRIDE, w // pn.PROTO_STRIDE))
        lab = read_yolo(f.parent.parent / "ignore" / (f.stem + ".txt"))
        ignore.append(np.concatenate([lab[:, :1], yolo_to_xyxy(lab, w0, h0, r, left, top)], 1).astype(np.float32))
    obj = lambda v: np.array(v + [None], dtype=object)[:-1]  # noqa: E731
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, images=images, boxes=obj(boxes), extra=obj(extra), ignore=obj(ignore))
    return {"images": images, "boxes": boxes, "extra": extra, "ignore": ignore}


def augment(img, boxes, extra, ign, task, rng):
    """Flip (keypoints swapped by flip_idx), then `td.colour_jitter`."""
    _, h, w = img.shape
    boxes, ign = boxes.copy(), ign.copy()
    extra = extra.copy() if task == "pose" else extra
    if rng.random() < 0.5:
        img = img.flip(2)
        for b in (boxes, ign):
            b[:, [1, 3]] = w - b[:, [3, 1]]
        if task == "pose":
            extra = extra[:, pn.FLIP_IDX]
            extra[..., 0] = np.where(extra[..., 2] > 0, w - extra[..., 0], 0.0)
        else:
            extra = extra[:, :, ::-1]
    return td.colour_jitter(img, rng), boxes, extra, ign


def export(model: pn.PickNet, h: int, w: int, out: Path) -> None:
    """Writes the ultralytics pose / seg ONNX layout with metadata, checked against torch by onnxruntime."""
    import onnxruntime as ort

    model.eval()
    graph = pn.Exported(model, h, w).eval()
    x = torch.rand(1, 3, h, w)
    seg = model.task == "seg"
    outputs = ["output0", "output1"] if seg else ["output0"]
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(graph, (x,), str(out), opset_version=12, input_names=["images"], output_names=outputs,
                      do_constant_folding=True, dynamo=False)
    names = pn.SEG_NAMES if seg else pn.POSE_NAMES
    meta = {
        "description": f"truss-{model.task}: truss's own {'pedicel segmentation' if seg else 'fruit pose (seed 001, 5 keypoints)'} model (tools/train)",
        "author": "truss",
        "license": "MIT OR Apache-2.0",
        "task": "segment" if seg else "pose",
        "stride": str(max(td.STRIDES)),
        "imgsz": f"[{h}, {w}]",
        "names": "{" + ", ".join(f"{i}: '{n}'" for i, n in enumerate(names)) + "}",
        "batch": "1",
    }
    if not seg:
        meta["kpt_shape"] = f"[{pn.KEYPOINTS}, 3]"
    td.write_onnx_metadata(str(out), meta, "truss tools/train/train_pick.py")
    so = ort.SessionOptions()
    so.intra_op_num_threads = 2
    sess = ort.InferenceSession(str(out), so, providers=["CPUExecutionProvider"])
    ref = graph(x)
    ref = [r.detach().numpy() for r in (ref if seg else (ref,))]
    got = sess.run(None, {"images": x.numpy()})
    err = max(float(np.abs(g - r).max()) for g, r in zip(got, ref))
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB, outputs {[list(g.shape) for g in got]}); "
          f"onnxruntime vs torch max |diff| {err:.2e}", flush=True)
    assert err < 1e-2, "onnxruntime disagrees with torch"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=["pose", "seg"], required=True)
    ap.add_argument("--data", required=True, help="an export folder (truss sim --export-yolo --task T)")
    ap.add_argument("--imgsz", nargs=2, type=int, default=[384, 512], metavar=("H", "W"))
    ap.add_argument("--cache", default="/tmp/truss-pick/cache")
    ap.add_argument("--minutes", type=float, default=40.0)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--warmup", type=int, default=40)
    ap.add_argument("--init-onnx", default=None, help="continue from a model export_pick.py or --export wrote")
    td.add_run_args(ap)
    args = ap.parse_args()
    rng = td.start_run(args)
    h, w = args.imgsz
    t0 = time.time()
    data = build(args.data, args.task, h, w, Path(args.cache) / f"{args.task}-{h}x{w}.npz")
    n = len(data["images"])
    print(f"{args.task}: {n} images, {sum(len(b) for b in data['boxes'])} labels (cache {time.time() - t0:.0f} s)", flush=True)
    model = pn.PickNet(args.task)
    if args.init:
        model.load_state_dict(torch.load(args.init, map_location="cpu")["model"])
    elif args.init_onnx:
        oh, ow = td.onnx_imgsz(args.init_onnx)
        td.load_exported_onnx(model, args.init_onnx, oh, ow, graph=pn.Exported(model, oh, ow))
        calib = torch.from_numpy(data["images"][rng.choice(n, td.CALIB_IMAGES, replace=False)])
        td.reinflate_batchnorm(model, calib.permute(0, 3, 1, 2).float() / 255.0)
    print(f"params: {sum(p.numel() for p in model.parameters()) / 1e6:.3f} M", flush=True)
    ema = td.ema_copy(model)
    decay = [p for p in model.parameters() if p.ndim > 1]
    other = [p for p in model.parameters() if p.ndim <= 1]
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": 5e-4}, {"params": other, "weight_decay": 0}], lr=args.lr)
    budget, start, it, epoch, done = args.minutes * 60.0, time.time(), 0, 0, False
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    run = np.zeros(3)  # the losses summed since the last log line (across epochs: each line is 25 iterations)
    while not done:
        epoch += 1
        perm = rng.permutation(n)
        for bi in range(0, n - args.batch + 1, args.batch):
            frac = (time.time() - start) / budget
            if frac >= 1.0:
                done = True
                break
            lr = args.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * frac))) * min(1.0, (it + 1) / args.warmup)
            for g in opt.param_groups:
                g["lr"] = lr
            imgs, gts, extras, igns = [], [], [], []
            for i in perm[bi : bi + args.batch]:
                x = torch.from_numpy(data["images"][i]).permute(2, 0, 1).float() / 255.0
                x, b, e, ig = augment(x, data["boxes"][i], data["extra"][i], data["ignore"][i], args.task, rng)
                imgs.append(x)
                gts.append(torch.from_numpy(np.ascontiguousarray(b)))
                e = np.ascontiguousarray(e, dtype=np.float32)
                extras.append(torch.from_numpy(e if args.task == "pose" else e / 255.0))
                igns.append(torch.from_numpy(np.ascontiguousarray(ig)))
            kw = {"kpts": extras} if args.task == "pose" else {"masks": extras}
            losses = pn.pick_losses(model(torch.stack(imgs)), gts, igns, **kw)
            loss = sum(losses)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            td.ema_update(ema, model, it)
            run += [float(l.detach()) for l in losses]
            it += 1
            if it % 25 == 0:
                el = time.time() - start
                c, b, t = run / 25
                print(f"it {it} ep {epoch} {el / 60:.1f} min lr {lr:.2e} cls {c:.3f} box {b:.3f} {args.task} {t:.3f} "
                      f"({el / it:.2f} s/it)", flush=True)
                run[:] = 0
        torch.save({"model": ema.state_dict(), "imgsz": [h, w], "task": args.task, "iters": it}, out)
    print(f"trained {it} iterations ({(time.time() - start) / 60:.1f} min) -> {out}", flush=True)
    if args.export:
        export(ema, h, w, Path(args.export))


if __name__ == "__main__":
    main()
