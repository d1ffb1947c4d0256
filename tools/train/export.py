# SPDX-License-Identifier: MIT OR Apache-2.0
# Copyright the truss authors.
"""Exports a trained checkpoint to ONNX in the ultralytics detect layout and checks it with onnxruntime.

    python tools/train/export.py --ckpt /tmp/truss-det/ckpt.pt --out models/truss-det.onnx

Contract (what truss's YOLO decoder reads): opset 12; input `images` float32 [1, 3, H, W], RGB 0..1,
letterboxed ultralytics-style (grey 114); output `output0` float32 [1, 4 + 3, N]: cx, cy, w, h in input
pixels, then the probabilities of truss, fruit_mature, fruit_immature; no objectness, no NMS. Metadata:
names, imgsz, stride, task, author, license (as ultralytics writes them).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import onnx
import torch

import truss_det as td


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", default="/tmp/truss-det/ckpt.pt")
    ap.add_argument("--out", default="models/truss-det.onnx")
    ap.add_argument("--opset", type=int, default=12)
    args = ap.parse_args()
    td.set_threads(2)
    ck = torch.load(args.ckpt, map_location="cpu")
    h, w = ck["imgsz"]
    model = td.TrussDet()
    model.load_state_dict(ck["model"])
    model.eval()
    graph = td.Exported(model, h, w).eval()
    x = torch.rand(1, 3, h, w)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(
        graph,
        (x,),
        str(out),
        opset_version=args.opset,
        input_names=["images"],
        output_names=["output0"],
        do_constant_folding=True,
        dynamo=False,
    )
    names = "{" + ", ".join(f"{i}: '{n}'" for i, n in enumerate(td.NAMES)) + "}"
    meta = {
        "description": "truss-det: truss's own anchor-free tomato truss and fruit detector (tools/train)",
        "author": "truss",
        "license": "MIT OR Apache-2.0",
        "task": "detect",
        "stride": str(max(td.STRIDES)),
        "imgsz": f"[{h}, {w}]",
        "names": names,
        "batch": "1",
    }
    td.write_onnx_metadata(str(out), meta, "truss tools/train/export.py")

    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 2
    sess = ort.InferenceSession(str(out), so, providers=["CPUExecutionProvider"])
    (inp,), (o,) = sess.get_inputs(), sess.get_outputs()
    assert inp.name == "images" and inp.shape == [1, 3, h, w], inp
    assert o.name == "output0", o
    ref = graph(x).detach().numpy()
    got = sess.run(None, {"images": x.numpy()})[0]
    assert got.shape == ref.shape == (1, 4 + td.NUM_CLASSES, ref.shape[2]), got.shape
    diff = np.abs(got - ref)
    box_err = float(diff[0, :4].max())
    prob_err = float(diff[0, 4:].max())
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB, output {list(got.shape)}, opset {args.opset})")
    print(f"onnxruntime vs torch: max |diff| boxes {box_err:.2e} px, probabilities {prob_err:.2e}")
    assert box_err < 1e-2 and prob_err < 1e-4, "onnxruntime disagrees with torch"
    print("metadata:", {p.key: p.value for p in onnx.load(str(out)).metadata_props})


if __name__ == "__main__":
    main()
