"""Reading MOTChallenge files and formatting tracker rows, as the CLI does."""

import configparser
import pathlib

import numpy as np


def seq_length(seq: pathlib.Path) -> int:
    ini = configparser.ConfigParser()
    ini.read(seq / "seqinfo.ini")
    return int(ini["Sequence"]["seqLength"])


def frames_of_det(seq: pathlib.Path):
    """Per frame (1..seqLength), the detections of det/det.txt as an (N, 6) float64 array
    x1, y1, x2, y2, score, class (class 0), in file order."""
    rows = np.loadtxt(seq / "det" / "det.txt", delimiter=",", ndmin=2)
    n = seq_length(seq)
    out = []
    for f in range(1, n + 1):
        r = rows[rows[:, 0] == f]
        d = np.zeros((len(r), 6), dtype=np.float64)
        d[:, 0] = r[:, 2]
        d[:, 1] = r[:, 3]
        d[:, 2] = r[:, 2] + r[:, 4]
        d[:, 3] = r[:, 3] + r[:, 5]
        d[:, 4] = r[:, 6]
        out.append(d)
    return out


def mot_rows(frame: int, tracks: np.ndarray):
    """`rotrack run`'s results rows (frame,id,left,top,width,height,score,-1,-1,-1, 4 decimals)
    of one frame's `update` output."""
    lines = []
    for x1, y1, x2, y2, tid, score, _cls, _det in tracks:
        lines.append(
            f"{frame},{int(tid)},{x1:.4f},{y1:.4f},{x2 - x1:.4f},{y2 - y1:.4f},{score:.4f},-1,-1,-1"
        )
    return lines
