#!/usr/bin/env python3
"""Golden DBSCAN labels for truss-grow: scikit-learn's DBSCAN on small committed clouds.

Writes crates/truss-grow/tests/fixtures/dbscan_{space,colour}.json: points, eps, min_samples and the labels
sklearn.cluster.DBSCAN gives (algorithm='kd_tree', Euclidean). Clouds are blobs that touch, so many border
points lie within eps of two clusters' cores; pairs at a distance within 1e-9 of eps are re-drawn so no
label hangs on rounding. Run: python3 tools/golden/grow_dbscan.py (scikit-learn 1.9.1, numpy 2.4).
"""
import json
import pathlib

import numpy as np
from scipy.spatial.distance import pdist
from sklearn.cluster import DBSCAN

OUT = pathlib.Path(__file__).resolve().parents[2] / "crates/truss-grow/tests/fixtures"


def blobs(rng, n, dims, centres, spread):
    pts = [rng.normal(c, spread, size=(n, dims)) for c in centres]
    noise = rng.uniform(np.min(centres) - 3 * spread, np.max(centres) + 3 * spread, size=(n // 4, dims))
    pts = np.vstack(pts + [noise])
    rng.shuffle(pts)
    return pts


def contest(pts, eps, min_samples, rng, want=10):
    """Adds `want` dumbbells far from the blobs: two core points Q1, Q2 (1.8 eps apart), each with a tight
    group of min_samples points on its far side, and the contested point P midway (0.9 eps from both, out of
    reach of the groups, so not core). sklearn gives P to whichever cluster it grows first. Rows are then
    shuffled, so that order varies."""
    dims = pts.shape[1]
    extra = []
    for k in range(want):
        origin = np.full(dims, 10.0 + 6 * eps * k)
        u = rng.normal(size=dims)
        u /= np.linalg.norm(u)
        q1, q2 = origin, origin + 1.8 * eps * u
        extra += [q1, q2, origin + 0.9 * eps * u]
        for q, side in ((q1, -1), (q2, 1)):
            extra += list(q + side * 0.5 * eps * u + rng.normal(0, 0.02 * eps, size=(min_samples, dims)))
    pts = np.vstack([pts, np.array(extra)])
    rng.shuffle(pts)
    return pts


def write(name, pts, eps, min_samples):
    d = pdist(pts)
    assert np.min(np.abs(d - eps)) > 1e-9, "a pair sits on eps; change the seed"
    db = DBSCAN(eps=eps, min_samples=min_samples, algorithm="kd_tree").fit(pts)
    labels = db.labels_.tolist()
    core = np.zeros(len(pts), dtype=bool)
    core[db.core_sample_indices_] = True
    # Border points near several clusters: the cases where assignment order matters.
    multi = 0
    for i in np.where(~core)[0]:
        near = np.where((np.linalg.norm(pts - pts[i], axis=1) <= eps) & core)[0]
        if len({labels[j] for j in near}) > 1:
            multi += 1
    doc = {
        "generator": "tools/golden/grow_dbscan.py",
        "sklearn": __import__("sklearn").__version__,
        "eps": eps,
        "min_samples": min_samples,
        "points": pts.round(12).tolist(),
        "labels": labels,
        "core": core.tolist(),
        "border_in_two_clusters": multi,
    }
    (OUT / name).write_text(json.dumps(doc))
    print(name, len(pts), "points", max(labels) + 1, "clusters", multi, "contested border points")


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(3)
    centres3 = [[0, 0, 0], [0.5, 0, 0], [0.25, 0.45, 0], [1.2, 1.2, 0.3], [0.25, 0.2, 0.5]]
    pts = blobs(rng, 120, 3, np.array(centres3, dtype=float), 0.08)
    write("dbscan_space.json", contest(pts, 0.05, 6, rng), 0.05, 6)
    # Space + colour: 6-D features (x, y, z, then L*, a*, b* already scaled to metres).
    centres6 = [[0, 0, 0, 0.3, -0.1, 0.2], [0.03, 0, 0, 0.3, 0.0, 0.15], [0.0, 0.06, 0.0, 0.28, -0.1, 0.2]]
    pts6 = blobs(rng, 150, 6, np.array(centres6, dtype=float), 0.012)
    write("dbscan_colour.json", contest(pts6, 0.03, 8, rng), 0.03, 8)


if __name__ == "__main__":
    main()
