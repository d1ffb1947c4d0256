"""Fits truss-detect's ripeness classifier (crates/truss-detect/src/ripeness.rs) on real photos.

The classifier, exactly as the Rust code computes it:
  1. gray world per image: channel c is scaled by g_c = mean(m_R, m_G, m_B) / m_c, where m_c is the image's
     mean of channel c; scaled values are clamped to [1, 255];
  2. the pixels of a box are the pixels whose centres lie in the ellipse inscribed in the box, shrunk to
     ELLIPSE_SCALE of its half-axes (so the box's corners, where neighbours and leaves are, do not count);
     when that ellipse holds no pixel, the pixel nearest the box centre;
  3. each pixel's log-chromaticity u = ln(R/G), v = ln(B/G) falls into one cell of a U_EDGES x V_EDGES grid;
  4. the box's features are the shares of its pixels in each cell, and a logistic regression (L2, on
     standardised features) gives score = BIAS + sum_j WEIGHT_j * share_j; the fruit is mature when
     score >= 0.  Folded into the weights, every pixel casts the vote WEIGHT[cell] and the score is
     BIAS + the mean vote.

Usage (needs numpy and pillow, e.g. /tmp/venv/bin/python):

    python3 tools/fit_ripeness.py [../shared/data/tomato-plant-factory]
    python3 tools/fit_ripeness.py --compare [DIR]    # the cell grids compared, and nested CV
    python3 tools/fit_ripeness.py --k-variants [DIR] # seed 000's rule with other colour statistics

Prints the training accuracy, 5-fold cross-validation by image (10 random splits of the images into folds:
mean, min, max, standard deviation of the fold accuracies), leave-one-image-out accuracy, seed 000's k-index
baseline on the same boxes, and the Rust constants to paste into ripeness.rs.
"""
import os
import sys

import numpy as np
from PIL import Image

ELLIPSE_SCALE = 0.8
U_EDGES = [-0.3, -0.1, 0.1, 0.3, 0.5, 0.8]
V_EDGES = [-0.6, -0.2, 0.2]
L2 = 0.01
FOLDS = 5
SPLITS = 10
K_MATURE = 0.74


def srgb_lab_a(rgb):
    c = np.asarray(rgb, float) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750],
                  [0.0193339, 0.1191920, 0.9503041]])
    t = lin @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(t > 216 / 24389, np.cbrt(t), (24389 / 27 * t + 16) / 116)
    return 500 * (f[..., 0] - f[..., 1])


def load(root, u_edges=None, v_edges=None):
    """Per box: image stem, label, the cell shares, raw k of the central half's mean colour."""
    u_edges = U_EDGES if u_edges is None else u_edges
    v_edges = V_EDGES if v_edges is None else v_edges
    stems, labels, feats, ks = [], [], [], []
    for name in sorted(os.listdir(f"{root}/images")):
        stem = os.path.splitext(name)[0]
        img = np.asarray(Image.open(f"{root}/images/{name}").convert("RGB")).astype(np.float64)
        h, w = img.shape[:2]
        means = img.reshape(-1, 3).mean(0)
        gains = means.mean() / means
        for line in open(f"{root}/labels_yolo/{stem}.txt"):
            p = line.split()
            if not p:
                continue
            cls = int(p[0])
            cx, cy, bw, bh = float(p[1]) * w - 0.5, float(p[2]) * h - 0.5, float(p[3]) * w, float(p[4]) * h
            # (2) the shrunken inscribed ellipse, pixel centres at integer coordinates
            ax, ay = ELLIPSE_SCALE * bw / 2, ELLIPSE_SCALE * bh / 2
            x0, x1 = max(int(np.ceil(cx - ax)), 0), min(int(np.floor(cx + ax)), w - 1)
            y0, y1 = max(int(np.ceil(cy - ay)), 0), min(int(np.floor(cy + ay)), h - 1)
            yy, xx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
            inside = ((xx - cx) / ax) ** 2 + ((yy - cy) / ay) ** 2 <= 1.0 if ax > 0 and ay > 0 else xx < -1
            px = img[yy[inside], xx[inside]]
            if len(px) == 0:
                px = img[min(max(int(round(cy)), 0), h - 1), min(max(int(round(cx)), 0), w - 1)][None]
            # (1) gray world, (3) log-chromaticity cells
            q = np.clip(px * gains, 1.0, 255.0)
            u = np.log(q[:, 0] / q[:, 1])
            v = np.log(q[:, 2] / q[:, 1])
            iu = np.searchsorted(u_edges, u, side="right")
            iv = np.searchsorted(v_edges, v, side="right")
            cells = np.bincount(iu * (len(v_edges) + 1) + iv, minlength=(len(u_edges) + 1) * (len(v_edges) + 1))
            feats.append(cells / len(q))
            # seed 000's k of the mean colour of the central half, every second pixel (truncated mean)
            # (the central half clipped to the image; pixels whose whole area is inside it)
            hx0 = int(np.ceil(max(cx - bw / 4, -0.5) + 0.5))
            hx1 = int(np.floor(min(cx + bw / 4, w - 0.5) - 0.5))
            hy0 = int(np.ceil(max(cy - bh / 4, -0.5) + 0.5))
            hy1 = int(np.floor(min(cy + bh / 4, h - 0.5) - 0.5))
            half = img[hy0:hy1 + 1:2, hx0:hx1 + 1:2].reshape(-1, 3)
            mean = np.floor(half.mean(0))
            ks.append((mean[0] + srgb_lab_a(mean)) / max(mean[1], 1.0))
            stems.append(stem)
            labels.append(cls)
    return np.array(stems), np.array(labels), np.array(feats), np.array(ks)


