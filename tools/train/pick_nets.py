# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""truss's picking models (seed 001): a pose model of fruit with 5 keypoints and a pedicel segmentation
model, both truss-det's backbone and FPN (`truss_det.TrussDet`) with more rows per point.

- **Pose** (`task = pose`): per point, 4 box distances, one logit per class (fruit_mature,
  fruit_immature), then per keypoint an offset (dx, dy) from the point in units of the level's stride and
  a visibility logit. Exported in the ultralytics pose layout `[1, 4 + nc + 5 * 3, N]` (x, y in input
  pixels, visibility through the sigmoid).
- **Seg** (`task = seg`): per point, 4 box distances, one logit (pedicel) and 32 mask coefficients;
  a prototype branch on the stride-8 level, upsampled to stride 4. Exported in the ultralytics seg layout
  `[1, 4 + nc + 32, N]` and prototypes `[1, 32, H / 4, W / 4]`; a pixel is in an object's mask when the
  coefficients . prototypes (bilinear) is positive, inside its box.

Training: truss-det's assignment, box and class losses (`truss_det.losses`), plus for each positive
point an L1 keypoint loss in units of its box's size over the labelled keypoints and a BCE on their
visibility (labelled = visible, as ultralytics trains), or a BCE mask loss inside the object's box
against its polygon's coverage of each prototype pixel (YOLACT's crop).
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

import truss_det as td

KEYPOINTS = 5  # seed 001: p1, p2 (calyx ring), bottom, left, right (truss_core::TomatoKeypoint)
FLIP_IDX = [1, 0, 2, 4, 3]  # the keypoint a horizontal flip swaps each with
MASK_COEFFICIENTS = 32  # ultralytics' prototype count, which truss's seg decoder expects
PROTO_STRIDE = 4  # the prototypes' stride (ultralytics: H/4 x W/4)
POSE_NAMES = ["fruit_mature", "fruit_immature"]
SEG_NAMES = ["pedicel"]
KPT_WEIGHT = 4.0  # keypoint L1 (box-size units) against the GIoU term's weight of 2
VIS_WEIGHT = 1.0
MASK_WEIGHT = 2.0
MAX_MASK_POSITIVES = 96  # positive points per image whose mask is scored (the rest repeat them)


class PickNet(nn.Module):
    """TrussDet with `extra` rows per point and, for `task = seg`, a prototype branch."""

    def __init__(self, task: str, neck: int = 64):
        super().__init__()
        self.task = task
        nc = len(POSE_NAMES if task == "pose" else SEG_NAMES)
        extra = 3 * KEYPOINTS if task == "pose" else MASK_COEFFICIENTS
        self.det = td.TrussDet(neck=neck, nc=nc, extra=extra)
        self.nc = nc
        if task == "seg":
            self.proto = nn.Sequential(
                td.conv(neck, neck, 3),
                nn.Upsample(scale_factor=2.0, mode="nearest"),
                td.conv(neck, neck, 3),
                nn.Conv2d(neck, MASK_COEFFICIENTS, 1),
            )

    def raw(self, x):
        """Per-level head outputs and, for seg, the prototypes [B, 32, H/4, W/4]."""
        levels = self.det.pyramid(x)
        outs = [h(p) for h, p in zip(self.det.heads, levels)]
        protos = self.proto(levels[0]) if self.task == "seg" else None
        return outs, protos

    def forward(self, x):
        """dist [B, N, 4], logits [B, N, nc], extra [B, N, E], points [N, 2], strides [N], protos."""
        outs, protos = self.raw(x)
        flat, pts, strides = td.flatten_levels(outs)
        return flat[..., :4], flat[..., 4 : 4 + self.nc], flat[..., 4 + self.nc :], pts, strides, protos


def keypoints_xy(extra, pts, strides):
    """The pose rows [.., N, 15] to keypoints [.., N, 5, 3]: x, y in input pixels and the visibility logit."""
    k = extra.reshape(*extra.shape[:-1], KEYPOINTS, 3)
    xy = pts[:, None, :] + k[..., :2] * strides[:, None, None]
    return torch.cat([xy, k[..., 2:]], -1)


