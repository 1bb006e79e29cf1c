"""The OpenCV side of the image-CMC side by side: BoT-SORT's `gmc.py` methods `orb` and
`sparseOptFlow`, re-implemented here with its parameters, timed per frame on one thread.

Per frame, as `gmc.py` does at downscale 2 (BGR frame in, warp prev -> cur at full resolution out):

* grey (`cvtColor` BGR2GRAY) and `resize` to (w // 2, h // 2), default (bilinear) interpolation;
* `orb`: mask = 2% border off and every detection box (full-res box // 2) off; FAST (threshold 20)
  keypoints, ORB (default `ORB_create()`) descriptors; previous-to-current BFMatcher Hamming
  `knnMatch` k=2, ratio 0.9; displacement below 0.25 of the downscaled image size on each axis;
  then gmc.py's spatial filter: keep a match when (displacement - mean) < 2.5 std on both axes
  (one-sided, as upstream writes it); `estimateAffinePartial2D(RANSAC)` on more than 4 matches;
* `sof`: `goodFeaturesToTrack(maxCorners=1000, qualityLevel=0.01, minDistance=1, blockSize=3,
  useHarrisDetector=False, k=0.04)` with no mask, `calcOpticalFlowPyrLK` with its defaults
  (21x21, 3 levels) from the previous frame's corners, status-1 points,
  `estimateAffinePartial2D(RANSAC)` on more than 4 points;
* the translation is multiplied by the downscale. A failed fit gives the identity.

Timing: `cv2.setNumThreads(1)`, `time.process_time()` around each frame's processing (decoding the
PNG is not timed). Error: the mean distance between estimated and true warp (`gmc_gt.txt`) on the
4 image corners and the centre, full resolution, the Rust benches' statistic.

Run (sequence from `make_hd_pan.py`):
    /tmp/cvenv/bin/python gmc_opencv.py --seq /tmp/hd-pan --method orb
    /tmp/cvenv/bin/python gmc_opencv.py --seq /tmp/hd-pan --method sof
The Rust counterpart: `ROTRACK_CMC_SEQ=/tmp/hd-pan cargo bench -p rotrack-motion-orb --bench
bench_orb` (and `-p rotrack-motion-sof --bench bench_sof`).
"""

import argparse
import os
import statistics
import time

import cv2
import numpy as np

DOWNSCALE = 2


