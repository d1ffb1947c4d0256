# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""Checks `train.py --init-onnx`: an exported model loaded back into torch computes what onnxruntime does,
before and after its BatchNorms are given their inputs' statistics, and in training mode on that batch.

    python tools/train/check_init_onnx.py --model models/truss-det.onnx --data /tmp/truss-data/val640

Measured on the val frames: stage 1 at 288x480 7.6e-05 px loaded, 9.2e-05 px with its BatchNorms
unfolded (eval), 1.4e-03 px mean in training mode on the same batch; the bundled stage 2 at 384x640
1.5e-04, 1.4e-04, 1.2e-03. It exits non-zero past the tolerances below; without the unfolding (BatchNorms
left as identities) training mode is 7.2 px off and the check fails.
"""

from __future__ import annotations

import argparse

import numpy as np
import onnxruntime as ort
import torch

import truss_det as td

# Largest box difference (input pixels) allowed in eval mode: float32 round-off of the folded and unfolded
# convolutions, about 60 times what was measured.
EVAL_TOL_PX = 1e-2
# Mean box difference allowed in training mode on the calibration batch: batch statistics are recomputed in
# float32, about ten times what was measured.
TRAIN_TOL_PX = 1.5e-2


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="models/truss-det.onnx")
    ap.add_argument("--data", required=True, help="an export folder (images/) to calibrate and compare on")
    ap.add_argument("--images", type=int, default=16)
    args = ap.parse_args()
    td.set_threads(2)
    h, w = td.onnx_imgsz(args.model)
    data = td.build_cache([args.data], h, w, None)
    x = torch.from_numpy(data["images"][: args.images]).permute(0, 3, 1, 2).float() / 255.0
    sess = ort.InferenceSession(args.model, providers=["CPUExecutionProvider"])
    ref = np.concatenate([sess.run(None, {"images": x[i : i + 1].numpy()})[0] for i in range(len(x))])

    model = td.TrussDet()
    td.load_exported_onnx(model, args.model, h, w)
    graph = td.Exported(model, h, w).eval()
    with torch.no_grad():
        loaded = graph(x[:1]).numpy()
    td.reinflate_batchnorm(model, x)
    graph.eval()
    with torch.no_grad():
        inflated = graph(x[:1]).numpy()
    graph.train()
    with torch.no_grad():
        train_mode = graph(x).numpy()
    d_loaded = float(np.abs(loaded - ref[:1])[:, :4].max())
    d_inflated = float(np.abs(inflated - ref[:1])[:, :4].max())
    d_train = float(np.abs(train_mode - ref)[:, :4].mean())
    print(f"loaded: {d_loaded:.2e} px, unfolded BatchNorms: {d_inflated:.2e} px, training mode: {d_train:.2e} px mean")
    if d_loaded > EVAL_TOL_PX or d_inflated > EVAL_TOL_PX or d_train > TRAIN_TOL_PX:
        raise SystemExit("the model loaded back from ONNX does not compute what onnxruntime does")


if __name__ == "__main__":
    main()
