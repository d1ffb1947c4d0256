#!/usr/bin/env python3
"""Golden values for truss-stereo from OpenCV (opencv-python-headless).

Writes crates/truss-stereo/tests/data/opencv_golden.json:
  * chessboard: findChessboardCorners + cornerSubPix on ../shared/data/opencv-chessboard (13 pairs, 9x6),
    calibrateCamera (left, right), stereoCalibrate (CALIB_FIX_INTRINSIC, OpenCV's default), stereoRectify
    (alpha = -1, CALIB_ZERO_DISPARITY, OpenCV's defaults);
  * motorcycle: StereoSGBM (MODE_SGBM and MODE_HH) on ../shared/data/stereo-motorcycle, grayscale, with the
    parameters below; bad-2.0 against motorcycle_disp.npz (+inf = unknown) on all known pixels and on the
    non-occluded ones (same occlusion rule as the Rust test: see nonocc_mask), plus OpenCV's time per frame.

Run once (never from cargo test):
  python3 -m venv /tmp/venv-cv && /tmp/venv-cv/bin/pip install opencv-python-headless numpy
  TRUSS_DATA=../shared/data /tmp/venv-cv/bin/python tools/golden/stereo_golden.py
"""

import glob
import json
import os
import sys
import time

import cv2
import numpy as np

DATA = os.environ.get("TRUSS_DATA", "../shared/data")
OUT = os.path.join(os.path.dirname(__file__), "..", "..", "crates", "truss-stereo", "tests", "data", "opencv_golden.json")

BOARD = (9, 6)  # inner corners per row, per column
SQUARE_M = 0.025
# cornerSubPix settings of OpenCV's samples/cpp/stereo_calib.cpp.
SUBPIX_WIN = (11, 11)  # half sizes: a 23x23 window
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)

# StereoSGBM settings used for the golden bad-2.0 and for `truss bench stereo` (the same numbers in Rust).
SGBM = dict(
    minDisparity=0,
    numDisparities=64,
    blockSize=5,
    P1=8 * 25,
    P2=32 * 25,
    disp12MaxDiff=1,
    preFilterCap=63,
    uniquenessRatio=10,
    speckleWindowSize=100,
    speckleRange=2,
)
BAD_THRESHOLD_PX = 2.0
# Middlebury calibration of the downsampled pair (SOURCE.txt): depth Z = baseline * f / (d + doffs).
FOCAL_PX, DOFFS_PX, BASELINE_MM = 994.978, 31.086, 193.001
OCCLUSION_MARGIN_PX = 1.0
TIMING_REPEATS = 10


def nonocc_mask(gt):
    """Known pixels that are visible in the right image: x - d inside the image and no left pixel with a
    disparity more than OCCLUSION_MARGIN_PX larger lands on the same right pixel (z-buffer per row)."""
    h, w = gt.shape
    known = np.isfinite(gt)
    mask = np.zeros_like(known)
    for y in range(h):
        zbuf = np.full(w, -np.inf)
        for x in range(w):
            d = gt[y, x]
            if np.isfinite(d):
                xr = int(np.floor(x - d + 0.5))
                if 0 <= xr < w and d > zbuf[xr]:
                    zbuf[xr] = d
        for x in range(w):
            d = gt[y, x]
            if np.isfinite(d):
                xr = int(np.floor(x - d + 0.5))
                mask[y, x] = 0 <= xr < w and zbuf[xr] <= d + OCCLUSION_MARGIN_PX
    return mask


def bad_rate(disp16, gt, mask):
    """Share of mask pixels whose estimate is invalid (< minDisparity) or off by more than the threshold."""
    d = disp16.astype(np.float64) / 16.0
    valid = disp16 >= SGBM["minDisparity"] * 16
    bad = (~valid) | (np.abs(d - gt) > BAD_THRESHOLD_PX)
    return float(np.count_nonzero(bad & mask)) / float(np.count_nonzero(mask))


