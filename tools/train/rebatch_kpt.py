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

KEYPOINTS = 5  # seed 001's five keypoints, as train_kpt.py


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("--batch", type=int, required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    m = onnx.load(args.model)
    meta = {p.key: p for p in m.metadata_props}
    if "task" not in meta or meta["task"].value != "keypoint-refine":
        raise SystemExit(f"{args.model}: not a train_kpt.py export (its metadata's task is not keypoint-refine)")
    old, new, crop = int(meta["batch"].value), args.batch, int(meta["crop"].value)
    m.graph.input[0].type.tensor_type.shape.dim[3].dim_value = crop * new
    m.graph.output[0].type.tensor_type.shape.dim[1].dim_value = new
    shapes = {n.input[1] for n in m.graph.node if n.op_type == "Reshape"}
    changed = 0
    for n in m.graph.node:
        if n.op_type != "Constant" or n.output[0] not in shapes:
            continue
        a = numpy_helper.to_array(n.attribute[0].t)
        b = a.copy()
        # The reshapes' shapes: the strip's [3, CROP, BATCH, CROP], the output's [1, BATCH, 5, 2], and the
        # heatmaps' [BATCH, 5, G * G] and [BATCH, 5, G, G] (told apart by position, not value: a batch of 1
        # is also the output's leading 1).
        if len(a) == 4 and a[0] == 3 and a[2] == old:
            b[2] = new
        elif len(a) == 4 and a[0] == 1 and a[1] == old and a[2:].tolist() == [KEYPOINTS, 2]:
            b[1] = new
        elif len(a) >= 3 and a[0] == old and a[1] == KEYPOINTS:
            b[0] = new
        else:
            continue
        n.attribute[0].t.CopyFrom(numpy_helper.from_array(b))
        changed += 1
    if changed != 4:
        raise SystemExit(f"{args.model}: found {changed} of the 4 batch shapes; is it a train_kpt.py export?")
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
