#!/usr/bin/env python3
"""Golden PLY files for truss-io's reader, written by `plyfile` (an independent writer).

Writes crates/truss-io/tests/fixtures/ply/{ascii,le,be}.ply: 50 vertices with double x y z, float nx ny nz,
uchar red green blue, int label and float confidence, plus a face element after the vertices; and
values.json with the expected numbers. Run: python3 tools/golden/grow_ply.py (plyfile 1.1.5).
"""
import json
import pathlib

import numpy as np
from plyfile import PlyData, PlyElement

OUT = pathlib.Path(__file__).resolve().parents[2] / "crates/truss-io/tests/fixtures/ply"


def main():
    rng = np.random.default_rng(9)
    n = 50
    v = np.zeros(n, dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("nx", "f4"), ("ny", "f4"), ("nz", "f4"),
                           ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("label", "i4"), ("confidence", "f4")])
    for c in "xyz":
        v[c] = rng.normal(0, 0.02, n)
    for c in ("nx", "ny", "nz"):
        v[c] = rng.uniform(-1, 1, n).astype("f4")
    for c in ("red", "green", "blue"):
        v[c] = rng.integers(0, 256, n)
    v["label"] = rng.integers(-1, 5, n)
    v["confidence"] = rng.uniform(0, 1, n).astype("f4")
    faces = np.zeros(3, dtype=[("vertex_indices", "i4", (3,))])
    faces["vertex_indices"] = [[0, 1, 2], [2, 3, 4], [5, 6, 7]]
    OUT.mkdir(parents=True, exist_ok=True)
    els = [PlyElement.describe(v, "vertex"), PlyElement.describe(faces, "face")]
    PlyData(els, text=True).write(str(OUT / "ascii.ply"))
    PlyData(els, byte_order="<").write(str(OUT / "le.ply"))
    PlyData(els, byte_order=">").write(str(OUT / "be.ply"))
    doc = {name: v[name].astype(float).tolist() for name in v.dtype.names}
    (OUT / "values.json").write_text(json.dumps(doc))
    print(n, "vertices")


if __name__ == "__main__":
    main()
