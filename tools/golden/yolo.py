#!/usr/bin/env python3
"""Golden values for truss's YOLO decoder (crates/truss-detect/src/yolo).

Writes, once, under crates/truss-detect/tests/fixtures/yolo/:
  * four tiny ONNX models of our own (random weights, built with onnx.helper; no ultralytics code), one per
    output layout truss decodes: detect `[1, 4+nc, N]`, v5 `[1, N, 5+nc]`, pose `[1, 4+nc+3K, N]`, and seg
    `[1, 4+nc+32, N]` + prototypes `[1, 32, H/4, W/4]`; plus one of an unsupported layout;
  * two fixture images (crops of a simulated frame, non-square, of different aspect);
  * golden.json: for each model and image, the raw outputs from Python onnxruntime on the letterboxed input
    and the detections of the numpy reference below (letterbox, decode, per-class NMS, inverse mapping,
    masks cropped to their boxes).

The numpy reference is the specification the Rust decoder is tested against:
  letterbox  r = min(H/h, W/w); new = round(w r), round(h r); left = round((W-new_w)/2 - 0.1),
             top = round((H-new_h)/2 - 0.1) (ultralytics' centring); bilinear resize with pixel centres
             aligned (OpenCV INTER_LINEAR, in float); pad value 114; RGB / 255, CHW.
  decode     detect/pose/seg: score = max class probability; v5: score = objectness x class probability,
             kept when objectness > conf too. Candidates with score > conf.
  NMS        per class, by score (ties: lower anchor first), suppressing IoU > iou, at most max_det kept
             overall by score.
  mapping    x_image = (x_input - left) / r, boxes clipped to the image; keypoints mapped the same way.
  masks      logit = coefficients . prototypes; an image pixel (u, v) is in the mask when its centre lies
             in the box and the logit bilinearly sampled at its centre (mapped to prototype pixels with
             centres aligned) is > 0 (sigmoid > 0.5).

Run: python tools/golden/yolo.py SIM_RUN_DIR   (needs numpy, pillow, onnx, onnxruntime)
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper
from PIL import Image

OUT = Path(__file__).resolve().parents[2] / "crates/truss-detect/tests/fixtures/yolo"
IN_H, IN_W = 64, 96  # the fixture models' input (non-square, multiples of 8)
STRIDE = 8
CONF, IOU, MAX_DET = 0.25, 0.45, 300


def rnd(x):
    """Round half away from zero, as Rust's f64::round."""
    return math.floor(x + 0.5) if x >= 0 else -math.floor(-x + 0.5)


# ---------------------------------------------------------------- models
def conv(name, x, cin, cout, k, stride, rng, scale):
    w = numpy_helper.from_array((rng.standard_normal((cout, cin, k, k)) * scale).astype(np.float32), f"{name}_w")
    b = numpy_helper.from_array((rng.standard_normal(cout) * 0.5).astype(np.float32), f"{name}_b")
    node = helper.make_node("Conv", [x, w.name, b.name], [name], kernel_shape=[k, k], strides=[stride, stride])
    return node, [w, b]


def const(name, arr):
    return numpy_helper.from_array(np.asarray(arr, dtype=np.float32), name)


def head(prefix, rng, cout, act, scale=None):
    """A stride-8 conv on the image, flattened to [1, cout, N], optionally sigmoid and scaled per row."""
    nodes, inits = [], []
    n, i = conv(f"{prefix}_conv", "images", 3, cout, STRIDE, STRIDE, rng, 0.08)
    nodes.append(n)
    inits += i
    inits.append(numpy_helper.from_array(np.array([1, cout, -1], dtype=np.int64), f"{prefix}_shape"))
    nodes.append(helper.make_node("Reshape", [f"{prefix}_conv", f"{prefix}_shape"], [f"{prefix}_flat"]))
    last = f"{prefix}_flat"
    if act:
        nodes.append(helper.make_node("Sigmoid", [last], [f"{prefix}_sig"]))
        last = f"{prefix}_sig"
    if scale is not None:
        inits.append(const(f"{prefix}_scale", np.asarray(scale, dtype=np.float32).reshape(1, cout, 1)))
        nodes.append(helper.make_node("Mul", [last, f"{prefix}_scale"], [f"{prefix}_scaled"]))
        last = f"{prefix}_scaled"
    return nodes, inits, last


def box_head(rng):
    # cx, cy anywhere in the input; w, h up to a third of it, so that neighbours overlap and NMS has work.
    return head("box", rng, 4, True, [IN_W, IN_H, IN_W / 3, IN_H / 3])


def save(model_name, nodes, inits, outputs, names):
    graph = helper.make_graph(
        nodes,
        model_name,
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, IN_H, IN_W])],
        outputs,
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 12)], producer_name="truss")
    model.ir_version = 7
    for key, value in {"names": names, "imgsz": f"[{IN_H}, {IN_W}]", "stride": "8", "author": "truss golden"}.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(model)
    onnx.save(model, OUT / f"{model_name}.onnx")