def fit(x, y):
    """L2 logistic regression by Newton's method on standardised features; weights on the raw shares."""
    mu, sd = x.mean(0), x.std(0) + 1e-9
    z = np.c_[(x - mu) / sd, np.ones(len(x))]
    w = np.zeros(z.shape[1])
    reg = L2 * np.eye(z.shape[1])
    reg[-1, -1] = 0.0
    for _ in range(100):
        p = 1 / (1 + np.exp(-z @ w))
        grad = z.T @ (p - y) / len(y) + reg @ w
        hess = (z.T * (p * (1 - p))) @ z / len(y) + reg + 1e-12 * np.eye(len(w))
        step = np.linalg.solve(hess, grad)
        w -= step
        if np.abs(step).max() < 1e-12:
            break
    weights = w[:-1] / sd
    return weights, w[-1] - weights @ mu


def accuracy(model, x, y):
    weights, bias = model
    return float(((x @ weights + bias >= 0) == y).mean())


# The cell grids compared with --compare (the first is an earlier, coarser choice; the second is the one
# shipped).
GRIDS = {
    "6x3": ([-0.2, 0.0, 0.2, 0.4, 0.7], [-0.5, 0.0]),
    "7x4": (U_EDGES, V_EDGES),
    "7x5": ([-0.3, -0.1, 0.1, 0.3, 0.5, 0.8], [-0.6, -0.3, 0.0, 0.3]),
    "9x4": ([-0.4, -0.2, 0.0, 0.2, 0.4, 0.6, 0.8, 1.0], [-0.6, -0.2, 0.2]),
    "11x1": ([-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0], []),
}


def cv_folds(stems, y, x, seed0=0, splits=SPLITS):
    """Fold accuracies of 5-fold cross-validation by image over `splits` random splits."""
    images = np.unique(stems)
    out = []
    for split in range(splits):
        perm = np.random.default_rng(seed0 + split).permutation(images)
        for held in np.array_split(perm, FOLDS):
            test = np.isin(stems, held)
            out.append(accuracy(fit(x[~test], y[~test]), x[test], y[test]))
    return np.array(out)


def compare(root):
    """Each grid's CV, then nested CV: the grid chosen by inner CV on the training images of each outer fold."""
    data = {name: load(root, u, v) for name, (u, v) in GRIDS.items()}
    stems, y = data["7x4"][0], data["7x4"][1]
    for name, (_, _, x, _) in data.items():
        f = cv_folds(stems, y, x)
        print(f"grid {name:5s} ({x.shape[1]:2d} cells): CV mean {f.mean():.4f} min {f.min():.4f}")
    images, outer, picks = np.unique(stems), [], []
    for split in range(4):
        perm = np.random.default_rng(100 + split).permutation(images)
        for held in np.array_split(perm, FOLDS):
            test = np.isin(stems, held)
            train_images = np.setdiff1d(images, held)
            inner_folds = np.array_split(np.random.default_rng(split).permutation(train_images), FOLDS)
            scores = {}
            for name, (_, _, x, _) in data.items():
                accs = []
                for held2 in inner_folds:
                    t2 = np.isin(stems, held2) & ~test
                    train = ~test & ~t2
                    accs.append(accuracy(fit(x[train], y[train]), x[t2], y[t2]))
                scores[name] = np.mean(accs)
            pick = max(scores, key=scores.get)
            picks.append(pick)
            x = data[pick][2]
            outer.append(accuracy(fit(x[~test], y[~test]), x[test], y[test]))
    outer = np.array(outer)
    print(f"nested CV (grid chosen inside each outer fold, 4 x 5 folds): mean {outer.mean():.4f} "
          f"min {outer.min():.4f}; picks {sorted(set(picks))}")


