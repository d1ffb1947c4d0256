# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""Sets the number of crops a `train_kpt.py` refiner export takes per run, its weights unchanged.

    python tools/train/rebatch_kpt.py kpt.onnx --batch 4 --out ../../models/truss-kpt.onnx

The export's graph reshapes its `[1, 3, CROP, CROP * BATCH]` strip into `BATCH` crops and its heatmaps back;
this rewrites those shape constants, the input's width, the output's shape and the `batch` metadata, then
checks with onnxruntime that the first crops of a random strip give the same keypoints as before.
"""

from __future__ import annotations

import argparse

import numpy as np
import onnx
from onnx import numpy_helper


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("--batch", type=int, required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    m = onnx.load(args.model)
    meta = {p.key: p for p in m.metadata_props}
    old, new, crop = int(meta["batch"].value), args.batch, int(meta["crop"].value)
    m.graph.input[0].type.tensor_type.shape.dim[3].dim_value = crop * new
    m.graph.output[0].type.tensor_type.shape.dim[1].dim_value = new
    changed = 0
    for n in m.graph.node:
        if n.op_type != "Constant":
            continue
        a = numpy_helper.to_array(n.attribute[0].t)
        # The batch is the strip's reshape's third value, and the leading (or, after the leading 1, the
        # second) value of the later reshapes' shapes.
        if a.dtype != np.int64 or a.ndim != 1 or old not in a.tolist():
            continue
        b = a.copy()
        if len(a) == 4 and a[0] == 3:  # [3, CROP, BATCH, CROP]
            b[2] = new
        elif a[0] == 1:  # [1, BATCH, 5, 2]
            b[1] = new
        else:  # [BATCH, 5, G * G], [BATCH, 5, G, G]
            b[0] = new
        n.attribute[0].t.CopyFrom(numpy_helper.from_array(b))
        changed += 1
    del m.graph.value_info[:]
    meta["batch"].value = str(new)
    onnx.checker.check_model(m)
    onnx.save(m, args.out)
    import onnxruntime as ort

    x = np.random.default_rng(0).random((1, 3, crop, crop * max(old, new)), dtype=np.float32)
    a = ort.InferenceSession(args.model, providers=["CPUExecutionProvider"]).run(None, {"images": x[..., : crop * old]})[0]
    b = ort.InferenceSession(args.out, providers=["CPUExecutionProvider"]).run(None, {"images": x[..., : crop * new]})[0]
    k = min(old, new)
    err = float(np.abs(a[:, :k] - b[:, :k]).max())
    print(f"wrote {args.out}: {changed} shapes from batch {old} to {new}; max |diff| {err:.2e}")
    assert err < 1e-5, "the rewritten model disagrees"


if __name__ == "__main__":
    main()