def out_info(name, shape):
    return helper.make_tensor_value_info(name, TensorProto.FLOAT, shape)


def build_models():
    n_anchor = (IN_H // STRIDE) * (IN_W // STRIDE)
    rng = np.random.default_rng(2026)
    # detect: 3 classes.
    bn, bi, bo = box_head(rng)
    cn, ci, co = head("cls", rng, 3, True)
    cat = helper.make_node("Concat", [bo, co], ["output0"], axis=1)
    save("detect", bn + cn + [cat], bi + ci, [out_info("output0", [1, 7, n_anchor])],
         "{0: 'truss', 1: 'fruit_mature', 2: 'fruit_immature'}")
    # v5: boxes, objectness, 3 classes, anchors first.
    bn, bi, bo = box_head(rng)
    on, oi, oo = head("obj", rng, 1, True)
    cn, ci, co = head("cls", rng, 3, True)
    cat = helper.make_node("Concat", [bo, oo, co], ["cat"], axis=1)
    tr = helper.make_node("Transpose", ["cat"], ["output0"], perm=[0, 2, 1])
    save("v5", bn + on + cn + [cat, tr], bi + oi + ci, [out_info("output0", [1, n_anchor, 8])],
         "{0: 'truss', 1: 'fruit_mature', 2: 'fruit_immature'}")
    # pose: 1 class, 5 keypoints (x, y in input pixels, visibility in [0, 1]) as in seed 001.
    bn, bi, bo = box_head(rng)
    cn, ci, co = head("cls", rng, 1, True)
    kn, ki, ko = head("kpt", rng, 15, True, [IN_W, IN_H, 1.0] * 5)
    cat = helper.make_node("Concat", [bo, co, ko], ["output0"], axis=1)
    save("pose", bn + cn + kn + [cat], bi + ci + ki, [out_info("output0", [1, 20, n_anchor])], "{0: 'fruit'}")
    # seg: 2 classes, 32 mask coefficients, prototypes at stride 4.
    bn, bi, bo = box_head(rng)
    cn, ci, co = head("cls", rng, 2, True)
    mn, mi, mo = head("coef", rng, 32, False)
    cat = helper.make_node("Concat", [bo, co, mo], ["output0"], axis=1)
    pn, pi = conv("output1", "images", 3, 32, 4, 4, rng, 0.08)
    save("seg", bn + cn + mn + [cat, pn], bi + ci + mi + pi,
         [out_info("output0", [1, 38, n_anchor]), out_info("output1", [1, 32, IN_H // 4, IN_W // 4])],
         "{0: 'stem', 1: 'fruit'}")
    # unsupported: one output [1, 7, 8, 12] (a feature map, not a detection layout).
    n, i = conv("output0", "images", 3, 7, STRIDE, STRIDE, rng, 0.08)
    save("unsupported", [n], i, [out_info("output0", [1, 7, IN_H // STRIDE, IN_W // STRIDE])], "{0: 'x'}")


# ---------------------------------------------------------------- reference pipeline
def bilinear(img, out_w, out_h):
    """Bilinear resize of an HxWxC float array, pixel centres aligned, edges clamped (OpenCV INTER_LINEAR)."""
    h, w = img.shape[:2]
    def coords(n_out, n_in):
        s = (np.arange(n_out, dtype=np.float32) + np.float32(0.5)) * np.float32(n_in / n_out) - np.float32(0.5)
        s = np.clip(s, 0, n_in - 1)
        i0 = np.floor(s).astype(np.int64)
        i1 = np.minimum(i0 + 1, n_in - 1)
        return i0, i1, (s - i0).astype(np.float32)
    x0, x1, fx = coords(out_w, w)
    y0, y1, fy = coords(out_h, h)
    top = img[y0][:, x0] * (1 - fx)[None, :, None] + img[y0][:, x1] * fx[None, :, None]
    bot = img[y1][:, x0] * (1 - fx)[None, :, None] + img[y1][:, x1] * fx[None, :, None]
    return top * (1 - fy)[:, None, None] + bot * fy[:, None, None]


def letterbox(rgb, in_h, in_w):
    h, w = rgb.shape[:2]
    r = min(in_h / h, in_w / w)
    new_w, new_h = rnd(w * r), rnd(h * r)
    left, top = rnd((in_w - new_w) / 2 - 0.1), rnd((in_h - new_h) / 2 - 0.1)
    canvas = np.full((in_h, in_w, 3), 114, dtype=np.float32)
    canvas[top : top + new_h, left : left + new_w] = bilinear(rgb.astype(np.float32), new_w, new_h)
    x = (canvas / np.float32(255.0)).transpose(2, 0, 1)[None].astype(np.float32)
    return x, r, left, top


def iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def decode(layout, outputs, img_w, img_h, r, left, top):
    out = outputs[0][0].astype(np.float64)
    if layout == "v5":
        out = out.T
    nc = {"detect": 3, "v5": 3, "pose": 1, "seg": 2}[layout]
    cands = []
    for i in range(out.shape[1]):
        col = out[:, i]
        if layout == "v5":
            obj = col[4]
            cls = col[5 : 5 + nc] * obj
            if obj <= CONF:
                continue
        else:
            cls = col[4 : 4 + nc]
        c = int(np.argmax(cls))
        score = float(cls[c])
        if score <= CONF:
            continue
        cx, cy, bw, bh = col[:4]
        cands.append((score, i, c, [cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], col))
    kept = []
    for c in range(nc):
        mine = sorted((k for k in cands if k[2] == c), key=lambda k: (-k[0], k[1]))
        chosen = []
        for k in mine:
            if all(iou(k[3], j[3]) <= IOU for j in chosen):
                chosen.append(k)
        kept += chosen
    kept = sorted(kept, key=lambda k: (-k[0], k[1]))[:MAX_DET]
    dets = []
    for score, i, c, b, col in kept:
        x1 = min(max((b[0] - left) / r, 0.0), img_w)
        y1 = min(max((b[1] - top) / r, 0.0), img_h)
        x2 = min(max((b[2] - left) / r, 0.0), img_w)
        y2 = min(max((b[3] - top) / r, 0.0), img_h)
        d = {"anchor": i, "class": c, "score": score, "box": [x1, y1, x2, y2]}
        if layout == "pose":
            k = col[4 + nc :].reshape(5, 3)
            d["keypoints"] = [[(x - left) / r, (y - top) / r, v] for x, y, v in k]
        if layout == "seg":
            d["mask"] = mask(col[4 + nc :], outputs[1][0].astype(np.float64), [x1, y1, x2, y2], r, left, top)
        dets.append(d)
    return dets


def mask(coef, protos, box, r, left, top):
    logit = np.tensordot(coef, protos, axes=1)  # [ph, pw]
    ph, pw = logit.shape
    u0, v0 = math.floor(box[0]), math.floor(box[1])
    u1, v1 = math.ceil(box[2]), math.ceil(box[3])
    rows = []
    for v in range(v0, v1):
        row = []
        for u in range(u0, u1):
            xc, yc = u + 0.5, v + 0.5
            inside = box[0] <= xc < box[2] and box[1] <= yc < box[3]
            px = min(max(((xc * r + left) * pw / IN_W) - 0.5, 0.0), pw - 1)
            py = min(max(((yc * r + top) * ph / IN_H) - 0.5, 0.0), ph - 1)
            x0, y0 = math.floor(px), math.floor(py)
            x1, y1 = min(x0 + 1, pw - 1), min(y0 + 1, ph - 1)
            fx, fy = px - x0, py - y0
            val = (logit[y0, x0] * (1 - fx) + logit[y0, x1] * fx) * (1 - fy) + (
                logit[y1, x0] * (1 - fx) + logit[y1, x1] * fx
            ) * fy
            row.append(1 if inside and val > 0 else 0)
        rows.append("".join(map(str, row)))
    return {"x": u0, "y": v0, "width": u1 - u0, "height": v1 - v0, "rows": rows}


def main():
    run = Path(sys.argv[1])
    OUT.mkdir(parents=True, exist_ok=True)
    build_models()
    frame = np.asarray(Image.open(run / "rgb/000150.png").convert("RGB"))
    images = {"wide.png": frame[300:420, 400:610], "tall.png": frame[250:391, 700:777]}
    for name, img in images.items():
        Image.fromarray(np.ascontiguousarray(img)).save(OUT / name)
    golden = {"conf": CONF, "iou": IOU, "max_det": MAX_DET, "cases": []}
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    for layout in ["detect", "v5", "pose", "seg"]:
        sess = ort.InferenceSession(str(OUT / f"{layout}.onnx"), opts, providers=["CPUExecutionProvider"])
        for name in images:
            img = np.asarray(Image.open(OUT / name).convert("RGB"))
            x, r, left, top = letterbox(img, IN_H, IN_W)
            outputs = sess.run(None, {"images": x})
            dets = decode(layout, outputs, img.shape[1], img.shape[0], r, left, top)
            golden["cases"].append({
                "model": f"{layout}.onnx",
                "image": name,
                "input_checksum": float(x.astype(np.float64).sum()),
                "input_samples": [float(v) for v in x.reshape(-1)[::97]],
                "outputs": [{"shape": list(o.shape), "samples": [float(v) for v in o.reshape(-1)[::7]]}
                            for o in outputs],
                "detections": dets,
            })
            print(f"{layout} {name}: {len(dets)} detections")
    with open(OUT / "golden.json", "w") as f:
        json.dump(golden, f, indent=1)


if __name__ == "__main__":
    main()
