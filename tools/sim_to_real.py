#!/usr/bin/env python3
"""Image statistics that tell simulated training images from real photos (issue 24 item 2), for a folder of
images with YOLO labels: per image mean and spread of R, G, B; inside the labelled boxes, the fruit's mean
R, G, B by class; box size as a share of the image's width; sharpness (variance of the 4-neighbour Laplacian
of grey); noise (the mean absolute difference of grey and its 3x3 median).

    python3 tools/sim_to_real.py IMAGES_DIR LABELS_DIR [--names green,red]   # prints one JSON object

Needs numpy and pillow (PyPI). Reads only; writes nothing.
"""
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageFilter


def stats(images, labels, names):
    per_image, boxes = [], {n: [] for n in names}
    sizes, sharp, noise = [], [], []
    for img_path in sorted(Path(images).iterdir()):
        if img_path.suffix.lower() not in (".png", ".jpg", ".jpeg"):
            continue
        im = Image.open(img_path).convert("RGB")
        a = np.asarray(im, dtype=np.float64)
        h, w, _ = a.shape
        per_image.append(np.concatenate([a.reshape(-1, 3).mean(0), a.reshape(-1, 3).std(0)]))
        grey = np.asarray(im.convert("L"), dtype=np.float64)
        lap = -4 * grey[1:-1, 1:-1] + grey[:-2, 1:-1] + grey[2:, 1:-1] + grey[1:-1, :-2] + grey[1:-1, 2:]
        sharp.append(lap.var())
        med = np.asarray(im.convert("L").filter(ImageFilter.MedianFilter(3)), dtype=np.float64)
        noise.append(np.mean(np.abs(grey - med)))
        lab = Path(labels) / (img_path.stem + ".txt")
        if not lab.exists():
            continue
        for line in lab.read_text().splitlines():
            f = line.split()
            if len(f) < 5:
                continue
            c, cx, cy, bw, bh = int(f[0]), *map(float, f[1:5])
            if c >= len(names):
                continue
            x1, x2 = int((cx - bw / 2) * w), int((cx + bw / 2) * w)
            y1, y2 = int((cy - bh / 2) * h), int((cy + bh / 2) * h)
            # The box's inner half: the fruit, not its background corners.
            qx, qy = (x2 - x1) // 4, (y2 - y1) // 4
            patch = a[max(y1 + qy, 0):max(y2 - qy, 1), max(x1 + qx, 0):max(x2 - qx, 1)]
            if patch.size:
                boxes[names[c]].append(patch.reshape(-1, 3).mean(0))
            sizes.append(bw)
    p = np.array(per_image)
    out = {
        "images": len(per_image),
        "mean_rgb": p[:, :3].mean(0).round(1).tolist(),
        "spread_rgb": p[:, 3:].mean(0).round(1).tolist(),
        "box_width_share_median": float(np.median(sizes)) if sizes else None,
        "laplacian_var_median": float(np.median(sharp)),
        "noise_mean_abs_median": float(np.median(noise)),
    }
    for n, v in boxes.items():
        if v:
            out[f"{n}_box_mean_rgb"] = np.array(v).mean(0).round(1).tolist()
            out[f"{n}_boxes"] = len(v)
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    names = ["green", "red"]
    if "--names" in args:
        i = args.index("--names")
        names = args[i + 1].split(",")
        del args[i : i + 2]
    if len(args) != 2:
        sys.exit(__doc__)
    print(json.dumps(stats(args[0], args[1], names), indent=1))
