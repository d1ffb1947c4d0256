"""Exports a `train_pick.py` checkpoint as ONNX at an input size of your choice (the ultralytics pose / seg
layout, checked against torch by onnxruntime, as `train_pick.py --export` does).

The networks are fully convolutional, so a model trained at one size runs at another; truss-seg runs at
480x640, the close-ups' own size, where thin pedicels keep their pixels (trained at 384x512):

    python tools/train/export_pick.py /tmp/truss-pick/seg3.pt --imgsz 480 640 --out models/truss-seg.onnx
"""

import argparse
from pathlib import Path

import torch

import pick_nets as pn
from train_pick import export


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", help="a train_pick.py checkpoint (.pt)")
    ap.add_argument("--imgsz", nargs=2, type=int, required=True, metavar=("H", "W"),
                    help="input height and width, multiples of 32")
    ap.add_argument("--out", required=True, help="the ONNX file to write")
    args = ap.parse_args()
    h, w = args.imgsz
    if h % 32 or w % 32 or h <= 0 or w <= 0:
        raise SystemExit(f"--imgsz {h} {w}: both must be positive multiples of 32 (the largest stride)")
    ckpt = torch.load(args.checkpoint, map_location="cpu")
    model = pn.PickNet(ckpt["task"])
    model.load_state_dict(ckpt["model"])
    export(model, h, w, Path(args.out))


if __name__ == "__main__":
    main()
