#!/usr/bin/env python3
"""`rotrack eval` against TrackEval on a MOT17-sized case, side by side in one run (BENCHMARKS.md,
"Evaluation"): 1,000 frames x 40 gt objects (36 tracked with jitter, a quarter changing id every
150 frames, 4 false positives per frame; gt ids renewed every 250 frames per slot), written as a
MOT17-style sequence. Each tool is timed as a whole process (start, reading the files, all three
metric families HOTA, CLEAR, Identity, printing), alternately, REPEATS times; the medians are
compared and the COMBINED HOTA / MOTA / IDF1 must agree.

Usage: bench_eval_trackeval.py ROTRACK_BINARY WORK_DIR [REPEATS=7] [THREADS] (scripts/bench-eval.sh runs it)
TrackEval must be importable by this interpreter (`pip install trackeval==1.3.0 numpy`).
"""

import json
import math
import os
import statistics
import subprocess
import sys
import time

FRAMES, OBJECTS = 1000, 40
SEQ = "MOT17-90-SYN"


def generate(root):
    gt_dir = os.path.join(root, "gt", "mot_challenge", "MOT17-train", SEQ)
    os.makedirs(os.path.join(gt_dir, "gt"), exist_ok=True)
    trk_dir = os.path.join(root, "trackers", "mot_challenge", "MOT17-train", "rotrack", "data")
    os.makedirs(trk_dir, exist_ok=True)
    with open(os.path.join(gt_dir, "seqinfo.ini"), "w") as f:
        f.write(f"[Sequence]\nname={SEQ}\nimDir=img1\nframeRate=30\nseqLength={FRAMES}\n"
                "imWidth=1920\nimHeight=1080\nimExt=.jpg\n")
    seed = 42

    def unit():
        nonlocal seed
        seed = (seed * 6364136223846793005 + 1442695040888963407) % 2**64
        return (seed >> 11) / 2**53

    gt, res = [], []
    for f in range(1, FRAMES + 1):
        for slot in range(OBJECTS):
            epoch = (f + slot * 37) // 250
            oid = slot * 100 + epoch + 1
            t = float(f)
            x = (slot * 47.0 + t * (0.5 + 0.05 * slot)) % 1800.0
            y = 100.0 + (slot % 8) * 110.0 + 20.0 * math.sin(t / 40.0 + slot)
            w, h = 40.0 + (slot % 5) * 6.0, 100.0 + (slot % 7) * 10.0
            gt.append(f"{f},{oid},{x:.2f},{y:.2f},{w:.2f},{h:.2f},1,1,1.0\n")
            if slot < 36:
                tid = oid * 10 + f // 150 if slot % 4 == 0 else oid * 10
                j = [6.0 * (unit() - 0.5) for _ in range(4)]
                res.append(f"{f},{tid},{x + j[0]:.4f},{y + j[1]:.4f},{w + j[2]:.4f},{h + j[3]:.4f},1,-1,-1,-1\n")
        for k in range(4):
            res.append(f"{f},{900000 + k},{1900.0 * unit():.4f},{1000.0 * unit():.4f},40.0,100.0,1,-1,-1,-1\n")
    with open(os.path.join(gt_dir, "gt", "gt.txt"), "w") as fh:
        fh.writelines(gt)
    with open(os.path.join(trk_dir, f"{SEQ}.txt"), "w") as fh:
        fh.writelines(res)
    seqmaps = os.path.join(root, "gt", "mot_challenge", "seqmaps")
    os.makedirs(seqmaps, exist_ok=True)
    with open(os.path.join(seqmaps, "MOT17-train.txt"), "w") as fh:
        fh.write(f"name\n{SEQ}\n")
    return gt_dir, trk_dir


TRACKEVAL = r'''
import sys, numpy as np
import trackeval
root = sys.argv[1]
ev = trackeval.Evaluator({**trackeval.Evaluator.get_default_eval_config(),
    "USE_PARALLEL": False, "PRINT_RESULTS": False, "PRINT_CONFIG": False, "TIME_PROGRESS": False,
    "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False, "PLOT_CURVES": False, "DISPLAY_LESS_PROGRESS": True})
ds = trackeval.datasets.MotChallenge2DBox({**trackeval.datasets.MotChallenge2DBox.get_default_dataset_config(),
    "GT_FOLDER": root + "/gt/mot_challenge", "TRACKERS_FOLDER": root + "/trackers/mot_challenge",
    "BENCHMARK": "MOT17", "SPLIT_TO_EVAL": "train", "TRACKERS_TO_EVAL": ["rotrack"], "PRINT_CONFIG": False})
metrics = [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR(), trackeval.metrics.Identity()]
res, _ = ev.evaluate([ds], metrics)
r = res["MotChallenge2DBox"]["rotrack"]["COMBINED_SEQ"]["pedestrian"]
print("HOTA", 100 * float(np.mean(r["HOTA"]["HOTA"])), "MOTA", 100 * float(r["CLEAR"]["MOTA"]), "IDF1", 100 * float(r["Identity"]["IDF1"]))
'''


def timed(cmd, env=None):
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t
    if out.returncode != 0:
        sys.exit(f"{cmd[0]} failed: {out.stdout}\n{out.stderr}")
    return dt, out.stdout


def main():
    binary, work = sys.argv[1], sys.argv[2]
    repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 7
    threads = sys.argv[4] if len(sys.argv) > 4 else None
    gt_dir, trk_dir = generate(work)
    script = os.path.join(work, "trackeval_run.py")
    with open(script, "w") as f:
        f.write(TRACKEVAL)
    env = dict(os.environ)
    if threads:
        env["RAYON_NUM_THREADS"] = threads
    ours = [binary, "eval", "--gt", os.path.dirname(gt_dir), "--results", trk_dir,
            "--benchmark", "mot17", "--format", "json"]
    theirs = [sys.executable, script, work]
    t_ours, t_theirs = [], []
    for _ in range(repeats):
        dt, out_ours = timed(ours, env)
        t_ours.append(dt)
        dt, out_theirs = timed(theirs)
        t_theirs.append(dt)
    c = json.loads(out_ours)["combined"]["scores"]
    te = [l for l in out_theirs.splitlines() if l.startswith("HOTA ")][-1].split()
    te = {te[i]: float(te[i + 1]) for i in range(0, len(te), 2)}
    for k in ("HOTA", "MOTA", "IDF1"):
        if abs(c[k] - te[k]) > 1e-6:
            sys.exit(f"{k} differs: rotrack {c[k]} TrackEval {te[k]}")
    mo, mt = statistics.median(t_ours), statistics.median(t_theirs)
    print(f"scores agree: HOTA {c['HOTA']:.3f} MOTA {c['MOTA']:.3f} IDF1 {c['IDF1']:.3f}")
    print(f"rotrack eval: median {mo * 1000:.1f} ms (min {min(t_ours) * 1000:.1f}) over {repeats} runs"
          f"{' with RAYON_NUM_THREADS=' + threads if threads else ''}")
    print(f"TrackEval:    median {mt * 1000:.1f} ms (min {min(t_theirs) * 1000:.1f})")
    print(f"ratio (medians): {mt / mo:.1f}x; (minima): {min(t_theirs) / min(t_ours):.1f}x")


if __name__ == "__main__":
    main()