def grey_small(bgr):
    h, w = bgr.shape[:2]
    g = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    return cv2.resize(g, (w // DOWNSCALE, h // DOWNSCALE))


def fit(prev_pts, cur_pts):
    if len(prev_pts) <= 4:
        return np.eye(2, 3)
    a, _ = cv2.estimateAffinePartial2D(prev_pts, cur_pts, method=cv2.RANSAC)
    if a is None:
        return np.eye(2, 3)
    a = a.copy()
    a[:, 2] *= DOWNSCALE
    return a


class Orb:
    def __init__(self):
        self.fast = cv2.FastFeatureDetector_create(20)
        self.orb = cv2.ORB_create()
        self.bf = cv2.BFMatcher(cv2.NORM_HAMMING)
        self.prev = None
        # CPU seconds of the Python ratio test and spatial filter after knnMatch (as in gmc.py).
        self.python_s = 0.0

    def apply(self, bgr, boxes):
        g = grey_small(bgr)
        h, w = g.shape
        mask = np.zeros_like(g)
        mask[int(0.02 * h):int(0.98 * h), int(0.02 * w):int(0.98 * w)] = 255
        for x1, y1, x2, y2 in boxes:
            b = (np.array([x1, y1, x2, y2]) / DOWNSCALE).astype(np.int_)
            mask[b[1]:b[3], b[0]:b[2]] = 0
        kps = self.fast.detect(g, mask)
        kps, desc = self.orb.compute(g, kps)
        prev, self.prev = self.prev, (kps, desc)
        if prev is None:
            return np.eye(2, 3)
        pk, pd = prev
        if pd is None or desc is None:
            return np.eye(2, 3)
        knn = self.bf.knnMatch(pd, desc, 2)
        t0 = time.process_time()
        limit = 0.25 * np.array([w, h])
        src, dst = [], []
        for pair in knn:
            if len(pair) < 2:
                continue
            m, n = pair
            if m.distance >= 0.9 * n.distance:
                continue
            p, c = pk[m.queryIdx].pt, kps[m.trainIdx].pt
            if abs(p[0] - c[0]) < limit[0] and abs(p[1] - c[1]) < limit[1]:
                src.append(p)
                dst.append(c)
        if not src:
            self.python_s += time.process_time() - t0
            return np.eye(2, 3)
        src, dst = np.array(src), np.array(dst)
        d = src - dst
        keep = np.all((d - d.mean(0)) < 2.5 * d.std(0), axis=1)
        self.python_s += time.process_time() - t0
        return fit(src[keep], dst[keep])


class Sof:
    PARAMS = dict(maxCorners=1000, qualityLevel=0.01, minDistance=1, blockSize=3,
                  useHarrisDetector=False, k=0.04)

    def __init__(self):
        self.prev = None
        # (corners of this frame, tracked of the previous frame's) per frame, for --diag.
        self.counts = []

    def apply(self, bgr, boxes):
        g = grey_small(bgr)
        pts = cv2.goodFeaturesToTrack(g, mask=None, **self.PARAMS)
        prev, self.prev = self.prev, (g, pts)
        n = 0 if pts is None else len(pts)
        if prev is None or prev[1] is None:
            self.counts.append((n, 0))
            return np.eye(2, 3)
        pg, pp = prev
        nxt, status, _ = cv2.calcOpticalFlowPyrLK(pg, g, pp, None)
        ok = status.ravel() == 1
        self.counts.append((n, int(ok.sum())))
        return fit(pp[ok].reshape(-1, 2), nxt[ok].reshape(-1, 2))


def corner_error(a, b, w, h):
    pts = np.array([[0, 0, 1], [w, 0, 1], [0, h, 1], [w, h, 1], [w / 2, h / 2, 1]], float)
    return float(np.mean(np.linalg.norm(pts @ a.T - pts @ b.T, axis=1)))


def load(seq):
    truth = []
    with open(os.path.join(seq, "gmc_gt.txt")) as f:
        for line in f:
            v = line.split()
            if v:
                truth.append(np.array([float(x) for x in v[1:7]]).reshape(2, 3))
    boxes = [[] for _ in truth]
    det = os.path.join(seq, "det", "det.txt")
    if os.path.exists(det):
        with open(det) as f:
            for line in f:
                v = line.strip().split(",")
                if len(v) >= 6:
                    k, x, y, bw, bh = int(v[0]), *map(float, v[2:6])
                    boxes[k - 1].append((x, y, x + bw, y + bh))
    return truth, boxes


def frame_path(seq, k):
    for ext in ("png", "jpg"):
        p = os.path.join(seq, "img1", f"{k + 1:06d}.{ext}")
        if os.path.exists(p):
            return p
    raise FileNotFoundError(f"frame {k + 1} of {seq}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seq", required=True)
    ap.add_argument("--method", choices=["orb", "sof"], required=True)
    ap.add_argument("--diag", action="store_true",
                    help="sof: print the corners kept and points tracked per frame")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    truth, boxes = load(args.seq)
    gmc = Orb() if args.method == "orb" else Sof()
    times, errors = [], []
    for k in range(len(truth)):
        img = cv2.imread(frame_path(args.seq, k), cv2.IMREAD_COLOR)
        t0 = time.process_time()
        a = gmc.apply(img, boxes[k])
        t1 = time.process_time()
        if k == 0:
            continue
        times.append((t1 - t0) * 1e3)
        errors.append(corner_error(a, truth[k], img.shape[1], img.shape[0]))
    print(f"opencv {cv2.__version__} {args.method}: {len(times)} frames, CPU ms/frame (1 thread) "
          f"fastest {min(times):.2f} median {statistics.median(times):.2f} "
          f"mean {statistics.fmean(times):.2f}; error px mean {statistics.fmean(errors):.3f} "
          f"median {statistics.median(errors):.3f} max {max(errors):.3f}")
    if args.diag and isinstance(gmc, Sof):
        for k, (n, tracked) in enumerate(gmc.counts):
            print(f"  frame {k + 1}: corners {n} tracked (of the previous frame's) {tracked}")
        c = [n for n, _ in gmc.counts]
        t = [m for _, m in gmc.counts[1:]]
        print(f"  corners per frame: median {statistics.median(c)} min {min(c)} max {max(c)}; "
              f"tracked: median {statistics.median(t)}")
    if isinstance(gmc, Orb):
        print(f"  of which the Python ratio test and spatial filter: "
              f"{gmc.python_s * 1e3 / len(times):.2f} ms/frame (mean)")


if __name__ == "__main__":
    main()