def chessboard():
    root = os.path.join(DATA, "opencv-chessboard")
    obj = np.zeros((BOARD[0] * BOARD[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0 : BOARD[0], 0 : BOARD[1]].T.reshape(-1, 2) * SQUARE_M
    out = {"board": list(BOARD), "square_m": SQUARE_M, "subpix_win": list(SUBPIX_WIN)}
    corners = {}
    size = None
    for side in ("left", "right"):
        views = []
        for path in sorted(glob.glob(os.path.join(root, f"{side}*.jpg"))):
            gray = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
            size = gray.shape[::-1]
            ok, c = cv2.findChessboardCorners(gray, BOARD, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
            if not ok:
                print(f"no corners in {path}", file=sys.stderr)
                continue
            c = cv2.cornerSubPix(gray, c, SUBPIX_WIN, (-1, -1), SUBPIX_CRITERIA)
            views.append((os.path.basename(path), c.reshape(-1, 2)))
        corners[side] = views
    out["image_size"] = list(size)
    for side in ("left", "right"):
        views = corners[side]
        objs = [obj] * len(views)
        imgs = [c.reshape(-1, 1, 2).astype(np.float32) for _, c in views]
        rms, k, dist, rvecs, tvecs, _, _, per_view = cv2.calibrateCameraExtended(objs, imgs, size, None, None)
        out[side] = {
            "files": [f for f, _ in views],
            "corners": [np.round(c, 4).tolist() for _, c in views],
            "rms_px": rms,
            "per_view_rms_px": per_view.ravel().tolist(),
            "camera_matrix": k.tolist(),
            "distortion": dist.ravel().tolist(),
        }
    names_l = [f[4:] for f in out["left"]["files"]]
    names_r = [f[5:] for f in out["right"]["files"]]
    assert names_l == names_r, "left and right views differ"
    k1 = np.array(out["left"]["camera_matrix"])
    k2 = np.array(out["right"]["camera_matrix"])
    d1 = np.array(out["left"]["distortion"])
    d2 = np.array(out["right"]["distortion"])
    imgs_l = [c.reshape(-1, 1, 2).astype(np.float32) for _, c in corners["left"]]
    imgs_r = [c.reshape(-1, 1, 2).astype(np.float32) for _, c in corners["right"]]
    srms, _, _, _, _, r, t, e, f = cv2.stereoCalibrate(
        [obj] * len(imgs_l), imgs_l, imgs_r, k1, d1, k2, d2, size, flags=cv2.CALIB_FIX_INTRINSIC
    )
    r1, r2, p1, p2, q, roi1, roi2 = cv2.stereoRectify(k1, d1, k2, d2, size, r, t)
    out["stereo"] = {"rms_px": srms, "R": r.tolist(), "T": t.ravel().tolist()}
    out["rectify"] = {"R1": r1.tolist(), "R2": r2.tolist(), "P1": p1.tolist(), "P2": p2.tolist(), "Q": q.tolist()}
    # One remapped pixel grid check: the rectification maps of the left camera at a few pixels.
    mx, my = cv2.initUndistortRectifyMap(k1, d1, r1, p1, size, cv2.CV_32FC1)
    samples = [(0, 0), (320, 240), (639, 479), (100, 400), (600, 50)]
    out["rectify"]["left_map_samples"] = [[u, v, float(mx[v, u]), float(my[v, u])] for u, v in samples]
    return out


def motorcycle():
    root = os.path.join(DATA, "stereo-motorcycle")
    left = cv2.cvtColor(cv2.imread(os.path.join(root, "motorcycle_left.png")), cv2.COLOR_BGR2GRAY)
    right = cv2.cvtColor(cv2.imread(os.path.join(root, "motorcycle_right.png")), cv2.COLOR_BGR2GRAY)
    gt = np.load(os.path.join(root, "motorcycle_disp.npz"))["arr_0"].astype(np.float64)
    known = np.isfinite(gt)
    nonocc = nonocc_mask(gt)
    strip = np.zeros_like(known)
    strip[:, SGBM["minDisparity"] + SGBM["numDisparities"] :] = True
    out = {
        "params": SGBM,
        "bad_threshold_px": BAD_THRESHOLD_PX,
        "occlusion_margin_px": OCCLUSION_MARGIN_PX,
        "known_px": int(np.count_nonzero(known)),
        "nonocc_px": int(np.count_nonzero(nonocc)),
        "threads": 1,
    }
    cv2.setNumThreads(1)
    for name, mode in (("sgbm", cv2.STEREO_SGBM_MODE_SGBM), ("hh", cv2.STEREO_SGBM_MODE_HH)):
        m = cv2.StereoSGBM_create(mode=mode, **SGBM)
        disp = m.compute(left, right)
        times = []
        for _ in range(TIMING_REPEATS):
            t0 = time.perf_counter()
            m.compute(left, right)
            times.append(time.perf_counter() - t0)
        crop_l, crop_r = np.ascontiguousarray(left[:480, :640]), np.ascontiguousarray(right[:480, :640])
        times_crop = []
        for _ in range(TIMING_REPEATS):
            t0 = time.perf_counter()
            m.compute(crop_l, crop_r)
            times_crop.append(time.perf_counter() - t0)
        d = disp.astype(np.float64) / 16.0
        valid = known & (disp >= SGBM["minDisparity"] * 16)
        z = lambda v: BASELINE_MM * FOCAL_PX / (v + DOFFS_PX)
        out[name] = {
            "depth_err_median_mm": float(np.median(np.abs(z(d[valid]) - z(gt[valid])))),
            "bad2_all": bad_rate(disp, gt, known),
            # Without the left strip x < minDisparity + numDisparities, where StereoSGBM outputs nothing.
            "bad2_all_right_of_strip": bad_rate(disp, gt, known & strip),
            "bad2_nonocc_right_of_strip": bad_rate(disp, gt, nonocc & strip),
            "bad2_nonocc": bad_rate(disp, gt, nonocc),
            "valid_share": float(np.count_nonzero(disp >= 0)) / disp.size,
            "ms_full_1_thread": 1000.0 * float(np.median(times)),
            "ms_640x480_1_thread": 1000.0 * float(np.median(times_crop)),
        }
    return out


def main():
    golden = {"opencv_version": cv2.__version__, "chessboard": chessboard(), "motorcycle": motorcycle()}
    with open(OUT, "w") as f:
        json.dump(golden, f)
    c = golden["chessboard"]
    print(f"left rms {c['left']['rms_px']:.4f} right rms {c['right']['rms_px']:.4f} stereo rms {c['stereo']['rms_px']:.4f}")
    m = golden["motorcycle"]
    for name in ("sgbm", "hh"):
        print(name, {k: round(v, 4) for k, v in m[name].items()})
    print("wrote", os.path.normpath(OUT))


if __name__ == "__main__":
    main()
