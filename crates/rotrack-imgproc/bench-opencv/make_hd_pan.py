"""Renders HD-PAN: a 1280x720 camera pan with hand shake over a large textured canvas made from a
real photo, with its true per-frame warps and a few still boxes, in the MOTChallenge layout that
the Rust benches and `gmc_opencv.py` read:

    <out>/img1/000001.png ...   lossless frames (both sides decode the same pixels)
    <out>/gmc_gt.txt            `index h00 h01 h02 h10 h11 h12`: the warp from frame k-1 to frame k
    <out>/det/det.txt           MOTChallenge detections: three boxes that stay put in the image

The canvas is `astronaut.png` upscaled 1.5x and mirror-tiled 4x3 (3072x2304). Frame k shows the
canvas through a similarity A_k (a steady pan of 3.5 px/frame right and 1 px/frame down, a hand
shake of a few px per frame, a slow roll of up to 0.6 degrees and a zoom of 1 +- 1.5%), bilinear,
plus Gaussian sensor noise (sigma 2 grey levels, fixed seed). The boxes hold patches of another
part of the canvas that move with the camera (a person walking alongside), so they disagree with
the background motion and must be masked or rejected. The true warp prev -> cur is
A_k * A_{k-1}^-1 (background only).

Needs numpy and OpenCV (only for resize / warpAffine / PNG): `/tmp/cvenv/bin/python make_hd_pan.py
--image ../../../../shared/testdata/images/astronaut.png --out /tmp/hd-pan --frames 300`.
"""

import argparse
import math
import os

import cv2
import numpy as np

W, H = 1280, 720
BOXES = [(100, 200, 180, 400), (600, 300, 660, 460), (1000, 100, 1100, 350)]


def canvas_from(path):
    img = cv2.imread(path, cv2.IMREAD_COLOR)
    img = cv2.resize(img, None, fx=1.5, fy=1.5, interpolation=cv2.INTER_CUBIC)
    row = np.hstack([img, img[:, ::-1], img, img[:, ::-1]])
    return np.vstack([row, row[::-1], row])


def camera(k):
    """The similarity A_k (2x3) taking canvas to frame k coordinates."""
    t = k / 30.0
    cx = 300 + 3.5 * k + 6.0 * math.sin(2 * math.pi * 1.3 * t) + 3.0 * math.sin(2 * math.pi * 3.1 * t)
    cy = 300 + 1.0 * k + 5.0 * math.sin(2 * math.pi * 1.7 * t + 1.0) + 2.0 * math.sin(2 * math.pi * 4.3 * t)
    angle = math.radians(0.6 * math.sin(2 * math.pi * 0.4 * t))
    scale = 1.0 + 0.015 * math.sin(2 * math.pi * 0.25 * t)
    c, s = scale * math.cos(angle), scale * math.sin(angle)
    # frame = R * (canvas - centre_k) + frame centre, centre_k the canvas point at the frame centre.
    ox, oy = cx + W / 2, cy + H / 2
    return np.array([[c, -s, W / 2 - (c * ox - s * oy)], [s, c, H / 2 - (s * ox + c * oy)]])


def to3(a):
    return np.vstack([a, [0.0, 0.0, 1.0]])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--image", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--frames", type=int, default=300)
    args = ap.parse_args()
    canvas = canvas_from(args.image)
    rng = np.random.default_rng(17)
    os.makedirs(os.path.join(args.out, "img1"), exist_ok=True)
    os.makedirs(os.path.join(args.out, "det"), exist_ok=True)
    patch_src = canvas[1500:1500 + H, 1700:1700 + W]
    gt, det = [], []
    prev = None
    for k in range(args.frames):
        a = camera(k)
        frame = cv2.warpAffine(canvas, a, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        for (x1, y1, x2, y2) in BOXES:
            frame[y1:y2, x1:x2] = patch_src[y1:y2, x1:x2]
            det.append(f"{k + 1},-1,{x1},{y1},{x2 - x1},{y2 - y1},0.9,-1,-1,-1")
        noisy = frame.astype(np.float32) + rng.normal(0.0, 2.0, frame.shape).astype(np.float32)
        frame = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        cv2.imwrite(os.path.join(args.out, "img1", f"{k + 1:06d}.png"), frame)
        w = np.eye(3) if prev is None else to3(a) @ np.linalg.inv(to3(prev))
        gt.append(f"{k}\t" + "\t".join(f"{v:.8f}" for v in w[:2].ravel()))
        prev = a
    with open(os.path.join(args.out, "gmc_gt.txt"), "w") as f:
        f.write("\n".join(gt) + "\n")
    with open(os.path.join(args.out, "det", "det.txt"), "w") as f:
        f.write("\n".join(det) + "\n")


if __name__ == "__main__":
    main()
