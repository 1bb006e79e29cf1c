#!/usr/bin/env python3
"""Python ONNX Runtime baseline for the YOLOX-Nano latency figure in BENCHMARKS.md.

Times `InferenceSession.run` on a letterboxed 640x480 frame (the same input the Rust benchmark feeds),
with 2 intra-op threads, and prints the median and mean over N runs after warm-up.

    python3 -m venv /tmp/ortvenv && /tmp/ortvenv/bin/pip install onnxruntime==1.31.1 numpy
    /tmp/ortvenv/bin/python scripts/bench_yolox_onnxruntime.py ../shared/models/yolox_nano.onnx
"""
import statistics
import sys
import time

import numpy as np
import onnxruntime as ort


def main() -> None:
    model = sys.argv[1]
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 2
    sess = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
    # A deterministic 640x480 frame, letterboxed to 416x416 (r = 0.65 -> 416x312 at the top-left).
    rng = np.random.default_rng(0)
    x = np.full((1, 3, 416, 416), 114.0, dtype=np.float32)
    x[:, :, :312, :] = rng.integers(0, 256, size=(1, 3, 312, 416)).astype(np.float32)
    name = sess.get_inputs()[0].name
    for _ in range(20):
        sess.run(None, {name: x})
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        sess.run(None, {name: x})
        times.append((time.perf_counter() - t0) * 1e3)
    print(f"onnxruntime {ort.__version__}, 2 threads, {runs} runs: median {statistics.median(times):.2f} ms, "
          f"mean {statistics.mean(times):.2f} ms, min {min(times):.2f} ms")


if __name__ == "__main__":
    main()
