#!/usr/bin/env python3
"""Golden logistic fits for truss-grow: scipy.optimize.curve_fit of seed 003's eq. 5 on committed series.

Writes crates/truss-grow/tests/fixtures/curve_fit.json: per series the days, sizes (noisy logistic samples,
some ripeness-like, some cut before the plateau), the start p0 and curve_fit's (A, x0, d) with tolerances
tightened to 1e-14 so the reference is the optimum itself. Run: python3 tools/golden/grow_curve_fit.py
(scipy 1.17.1, numpy 2.4).
"""
import json
import pathlib

import numpy as np
from scipy.optimize import curve_fit

OUT = pathlib.Path(__file__).resolve().parents[2] / "crates/truss-grow/tests/fixtures"


def logistic(x, a, x0, d):
    return a / (1.0 + np.exp(-d * (x - x0)))


def start(x, y):
    """The same start as truss_grow::Logistic::start_from_data (documented there)."""
    a = float(np.max(y))

    def cross(level):
        for i in range(len(x) - 1):
            if y[i] < level <= y[i + 1]:
                return x[i] + (level - y[i]) / (y[i + 1] - y[i]) * (x[i + 1] - x[i])
        return None

    span = max(x[-1] - x[0], 1.0)
    x0 = cross(a / 2)
    x0 = x[0] + span / 2 if x0 is None else x0
    lo, hi = cross(a / 4), cross(3 * a / 4)
    d = 2 * np.log(3) / (hi - lo) if lo is not None and hi is not None and hi > lo else 4 / span
    return [a, float(x0), float(d)]


def main():
    rng = np.random.default_rng(5)
    series = []
    for k in range(12):
        a, x0, d = rng.uniform(20, 45), rng.uniform(10, 30), rng.uniform(0.12, 0.4)
        first, days = int(rng.integers(0, 6)), int(rng.integers(20, 45))
        x = np.arange(first, first + days, dtype=float)
        if k % 4 == 3:
            x = np.sort(rng.choice(x, size=len(x) * 2 // 3, replace=False))
        y = logistic(x, a, x0, d) * (1 + rng.normal(0, 0.03, size=len(x))) + rng.normal(0, 0.3, size=len(x))
        p0 = start(x, y)
        popt, _ = curve_fit(logistic, x, y, p0=p0, ftol=1e-14, xtol=1e-14, gtol=0.0, maxfev=100000)
        series.append({"x": x.tolist(), "y": y.tolist(), "p0": p0, "popt": popt.tolist(), "truth": [a, x0, d]})
    doc = {"generator": "tools/golden/grow_curve_fit.py", "scipy": __import__("scipy").__version__, "series": series}
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "curve_fit.json").write_text(json.dumps(doc))
    print(len(series), "series")


if __name__ == "__main__":
    main()
