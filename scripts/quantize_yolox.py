#!/usr/bin/env python3
"""Does int8 help YOLOX-Nano on a CPU? (issue 33, item 1: measured, not shipped.)

Quantizes the shared fp32 YOLOX-Nano with ONNX Runtime in two ways:
- dynamic: int8 weights, activations quantized at run time (ConvInteger), as for MobileSAM;
- static: QDQ, per-channel int8 weights and uint8 activations calibrated (MinMax) on simulator
  frames, which ONNX Runtime runs with its QLinearConv kernels (VNNI where the CPU has it).
Writes the models into OUT_DIR (default /tmp/yolox-int8; never the repository), then on every frame
given (the colour PNGs of `rotrack sim` sequences; calibration uses every CALIB-th frame, the
comparison all others):
- latency of each model with ONNX Runtime 1.31.1 on the CPU, 1 and 2 threads (median, min);
- person detections (score >= SCORE, class-wise NMS 0.45, the MODELS.md decode) of each int8
  model against fp32's: recall and precision at IoU >= 0.5, and the mean score difference.

Usage: quantize_yolox.py SHARED_MODELS_DIR SEQ_DIR [SEQ_DIR ...] [--out OUT_DIR] [--runs N]
Needs `onnxruntime==1.31.1 onnx numpy pillow`.
"""

import argparse
import glob
import os
import statistics
import time

import numpy as np
import onnxruntime as ort
from onnxruntime.quantization import (CalibrationDataReader, QuantFormat, QuantType,
                                      quantize_dynamic, quantize_static)
from PIL import Image

SIZE = 416


def letterbox(path):
    im = np.asarray(Image.open(path).convert("RGB"), dtype=np.float32)[:, :, ::-1]  # BGR
    h, w = im.shape[:2]
    r = min(SIZE / h, SIZE / w)
    nh, nw = int(h * r), int(w * r)
    resized = np.asarray(Image.fromarray(im.astype(np.uint8)).resize((nw, nh), Image.BILINEAR),
                         dtype=np.float32)
    x = np.full((SIZE, SIZE, 3), 114.0, dtype=np.float32)
    x[:nh, :nw] = resized
    return x.transpose(2, 0, 1)[None].copy(), r


def decode(out, r, score):
    grids, strides = [], []
    for s in (8, 16, 32):
        n = SIZE // s
        gy, gx = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        grids.append(np.stack([gx.ravel(), gy.ravel()], 1))
        strides.append(np.full(n * n, s))
    g, st = np.concatenate(grids), np.concatenate(strides)[:, None]
    o = out[0]
    cxy = (o[:, :2] + g) * st
    wh = np.exp(o[:, 2:4]) * st
    sc = o[:, 4] * o[:, 5]  # person = class 0
    keep = sc >= score
    b = np.concatenate([cxy - wh / 2, cxy + wh / 2], 1)[keep] / r
    sc = sc[keep]
    order = np.argsort(-sc)
    b, sc = b[order], sc[order]
    picked = []
    for i in range(len(b)):
        if all(iou(b[i], b[j]) <= 0.45 for j in picked):
            picked.append(i)
    return b[picked], sc[picked]


def iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    u = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / u if u > 0 else 0.0


def match(ref, got):
    """Greedy one-to-one matches at IoU >= 0.5: (matched, score differences)."""
    used, diffs = set(), []
    for i, (rb, rs) in enumerate(zip(*ref)):
        best, bj = 0.5, None
        for j, gb in enumerate(got[0]):
            if j not in used and iou(rb, gb) >= best:
                best, bj = iou(rb, gb), j
        if bj is not None:
            used.add(bj)
            diffs.append(abs(float(rs) - float(got[1][bj])))
    return len(diffs), diffs


class Frames(CalibrationDataReader):
    def __init__(self, inputs):
        self.it = iter(inputs)

    def get_next(self):
        x = next(self.it, None)
        return None if x is None else {"images": x}


def session(path, threads):
    o = ort.SessionOptions()
    o.intra_op_num_threads = threads
    o.inter_op_num_threads = 1
    return ort.InferenceSession(path, o, providers=["CPUExecutionProvider"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("models")
    ap.add_argument("seqs", nargs="+")
    ap.add_argument("--out", default="/tmp/yolox-int8")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--calib", type=int, default=10, help="every CALIB-th frame calibrates")
    ap.add_argument("--score", type=float, default=0.1)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    fp32 = os.path.join(a.models, "yolox_nano.onnx")
    frames = sorted(f for s in a.seqs for f in glob.glob(os.path.join(s, "img1", "*.png")))
    data = [letterbox(f) for f in frames]
    calib = [x for i, (x, _) in enumerate(data) if i % a.calib == 0]
    test = [d for i, d in enumerate(data) if i % a.calib != 0]
    print(f"{len(frames)} frames from {len(a.seqs)} sequences: {len(calib)} calibrate, {len(test)} compared")

    dyn = os.path.join(a.out, "yolox_nano_dynamic_int8.onnx")
    quantize_dynamic(fp32, dyn, weight_type=QuantType.QInt8)
    # Per-channel QDQ needs DequantizeLinear's `axis` (opset 13); the shared export is opset 11.
    import onnx
    from onnx import version_converter
    fp32_13 = os.path.join(a.out, "yolox_nano_opset13.onnx")
    onnx.save(version_converter.convert_version(onnx.load(fp32), 13), fp32_13)
    stat = os.path.join(a.out, "yolox_nano_static_int8.onnx")
    quantize_static(fp32_13, stat, Frames(calib), quant_format=QuantFormat.QDQ, per_channel=True,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8)
    models = {"fp32": fp32, "dynamic int8": dyn, "static int8 (QDQ)": stat}
    print(f"ONNX Runtime {ort.__version__}")
    print("| model | size | 1 thread median (min) | 2 threads median (min) |")
    print("|---|---|---|---|")
    x0 = test[0][0]
    for name, path in models.items():
        cells = []
        for t in (1, 2):
            s = session(path, t)
            for _ in range(5):
                s.run(None, {"images": x0})
            ts = []
            for _ in range(a.runs):
                t0 = time.perf_counter()
                s.run(None, {"images": x0})
                ts.append((time.perf_counter() - t0) * 1e3)
            cells.append(f"{statistics.median(ts):.2f} ms ({min(ts):.2f})")
        print(f"| {name} | {os.path.getsize(path) / 1e6:.2f} MB | {cells[0]} | {cells[1]} |")

    sessions = {k: session(p, 2) for k, p in models.items()}
    dets = {k: [decode(s.run(None, {"images": x})[0], r, a.score) for x, r in test]
            for k, s in sessions.items()}
    ref = dets["fp32"]
    n_ref = sum(len(d[0]) for d in ref)
    print(f"\nperson detections with score >= {a.score}: fp32 {n_ref} on {len(test)} frames")
    print("| model | detections | recall vs fp32 | precision vs fp32 | mean abs score difference |")
    print("|---|---|---|---|---|")
    for k in models:
        if k == "fp32":
            continue
        m, diffs, n = 0, [], 0
        for r_, g_ in zip(ref, dets[k]):
            mm, dd = match(r_, g_)
            m += mm
            diffs += dd
            n += len(g_[0])
        print(f"| {k} | {n} | {m / max(n_ref, 1):.4f} | {m / max(n, 1):.4f} | "
              f"{statistics.mean(diffs) if diffs else 0:.4f} |")


if __name__ == "__main__":
    main()
