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

`--lowtex` renders HD-LOWTEX instead, a stand-in for a handheld indoor recording (low texture,
motion blur), with the same camera path, boxes and file layout. The canvas is a room-like scene
(`lowtex_canvas`): large flat walls and panels of a few grey levels under a smooth illumination
gradient, soft edges, faint paint grain, and the photo only as two small, strongly blurred,
low-contrast pictures on the wall; almost grey (a slight warm tint). Each frame averages 9
renders over an exposure of 0.6 frame intervals centred on the frame time (motion blur along the
true motion, shake included), then adds Gaussian sensor noise (sigma 3) and a slight defocus.
The true warp is still A_k * A_{k-1}^-1 at the exposure centres. Deterministic (`--seed`, default
33): `/tmp/cvenv/bin/python make_hd_pan.py --lowtex --image
../../../../shared/testdata/images/astronaut.png --out /tmp/hd-lowtex --frames 300`.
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


def lowtex_canvas(path, rng):
    """A 3072x2304 BGR room-like canvas: big flat regions, few soft edges, little texture."""
    ch, cw = 2304, 3072
    yy, xx = np.mgrid[0:ch, 0:cw].astype(np.float32)
    # The camera sees canvas x 300-2650, y 300-1320. Walls: three planes split at two vertical
    # room corners, floor below a horizon line.
    g = np.full((ch, cw), 150.0, np.float32)
    g[:, 1100:2050] = 138.0
    g[:, 2050:] = 128.0
    g[1150:, :] = 96.0
    # Smooth illumination: a broad light fall-off from the upper left.
    g *= 0.85 + 0.25 * np.exp(-(((xx - 700) / 1600.0) ** 2 + ((yy - 300) / 1300.0) ** 2))
    # Panels: a door, a cupboard, a window, a table, a skirting board (a few grey levels apart).
    for (x1, y1, x2, y2, v) in [(350, 560, 650, 1150, 118), (1150, 880, 1650, 1150, 112),
                                (2150, 420, 2600, 800, 172), (700, 1040, 1050, 1260, 80),
                                (0, 1125, cw, 1150, 104)]:
        g[y1:y2, x1:x2] = v
    # A shelf of books, switches and sockets (random widths and grey levels).
    x = 1750
    while x < 2250:
        w = int(rng.integers(18, 45))
        top = 1000 - int(rng.integers(90, 170))
        g[top:1000, x:x + w] = float(rng.integers(95, 165))
        x += w + int(rng.integers(0, 4))
    g[1000:1015, 1740:2260] = 90.0
    for _ in range(10):
        x, y = int(rng.integers(300, 2600)), int(rng.integers(450, 1100))
        g[y:y + 40, x:x + 28] = float(rng.integers(160, 200))
    # Two pictures on the wall: the photo, blurred and flattened to a low contrast.
    photo = cv2.cvtColor(cv2.imread(path, cv2.IMREAD_COLOR), cv2.COLOR_BGR2GRAY).astype(np.float32)
    photo = cv2.GaussianBlur(photo, (0, 0), 4.0)
    for (x, y, s) in [(1250, 330, 0.8), (700, 420, 0.4)]:
        p = cv2.resize(photo, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        h, w = p.shape
        g[y:y + h, x:x + w] = 135.0 + 0.3 * (p - p.mean())
    # Soft edges (the scene is a little out of focus), then faint paint grain.
    g = cv2.GaussianBlur(g, (0, 0), 3.0)
    grain = cv2.GaussianBlur(rng.normal(0.0, 1.0, (ch, cw)).astype(np.float32), (0, 0), 2.0)
    g += 6.0 * grain
    tint = np.array([0.96, 1.0, 1.04], np.float32)
    return np.clip(g[:, :, None] * tint, 0, 255).astype(np.float32)


def render_lowtex(canvas, k):
    """Frame k of HD-LOWTEX before noise: 9 renders over a 0.6-frame exposure, averaged."""
    acc = np.zeros((H, W, 3), np.float32)
    taps = 9
    for i in range(taps):
        t = k + 0.6 * ((i + 0.5) / taps - 0.5)
        acc += cv2.warpAffine(canvas, camera(t), (W, H), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_REFLECT)
    return cv2.GaussianBlur(acc / taps, (0, 0), 0.8)


def to3(a):
    return np.vstack([a, [0.0, 0.0, 1.0]])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--image", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--lowtex", action="store_true", help="render HD-LOWTEX (see above)")
    ap.add_argument("--seed", type=int, default=33, help="HD-LOWTEX's noise seed")
    args = ap.parse_args()
    if args.lowtex:
        rng = np.random.default_rng(args.seed)
        canvas = lowtex_canvas(args.image, rng)
        sigma = 3.0
    else:
        canvas = canvas_from(args.image)
        rng = np.random.default_rng(17)
        sigma = 2.0
    os.makedirs(os.path.join(args.out, "img1"), exist_ok=True)
    os.makedirs(os.path.join(args.out, "det"), exist_ok=True)
    patch_src = canvas[1500:1500 + H, 1700:1700 + W]
    gt, det = [], []
    prev = None
    for k in range(args.frames):
        a = camera(k)
        if args.lowtex:
            frame = render_lowtex(canvas, k)
        else:
            frame = cv2.warpAffine(canvas, a, (W, H), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_REFLECT)
        for (x1, y1, x2, y2) in BOXES:
            frame[y1:y2, x1:x2] = patch_src[y1:y2, x1:x2]
            det.append(f"{k + 1},-1,{x1},{y1},{x2 - x1},{y2 - y1},0.9,-1,-1,-1")
        noisy = frame.astype(np.float32) + rng.normal(0.0, sigma, frame.shape).astype(np.float32)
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
