# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""truss's own small detector: model, box coding, assignment and losses (the numpy half — letterbox,
dataset cache, NMS, AP50 — is `evalkit`, re-exported here).

An anchor-free, FCOS-style single-stage detector written for truss (no third-party detector code):
a plain conv/BN/SiLU backbone with residual blocks (strides 2..32), a top-down FPN over strides 8, 16
and 32, one shared-weight-free head per level predicting 4 box distances (left, top, right, bottom, in
units of the level's stride, through softplus) and 3 class logits. Training assigns each ground-truth
box to the points of one level (by box size) inside its box and within a radius of its centre
(centre sampling); losses are GIoU for boxes and a quality focal loss for classes (the target of a
positive point is the IoU of its predicted box), so the class probability also ranks box quality and
no objectness is needed. The exported graph decodes boxes and applies the sigmoid itself and emits the
ultralytics detect layout `[1, 4 + 3, N]` (cx, cy, w, h in input pixels, then class probabilities).
"""

from __future__ import annotations

import copy
import math
import os

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from evalkit import (  # noqa: F401 (re-exported for train.py and export.py)
    NAMES,
    PAD_VALUE,
    ap50,
    build_cache,
    iou_matrix,
    letterbox,
    letterbox_params,
    nms,
    onnx_imgsz,
    postprocess,
    read_yolo,
    yolo_to_xyxy,
)

NUM_CLASSES = len(NAMES)
STRIDES = (8, 16, 32)
# Box sizes (longest side, input pixels) each level is responsible for: small fruit at stride 8,
# large fruit and small trusses at 16, trusses at 32.
LEVEL_RANGES = ((0.0, 48.0), (48.0, 112.0), (112.0, 1e9))
CENTRE_RADIUS = 2.5  # centre sampling radius, in strides (FCOS)


# ----------------------------------------------------------------------------------------------- model
def conv(c1: int, c2: int, k: int = 3, s: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c1, c2, k, s, k // 2, bias=False), nn.BatchNorm2d(c2), nn.SiLU())


class Res(nn.Module):
    """Residual block: 1x1 squeeze, 3x3, added back."""

    def __init__(self, c: int):
        super().__init__()
        self.a = conv(c, c // 2, 1)
        self.b = conv(c // 2, c, 3)

    def forward(self, x):
        return x + self.b(self.a(x))


class TrussDet(nn.Module):
    """The detector; `pick_nets` reuses it with other classes (`nc`) and `extra` channels per point
    (keypoints, mask coefficients) after the box and class rows."""

    def __init__(self, width=(16, 32, 64, 96, 128), neck=64, nc=NUM_CLASSES, extra=0):
        super().__init__()
        self.nc, self.extra = nc, extra
        c0, c1, c2, c3, c4 = width
        self.stem = nn.Sequential(conv(3, c0, 3, 2), conv(c0, c1, 3, 2), Res(c1))  # stride 4
        self.s8 = nn.Sequential(conv(c1, c2, 3, 2), Res(c2), Res(c2))
        self.s16 = nn.Sequential(conv(c2, c3, 3, 2), Res(c3), Res(c3))
        self.s32 = nn.Sequential(conv(c3, c4, 3, 2), Res(c4), Res(c4))
        self.lat8, self.lat16, self.lat32 = conv(c2, neck, 1), conv(c3, neck, 1), conv(c4, neck, 1)
        self.fuse8, self.fuse16 = conv(neck, neck, 3), conv(neck, neck, 3)
        self.heads = nn.ModuleList(
            [nn.Sequential(conv(neck, neck, 3), nn.Conv2d(neck, 4 + nc + extra, 1)) for _ in STRIDES]
        )
        prior = 0.01  # initial class probability (focal-loss bias init)
        for h in self.heads:
            nn.init.constant_(h[-1].bias[4 : 4 + nc], -math.log((1 - prior) / prior))
            nn.init.constant_(h[-1].bias[:4], 0.5)
            nn.init.constant_(h[-1].bias[4 + nc :], 0.0)

    def pyramid(self, x):
        """The FPN's levels at strides 8, 16 and 32."""
        x = self.stem(x)
        f8 = self.s8(x)
        f16 = self.s16(f8)
        f32 = self.s32(f16)
        p32 = self.lat32(f32)
        p16 = self.fuse16(self.lat16(f16) + F.interpolate(p32, scale_factor=2.0, mode="nearest"))
        p8 = self.fuse8(self.lat8(f8) + F.interpolate(p16, scale_factor=2.0, mode="nearest"))
        return p8, p16, p32

    def features(self, x):
        return [h(p) for h, p in zip(self.heads, self.pyramid(x))]

    def forward(self, x):
        """Raw outputs flattened over levels: dist [B, N, 4] (strides), cls logits [B, N, C], and the
        points [N, 2] and strides [N] (input pixels)."""
        flat, pts, strides = flatten_levels(self.features(x))
        return flat[..., :4], flat[..., 4 : 4 + self.nc], pts, strides


def flatten_levels(outs):
    """Per-level head outputs [B, C, h, w] as rows [B, N, C] over the levels, with each point's centre
    [N, 2] and stride [N] in input pixels."""
    rows, pts, strides = [], [], []
    for o, s in zip(outs, STRIDES):
        _, _, h, w = o.shape
        rows.append(o.flatten(2).transpose(1, 2))
        ys, xs = torch.meshgrid(
            torch.arange(h, dtype=torch.float32), torch.arange(w, dtype=torch.float32), indexing="ij"
        )
        pts.append(torch.stack([(xs.flatten() + 0.5) * s, (ys.flatten() + 0.5) * s], 1))
        strides.append(torch.full((h * w,), float(s)))
    return torch.cat(rows, 1), torch.cat(pts, 0), torch.cat(strides, 0)


def export_boxes(dist, px, py, strides):
    """The exported graph's boxes: distance rows [1, 4, N] (stride units, before softplus) to cx, cy, w, h
    [1, 4, N] in input pixels, for points px, py and strides of shape [1, 1, N]."""
    d = F.softplus(dist) * strides
    x1, y1, x2, y2 = px - d[:, 0:1], py - d[:, 1:2], px + d[:, 2:3], py + d[:, 3:4]
    return torch.cat([(x1 + x2) * 0.5, (y1 + y2) * 0.5, x2 - x1, y2 - y1], 1)


def decode(dist, pts, strides):
    """Distances (stride units, before softplus) to xyxy boxes in input pixels."""
    d = F.softplus(dist) * strides[None, :, None]
    x1y1 = pts[None] - d[..., :2]
    x2y2 = pts[None] + d[..., 2:]
    return torch.cat([x1y1, x2y2], -1)


class Exported(nn.Module):
    """The graph that is exported: image [1, 3, H, W] in 0..1 to [1, 4 + C, N] (cx, cy, w, h, probs)."""

    def __init__(self, model: TrussDet, h: int, w: int):
        super().__init__()
        self.model = model
        # The points and strides are constants of the input size.
        with torch.no_grad():
            _, _, pts, strides = model(torch.zeros(1, 3, h, w))
        self.register_buffer("pts", pts)
        self.register_buffer("strides", strides[:, None])

    def forward(self, x):
        outs = self.model.features(x)
        flat = torch.cat([o.flatten(2) for o in outs], 2)  # 1, 7, N
        px, py = self.pts[:, 0][None, None], self.pts[:, 1][None, None]
        box = export_boxes(flat[:, :4], px, py, self.strides.T[None])
        return torch.cat([box, torch.sigmoid(flat[:, 4:])], 1)


# Images whose statistics the BatchNorms take when starting from an ONNX file (`--init-onnx` of train.py
# and train_pick.py): with 16, check_init_onnx.py found training mode within 1.2e-3 px of the exported
# model; 32 is twice that, still one batch on the CPU.
CALIB_IMAGES = 32


def load_exported_onnx(model: nn.Module, path: str, h: int, w: int, graph: nn.Module | None = None) -> None:
    """Loads the weights of an ONNX file this script exported (BatchNorm folded into the convolutions)
    back into `model`. Each folded conv's bias goes into its BatchNorm's shift, the BatchNorm itself set
    to the identity, so `model` in eval mode computes the ONNX graph. Convolutions are paired in the
    order the export traced them; their shapes must agree. `graph` is the exported module wrapping
    `model`, run on a `[1, 3, h, w]` input to find that order (default: truss-det's `Exported`)."""
    import onnx
    from onnx import numpy_helper

    g = onnx.load(path).graph
    inits = {i.name: numpy_helper.to_array(i).copy() for i in g.initializer}
    folded = [[inits[n] for n in node.input[1:]] for node in g.node if node.op_type == "Conv"]
    graph = (graph if graph is not None else Exported(model, h, w)).eval()
    called = []
    hooks = [m.register_forward_hook(lambda m, i, o: called.append(m)) for m in model.modules() if isinstance(m, nn.Conv2d)]
    with torch.no_grad():
        graph(torch.zeros(1, 3, h, w))
    for hk in hooks:
        hk.remove()
    # Each Conv2d is followed by its BatchNorm in `conv()`; the heads' last 1x1 convs have their own bias.
    bn_of = {}
    for m in model.modules():
        if isinstance(m, nn.Sequential):
            for a, b in zip(list(m)[:-1], list(m)[1:]):
                if isinstance(a, nn.Conv2d) and isinstance(b, nn.BatchNorm2d):
                    bn_of[a] = b
    if len(called) != len(folded):
        raise ValueError(f"{path}: {len(folded)} convolutions, the model has {len(called)}")
    with torch.no_grad():
        for conv_m, (wt, *bias) in zip(called, folded):
            if tuple(conv_m.weight.shape) != wt.shape:
                raise ValueError(f"{path}: conv of shape {wt.shape} where the model has {tuple(conv_m.weight.shape)}")
            conv_m.weight.copy_(torch.from_numpy(wt))
            b = torch.from_numpy(bias[0]) if bias else torch.zeros(wt.shape[0])
            if conv_m in bn_of:
                bn = bn_of[conv_m]
                bn.weight.fill_(1.0)
                bn.bias.copy_(b)
                bn.running_mean.zero_()
                bn.running_var.fill_(1.0 - bn.eps)
            else:
                conv_m.bias.copy_(b)


def reinflate_batchnorm(model: nn.Module, images: torch.Tensor) -> None:
    """Gives every identity BatchNorm (after `load_exported_onnx`) the statistics of its input on
    `images` while keeping the function: running mean m and variance v, scale sqrt(v + eps) and shift
    m + the old shift. In training mode a batch with those statistics then computes what eval mode
    does, so training continues from the exported model instead of from a renormalised one."""
    stats = {}
    bns = [m for m in model.modules() if isinstance(m, nn.BatchNorm2d)]
    hooks = [
        m.register_forward_hook(lambda m, i, o: stats.__setitem__(m, (i[0].mean((0, 2, 3)), i[0].var((0, 2, 3)))))
        for m in bns
    ]
    model.eval()
    with torch.no_grad():
        model(images)
        for m in bns:
            mean, var = stats[m]
            m.running_mean.copy_(mean)
            m.running_var.copy_(var)
            m.bias.add_(mean)
            m.weight.copy_((var + m.eps).sqrt())
    for hk in hooks:
        hk.remove()
    model.train()


# ------------------------------------------------------------------------------------------ training
def box_iou_pairs(a, b):
    """IoU and GIoU of matching rows of xyxy tensors."""
    lt = torch.max(a[:, :2], b[:, :2])
    rb = torch.min(a[:, 2:], b[:, 2:])
    inter = (rb - lt).clamp(min=0).prod(1)
    area_a = (a[:, 2:] - a[:, :2]).clamp(min=0).prod(1)
    area_b = (b[:, 2:] - b[:, :2]).clamp(min=0).prod(1)
    union = area_a + area_b - inter + 1e-7
    iou = inter / union
    elt = torch.min(a[:, :2], b[:, :2])
    erb = torch.max(a[:, 2:], b[:, 2:])
    enc = (erb - elt).clamp(min=0).prod(1) + 1e-7
    return iou, iou - (enc - union) / enc


def assign(pts, strides, gt):
    """FCOS assignment with centre sampling for one image. gt: [k, 5] (cls, x1, y1, x2, y2). Returns
    the index of the assigned gt per point (-1 for background)."""
    n = pts.shape[0]
    if gt.shape[0] == 0:
        return torch.full((n,), -1, dtype=torch.long)
    box = gt[:, 1:]
    x, y = pts[:, 0:1], pts[:, 1:2]
    inside = (x > box[None, :, 0]) & (x < box[None, :, 2]) & (y > box[None, :, 1]) & (y < box[None, :, 3])
    cx, cy = (box[:, 0] + box[:, 2]) / 2, (box[:, 1] + box[:, 3]) / 2
    rad = CENTRE_RADIUS * strides[:, None]
    near = ((x - cx[None]).abs() < rad) & ((y - cy[None]).abs() < rad)
    size = torch.max(box[:, 2] - box[:, 0], box[:, 3] - box[:, 1])
    level_ok = torch.zeros_like(inside)
    for s, (lo, hi) in zip(STRIDES, LEVEL_RANGES):
        on = strides == s
        ok = (size >= lo) & (size < hi)
        level_ok |= on[:, None] & ok[None, :]
    cand = inside & near & level_ok
    area = ((box[:, 2] - box[:, 0]) * (box[:, 3] - box[:, 1]))[None].expand(n, -1)
    area = torch.where(cand, area, torch.full_like(area, float("inf")))
    best_area, best = area.min(1)
    best[torch.isinf(best_area)] = -1
    # Boxes that got no point (tiny ones between grid points): give them their nearest point on their level.
    got = torch.zeros(gt.shape[0], dtype=torch.bool)
    got[best[best >= 0]] = True
    for j in torch.nonzero(~got).flatten().tolist():
        lvl = next(s for s, (lo, hi) in zip(STRIDES, LEVEL_RANGES) if lo <= size[j] < hi)
        d = ((x[:, 0] - cx[j]) ** 2 + (y[:, 0] - cy[j]) ** 2) + (strides != lvl).float() * 1e12
        i = int(d.argmin())
        if best[i] < 0:
            best[i] = j
    return best


def ignore_mask(pts, ign):
    """Points inside an ignored box: their class loss is dropped (neither demanded nor punished)."""
    if ign.shape[0] == 0:
        return torch.zeros(pts.shape[0], dtype=torch.bool)
    b = ign[:, 1:]
    x, y = pts[:, 0:1], pts[:, 1:2]
    return ((x > b[None, :, 0]) & (x < b[None, :, 2]) & (y > b[None, :, 1]) & (y < b[None, :, 3])).any(1)


def losses(model_out, gts, igns, assigned=None, labelled=None):
    """Class and box losses of a batch; `assigned`, a list, receives each image's point-to-gt
    assignment (for the keypoint and mask losses of `pick_nets`); `labelled[i]`, a [C] 0/1 tensor, the
    classes image i labels (a real photo without truss labels neither demands nor punishes trusses)."""
    dist, logits, pts, strides = model_out
    boxes = decode(dist, pts, strides)
    b = dist.shape[0]
    cls_t = torch.zeros_like(logits)
    weight = torch.ones(logits.shape[:2])
    pos_pred, pos_gt = [], []
    for i in range(b):
        a = assign(pts, strides, gts[i])
        if assigned is not None:
            assigned.append(a)
        pos = a >= 0
        weight[i] = (~(ignore_mask(pts, igns[i]) & ~pos)).float()
        if pos.any():
            g = gts[i][a[pos]]
            pos_pred.append((i, pos, g))
    n_pos = max(1, sum(int(p[1].sum()) for p in pos_pred))
    box_loss = logits.sum() * 0.0
    for i, pos, g in pos_pred:
        pb = boxes[i][pos]
        iou, giou = box_iou_pairs(pb, g[:, 1:])
        box_loss = box_loss + (1 - giou).sum()
        cls_t[i, pos, g[:, 0].long()] = iou.detach().clamp(min=0.01)
    # Quality focal loss (Li et al. 2020, GFL): BCE against the IoU target, scaled by |p - t|^2.
    p = logits.sigmoid()
    bce = F.binary_cross_entropy_with_logits(logits, cls_t, reduction="none")
    w = weight[..., None] if labelled is None else weight[..., None] * torch.stack(labelled)[:, None, :]
    cls_loss = (bce * (p - cls_t).abs().pow(2.0) * w).sum()
    return cls_loss / n_pos, 2.0 * box_loss / n_pos


def colour_jitter(img: torch.Tensor, rng) -> torch.Tensor:
    """A training image's photometric augmentation ([3, H, W] in 0..1): a light's colour cast (white
    balance), brightness, contrast, saturation, and sometimes blur (a rescaled or defocused frame) and
    sensor noise."""
    gain = torch.tensor(rng.uniform(0.75, 1.25, 3), dtype=torch.float32)[:, None, None]
    img = img * gain * float(rng.uniform(0.7, 1.3))
    mean = img.mean()
    img = (img - mean) * float(rng.uniform(0.75, 1.25)) + mean
    grey = img.mean(0, keepdim=True)
    img = (img - grey) * float(rng.uniform(0.6, 1.4)) + grey
    if rng.random() < 0.3:
        k = torch.tensor([1.0, 2.0, 1.0]) / 4.0
        img = F.conv2d(img[:, None], k.view(1, 1, 1, 3), padding=(0, 1))
        img = F.conv2d(img, k.view(1, 1, 3, 1), padding=(1, 0))[:, 0]
    if rng.random() < 0.3:
        img = img + torch.randn_like(img) * float(rng.uniform(0.0, 0.03))
    return img.clamp(0, 1)


def ema_update(ema: nn.Module, model: nn.Module, it: int) -> None:
    """One step of the weights' exponential moving average (decay rising to 0.9995 over the first steps)."""
    d = min(0.9995, (1 + it) / (10 + it))
    with torch.no_grad():
        for pe, pm in zip(ema.state_dict().values(), model.state_dict().values()):
            if pe.dtype.is_floating_point:
                pe.mul_(d).add_(pm.detach(), alpha=1 - d)
            else:
                pe.copy_(pm)


def write_onnx_metadata(path: str, meta: dict, producer: str) -> None:
    """Replaces an exported ONNX file's metadata (the ultralytics keys truss's decoder reads), checked."""
    import onnx

    m = onnx.load(path)
    del m.metadata_props[:]
    for k, v in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = k, v
    m.producer_name = producer
    onnx.checker.check_model(m)
    onnx.save(m, path)


def ema_copy(model: nn.Module) -> nn.Module:
    """A frozen copy of `model` in eval mode, the start of its weights' moving average (`ema_update`)."""
    ema = copy.deepcopy(model).eval()
    for p in ema.parameters():
        p.requires_grad_(False)
    return ema


def add_run_args(ap) -> None:
    """The flags every picking trainer takes: learning rate, threads, seed, checkpoint, start, export."""
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, help="checkpoint")
    ap.add_argument("--init", default=None, help="continue from this checkpoint")
    ap.add_argument("--export", default=None, help="write the ONNX model here when done")


def start_run(args) -> np.random.Generator:
    """Sets the threads and torch's seed from `add_run_args`' flags; the run's numpy generator."""
    set_threads(args.threads)
    torch.manual_seed(args.seed)
    return np.random.default_rng(args.seed)


def set_threads(n: int = 2):
    torch.set_num_threads(n)
    os.environ.setdefault("OMP_NUM_THREADS", str(n))
