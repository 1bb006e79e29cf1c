"""Frames per second of tracker update loops in Python, side by side on the same detections.

Trackers: `rotrack.Tracker` (configs bytetrack and botsort, numpy rows in and out), supervision's
`ByteTrack.update_with_detections` (supervision <= 0.30; later versions moved it to `trackers`),
roboflow `trackers`' `ByteTrackTracker` and `BoTSORTTracker`
(CMC off: update only, as rotrack's botsort config). Each loop feeds the MOTChallenge 2015
detections of the shared sequences (TUD-Campus, TUD-Stadtmitte, PETS09-S2L1, KITTI-17) frame by
frame, building each library's own input object inside the timed loop (the user's Python loop
overhead included); the detections are read from det.txt once, before timing. The figure is the
best of `--repeat` runs of all sequences (a fresh tracker per sequence).

    python crates/rotrack-py/bench/bench_update.py [--shared ../shared] [--repeat 5]
"""

import argparse
import os
import pathlib
import time

import numpy as np

SEQUENCES = ["TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1", "KITTI-17"]


def load(mot15: pathlib.Path):
    seqs = []
    for name in SEQUENCES:
        seq = mot15 / name
        n = 0
        for line in (seq / "seqinfo.ini").read_text().splitlines():
            if line.startswith("seqLength"):
                n = int(line.split("=")[1])
        rows = np.loadtxt(seq / "det" / "det.txt", delimiter=",", ndmin=2)
        frames = []
        for f in range(1, n + 1):
            r = rows[rows[:, 0] == f]
            d = np.zeros((len(r), 6))
            d[:, 0], d[:, 1] = r[:, 2], r[:, 3]
            d[:, 2], d[:, 3] = r[:, 2] + r[:, 4], r[:, 3] + r[:, 5]
            d[:, 4] = r[:, 6]
            frames.append(np.ascontiguousarray(d))
        seqs.append(frames)
    return seqs


def rotrack_loop(config):
    import rotrack

    def run(frames):
        t = rotrack.Tracker(config, frame_rate=30)
        rows = 0
        for d in frames:
            rows += len(t.update(d))
        return rows

    return run


def supervision_loop():
    import supervision as sv

    def run(frames):
        t = sv.ByteTrack(frame_rate=30)
        rows = 0
        for d in frames:
            det = sv.Detections(xyxy=d[:, :4], confidence=d[:, 4],
                                class_id=d[:, 5].astype(int))
            rows += len(t.update_with_detections(det))
        return rows

    return run


def trackers_loop(kind):
    import supervision as sv
    import trackers

    def run(frames):
        if kind == "bytetrack":
            t = trackers.ByteTrackTracker(frame_rate=30)
        else:
            t = trackers.BoTSORTTracker(frame_rate=30, enable_cmc=False)
        rows = 0
        for d in frames:
            det = sv.Detections(xyxy=d[:, :4], confidence=d[:, 4],
                                class_id=d[:, 5].astype(int))
            rows += len(t.update(det))
        return rows

    return run


def main():
    here = pathlib.Path(__file__).resolve()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=os.environ.get("ROTRACK_SHARED",
                                                      here.parents[3].parent / "shared"))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    seqs = load(pathlib.Path(args.shared) / "testdata" / "mot15")
    n_frames = sum(len(s) for s in seqs)
    n_dets = sum(len(d) for s in seqs for d in s)
    loops = [
        ("rotrack.Tracker (bytetrack)", rotrack_loop("bytetrack")),
        ("rotrack.Tracker (botsort)", rotrack_loop("botsort")),
        ("supervision ByteTrack", supervision_loop()),
        ("trackers ByteTrackTracker", trackers_loop("bytetrack")),
        ("trackers BoTSORTTracker (no CMC)", trackers_loop("botsort")),
    ]
    import importlib.metadata as md

    versions = {}
    for dist in ["rotrack", "supervision", "trackers", "numpy"]:
        try:
            versions[dist] = md.version(dist)
        except md.PackageNotFoundError:
            versions[dist] = "missing"
    print(f"{n_frames} frames, {n_dets} detections; versions: {versions}")
    results = []
    for name, run in loops:
        try:
            best, rows = float("inf"), 0
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                rows = sum(run(s) for s in seqs)
                best = min(best, time.perf_counter() - t0)
            results.append((name, n_frames / best, rows))
        except ImportError as e:
            print(f"SKIP: {name}: {e}")
    fastest_other = max((fps for n, fps, _ in results if not n.startswith("rotrack")), default=0)
    print("| tracker | frames/s | track rows | x fastest non-rotrack |")
    print("|---|---:|---:|---:|")
    for name, fps, rows in results:
        ratio = f"{fps / fastest_other:.1f}" if fastest_other else "-"
        print(f"| {name} | {fps:,.0f} | {rows} | {ratio} |")


if __name__ == "__main__":
    main()