class Exported(nn.Module):
    """The exported graph: image [1, 3, H, W] in 0..1 to the ultralytics pose or seg outputs."""

    def __init__(self, model: PickNet, h: int, w: int):
        super().__init__()
        self.model = model
        with torch.no_grad():
            _, _, _, pts, strides, _ = model(torch.zeros(1, 3, h, w))
        self.register_buffer("pts", pts.T[None])  # 1, 2, N
        self.register_buffer("strides", strides[None, None])  # 1, 1, N

    def forward(self, x):
        outs, protos = self.model.raw(x)
        flat = torch.cat([o.flatten(2) for o in outs], 2)  # 1, 4 + nc + E, N
        nc = self.model.nc
        px, py = self.pts[:, 0:1], self.pts[:, 1:2]
        box = td.export_boxes(flat[:, :4], px, py, self.strides)
        probs = torch.sigmoid(flat[:, 4 : 4 + nc])
        extra = flat[:, 4 + nc :]
        if self.model.task == "seg":
            return torch.cat([box, probs, extra], 1), protos
        rows = []
        for k in range(KEYPOINTS):
            e = extra[:, 3 * k : 3 * k + 3]
            rows += [px + e[:, 0:1] * self.strides, py + e[:, 1:2] * self.strides, torch.sigmoid(e[:, 2:3])]
        return torch.cat([box, probs] + rows, 1)


def pick_losses(out, gts, igns, kpts=None, masks=None):
    """Losses of a batch: class, box and the task's own (keypoints + visibility, or masks).

    gts[i]: [k, 5] (cls, x1, y1, x2, y2); kpts[i]: [k, 5, 3] (x, y, v) in input pixels; masks[i]:
    [k, H/4, W/4] coverage in 0..1 of each prototype pixel."""
    dist, logits, extra, pts, strides, protos = out
    assigned = []
    cls_l, box_l = td.losses((dist, logits, pts, strides), gts, igns, assigned)
    task_l = logits.sum() * 0.0
    n = 0
    for i, a in enumerate(assigned):
        pos = torch.nonzero(a >= 0).flatten()
        if pos.numel() == 0:
            continue
        j = a[pos]
        box = gts[i][j, 1:]
        if kpts is not None:
            # Keypoints: L1 in units of the box's size over the labelled ones, BCE on labelled-ness.
            pred = keypoints_xy(extra[i, pos], pts[pos], strides[pos])
            t = kpts[i][j]
            labelled = (t[..., 2] > 0).float()
            size = ((box[:, 2] - box[:, 0]) * (box[:, 3] - box[:, 1])).clamp(min=1.0).sqrt()[:, None]
            l1 = ((pred[..., :2] - t[..., :2]).abs().sum(-1) / size * labelled).sum() / labelled.sum().clamp(min=1)
            vis = F.binary_cross_entropy_with_logits(pred[..., 2], labelled)
            task_l = task_l + (KPT_WEIGHT * l1 + VIS_WEIGHT * vis) * pos.numel()
        else:
            # Masks: BCE inside the object's box (on the prototype grid), mean per object.
            if pos.numel() > MAX_MASK_POSITIVES:
                keep = torch.randperm(pos.numel())[:MAX_MASK_POSITIVES]
                pos, j, box = pos[keep], j[keep], box[keep]
            p = protos[i]  # 32, h, w
            h4, w4 = p.shape[1:]
            logit = torch.einsum("pc,chw->phw", extra[i, pos], p)
            t = masks[i][j]
            ys = (torch.arange(h4, dtype=torch.float32) + 0.5)[None, :, None] * PROTO_STRIDE
            xs = (torch.arange(w4, dtype=torch.float32) + 0.5)[None, None, :] * PROTO_STRIDE
            grow = float(PROTO_STRIDE)  # one prototype pixel round the box: the mask's edge is scored too
            crop = (
                (xs >= box[:, 0, None, None] - grow) & (xs <= box[:, 2, None, None] + grow)
                & (ys >= box[:, 1, None, None] - grow) & (ys <= box[:, 3, None, None] + grow)
            ).float()
            bce = F.binary_cross_entropy_with_logits(logit, t, reduction="none")
            per = (bce * crop).sum((1, 2)) / crop.sum((1, 2)).clamp(min=1)
            task_l = task_l + MASK_WEIGHT * per.mean() * pos.numel()
        n += pos.numel()
    return cls_l, box_l, task_l / max(1, n)
