#!/usr/bin/env python3
"""Golden CIELAB for truss-grow: scikit-image's rgb2lab (D65, 2°) of a committed table of 8-bit sRGB colours.

Writes crates/truss-grow/tests/fixtures/lab.csv (r,g,b,L,a,b): the 6x6x6 cube corners plus tomato greens,
oranges and reds. Run: python3 tools/golden/grow_lab.py (scikit-image 0.26.0).
"""
import pathlib

import numpy as np
from skimage.color import rgb2lab

OUT = pathlib.Path(__file__).resolve().parents[2] / "crates/truss-grow/tests/fixtures"


def main():
    levels = [0, 51, 102, 153, 204, 255]
    rows = [(r, g, b) for r in levels for g in levels for b in levels]
    rows += [(86, 140, 52), (120, 160, 60), (200, 170, 70), (220, 120, 60), (210, 60, 40), (170, 30, 25), (5, 3, 2)]
    rgb = np.array(rows, dtype=np.uint8).reshape(-1, 1, 3)
    lab = rgb2lab(rgb, illuminant="D65", observer="2").reshape(-1, 3)
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / "lab.csv", "w") as f:
        f.write("r,g,b,L,a,b\n")
        for (r, g, b), (l, a, bb) in zip(rows, lab):
            f.write(f"{r},{g},{b},{l:.10f},{a:.10f},{bb:.10f}\n")
    print(len(rows), "colours")


if __name__ == "__main__":
    main()
