#!/usr/bin/env python3
"""An int8 MobileSAM image encoder from the shared fp32 one, and how it compares (issue 33, item 1).

Writes `encoder_int8.onnx` (ONNX Runtime's dynamic quantization of the MatMul weights, int8) into
OUT_DIR (default: the model cache, $ROTRACK_MODEL_CACHE/mobilesam or ~/.cache/rotrack/models/mobilesam;
never into the repository) and prints its sha256 (with onnxruntime 1.31.1 and onnx 1.24.0 it is
af852d6a49eb90f067b998853b078cab37665a88dd875bf3945a1907477f5e92, the same every run). A config
uses it with `[segmenter] encoder = "<OUT_DIR>/encoder_int8.onnx"` and `encoder_sha256 = "..."`.
Then it measures on the shared test image and on simulator frames (any PNGs given):
- encoder latency, fp32 against int8, ONNX Runtime 1.31.1 on the CPU with THREADS threads;
- the mask of the same box prompt decoded from each embedding: IoU of int8 against fp32.

Usage: quantize_mobilesam.py SHARED_MODELS_DIR TEST_IMAGE [OUT_DIR] [--threads N] [--frames a.png,b.png --boxes x1,y1,x2,y2;...]
Needs `onnxruntime==1.31.1 onnx numpy pillow`.
"""

import argparse
import hashlib
import os
import statistics
import time

import numpy as np
import onnxruntime as ort
from onnxruntime.quantization import QuantType, quantize_dynamic
from PIL import Image

MEAN = np.array([123.675, 116.28, 103.53], dtype=np.float32)
STD = np.array([58.395, 57.12, 57.375], dtype=np.float32)


def preprocess(path):
    im = Image.open(path).convert("RGB")
    w, h = im.size
    s = 1024.0 / max(w, h)
    nw, nh = int(w * s + 0.5), int(h * s + 0.5)
    x = (np.asarray(im.resize((nw, nh), Image.BILINEAR), dtype=np.float32) - MEAN) / STD
    pad = np.zeros((1024, 1024, 3), dtype=np.float32)
    pad[:nh, :nw] = x
    return pad.transpose(2, 0, 1)[None], (h, w), s


def session(path, threads):
    o = ort.SessionOptions()
    o.intra_op_num_threads = threads
    o.inter_op_num_threads = 1
    return ort.InferenceSession(path, o, providers=["CPUExecutionProvider"])


def timed(sess, feed, runs):
    ts = []
    out = None
    for _ in range(runs):
        t = time.perf_counter()
        out = sess.run(None, feed)[0]
        ts.append(time.perf_counter() - t)
    return out, statistics.median(ts), min(ts)


def mask(dec, emb, size, scale, box):
    x1, y1, x2, y2 = box
    coords = np.array([[[x1 * scale, y1 * scale], [x2 * scale, y2 * scale]]], dtype=np.float32)
    feed = {
        "image_embeddings": emb,
        "point_coords": coords,
        "point_labels": np.array([[2, 3]], dtype=np.float32),
        "mask_input": np.zeros((1, 1, 256, 256), dtype=np.float32),
        "has_mask_input": np.zeros(1, dtype=np.float32),
        "orig_im_size": np.array(size, dtype=np.float32),
    }
    return dec.run(None, feed)[0][0, 0] > 0


def iou(a, b):
    u = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / u) if u else 1.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("models")
    ap.add_argument("image")
    ap.add_argument("out", nargs="?")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--box", default="11,20,369,507")
    ap.add_argument("--frames", default="")
    ap.add_argument("--boxes", default="")
    # MatMul only: quantizing the convolutions too (ONNX Runtime's default op list) makes the
    # encoder 2.4x slower here (ConvInteger); MatMul alone makes it 1.3-1.7x faster.
    ap.add_argument("--ops", default="MatMul", help="op types to quantize ('' for ONNX Runtime's list)")
    ap.add_argument("--weights", default="qint8", choices=["qint8", "quint8"])
    ap.add_argument("--per-channel", action="store_true")
    a = ap.parse_args()
    fp32 = os.path.join(a.models, "mobilesam", "encoder.onnx")
    dec_path = os.path.join(a.models, "mobilesam", "decoder.onnx")
    out_dir = a.out or os.path.join(
        os.environ.get("ROTRACK_MODEL_CACHE", os.path.expanduser("~/.cache/rotrack/models")), "mobilesam")
    os.makedirs(out_dir, exist_ok=True)
    int8 = os.path.join(out_dir, "encoder_int8.onnx")
    t = time.perf_counter()
    quantize_dynamic(fp32, int8,
                     weight_type=QuantType.QInt8 if a.weights == "qint8" else QuantType.QUInt8,
                     per_channel=a.per_channel,
                     op_types_to_quantize=a.ops.split(",") if a.ops else None)
    print(f"quantized in {time.perf_counter() - t:.1f} s: {int8} ({os.path.getsize(int8):,} B), "
          f"sha256 {hashlib.sha256(open(int8, 'rb').read()).hexdigest()}")
    enc32, enc8 = session(fp32, a.threads), session(int8, a.threads)
    dec = session(dec_path, a.threads)
    cases = [(a.image, [float(v) for v in a.box.split(",")])]
    if a.frames:
        boxes = [[float(v) for v in b.split(",")] for b in a.boxes.split(";")]
        cases += list(zip(a.frames.split(","), boxes))
    print(f"ONNX Runtime {ort.__version__}, {a.threads} threads, {a.runs} runs each")
    print("| image | fp32 encoder median (min) | int8 encoder median (min) | speed-up | mask IoU int8 vs fp32 | fp32 mask px | int8 mask px |")
    print("|---|---|---|---|---|---|---|")
    for path, box in cases:
        x, size, scale = preprocess(path)
        e32, m32, n32 = timed(enc32, {"input": x}, a.runs)
        e8, m8, n8 = timed(enc8, {"input": x}, a.runs)
        k32, k8 = mask(dec, e32, size, scale, box), mask(dec, e8, size, scale, box)
        print(f"| {os.path.basename(path)} | {m32 * 1000:.0f} ms ({n32 * 1000:.0f}) | {m8 * 1000:.0f} ms ({n8 * 1000:.0f}) | "
              f"{m32 / m8:.2f}x | {iou(k32, k8):.4f} | {int(k32.sum())} | {int(k8.sum())} |")


if __name__ == "__main__":
    main()
