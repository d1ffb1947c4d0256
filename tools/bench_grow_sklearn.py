#!/usr/bin/env python3
"""Times scikit-learn's DBSCAN for `truss bench grow` on the features truss clustered, one thread.

Usage: bench_grow_sklearn.py FEATURES.f64 DIMS EPS MIN_SAMPLES LABELS_OUT
FEATURES.f64 is raw little-endian float64, DIMS per row (written by truss bench grow). Prints the seconds
of DBSCAN(...).fit (kd_tree, n_jobs=1) and writes the labels as int32 to LABELS_OUT, so truss can check
they equal its own. Needs numpy and scikit-learn (1.9.1 measured).
"""
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from sklearn.cluster import DBSCAN  # noqa: E402


def main():
    path, dims, eps, min_samples, out = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
    x = np.fromfile(path, dtype="<f8").reshape(-1, dims)
    t = time.perf_counter()
    labels = DBSCAN(eps=eps, min_samples=min_samples, algorithm="kd_tree", n_jobs=1).fit(x).labels_
    seconds = time.perf_counter() - t
    labels.astype("<i4").tofile(out)
    print(f"{seconds:.4f}")


if __name__ == "__main__":
    main()