def k_of(rgb):
    """Seed 000's eq. 5 on (..., 3) sRGB values: (R + a*) / G, G floored at 1 (as truss_core::ripeness_k)."""
    rgb = np.asarray(rgb, float)
    return (rgb[..., 0] + srgb_lab_a(rgb)) / np.maximum(rgb[..., 1], 1.0)


def k_variants(root):
    """The k-index rule (eq. 6 min-max, 0.74) with other per-fruit colour statistics and per-image
    normalisation, to show how much the 0.39 figure depends on those choices."""
    stems, labels, stats = [], [], {"mean colour, central half": [], "mean colour, whole box": [],
                                    "mean per-pixel k, central half": [], "mean per-pixel k, whole box": []}
    for name in sorted(os.listdir(f"{root}/images")):
        stem = os.path.splitext(name)[0]
        img = np.asarray(Image.open(f"{root}/images/{name}").convert("RGB")).astype(np.float64)
        h, w = img.shape[:2]
        for line in open(f"{root}/labels_yolo/{stem}.txt"):
            p = line.split()
            if not p:
                continue
            cx, cy, bw, bh = float(p[1]) * w - 0.5, float(p[2]) * h - 0.5, float(p[3]) * w, float(p[4]) * h
            for part, s in (("central half", 0.25), ("whole box", 0.5)):
                x0 = int(np.ceil(max(cx - bw * s, -0.5) + 0.5))
                x1 = int(np.floor(min(cx + bw * s, w - 0.5) - 0.5))
                y0 = int(np.ceil(max(cy - bh * s, -0.5) + 0.5))
                y1 = int(np.floor(min(cy + bh * s, h - 0.5) - 0.5))
                px = img[y0:y1 + 1, x0:x1 + 1].reshape(-1, 3)
                stats[f"mean colour, {part}"].append(k_of(np.floor(px.mean(0))))
                stats[f"mean per-pixel k, {part}"].append(k_of(px).mean())
            stems.append(stem)
            labels.append(int(p[0]))
    stems, y = np.array(stems), np.array(labels)
    for name, k in stats.items():
        k = np.array(k)
        kn = (k - k.min()) / (k.max() - k.min())
        per_image = np.zeros_like(k)
        for s in np.unique(stems):
            m = stems == s
            span = k[m].max() - k[m].min()
            per_image[m] = (k[m] - k[m].min()) / span if span > 0 else 0.0
        best = max(((k >= t) == y).mean() for t in np.unique(k))
        print(f"k-index, {name:31s}: min-max over all boxes {((kn >= K_MATURE) == y).mean():.4f}, "
              f"per image {((per_image >= K_MATURE) == y).mean():.4f}, best raw threshold {best:.4f}")


def main():
    if "--k-variants" in sys.argv:
        args = [a for a in sys.argv[1:] if not a.startswith("--")]
        k_variants(args[0] if args else "../shared/data/tomato-plant-factory")
        return
    args = [a for a in sys.argv[1:] if a != "--compare"]
    root = args[0] if args else "../shared/data/tomato-plant-factory"
    if "--compare" in sys.argv:
        compare(root)
        return
    stems, y, x, k = load(root)
    images = np.unique(stems)
    model = fit(x, y)
    print(f"{len(y)} boxes in {len(images)} images ({(y == 1).sum()} red, {(y == 0).sum()} green)")
    print(f"training accuracy {accuracy(model, x, y):.4f}")
    folds = cv_folds(stems, y, x)
    print(f"{FOLDS}-fold CV by image, {SPLITS} splits: mean {folds.mean():.4f} min {folds.min():.4f} "
          f"max {folds.max():.4f} sd {folds.std():.4f}")
    right = sum((accuracy(fit(x[stems != s], y[stems != s]), x[stems == s], y[stems == s]) * (stems == s).sum())
                for s in images)
    print(f"leave-one-image-out accuracy {right / len(y):.4f}")
    kn = (k - k.min()) / (k.max() - k.min())
    thresholds = np.unique(k)
    best = max(((k >= t) == y).mean() for t in thresholds)
    print(f"k-index: raw k {k.min():.3f}..{k.max():.3f}, min-max normalised >= {K_MATURE}: accuracy "
          f"{((kn >= K_MATURE) == y).mean():.4f}; best single threshold on raw k: {best:.4f}")
    weights, bias = model
    cells = weights.reshape(len(U_EDGES) + 1, len(V_EDGES) + 1)
    print("\n// Rust constants (tools/fit_ripeness.py)")
    print(f"const BIAS: f64 = {bias:.6f};")
    print("const WEIGHTS: [[f64; V_CELLS]; U_CELLS] = [")
    for row in cells:
        print("    [" + ", ".join(f"{v:.6f}" for v in row) + "],")
    print("];")


if __name__ == "__main__":
    main()
