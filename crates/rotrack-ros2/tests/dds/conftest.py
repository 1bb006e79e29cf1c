"""pytest setup for the DDS interop tests (scripts/test-dds.sh runs them).

Cyclone DDS reads CYCLONEDDS_URI when the first participant is created: it is set to loopback
here, before any test imports cyclonedds' domain, unless the caller set it.
"""

import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import dds_harness as h  # noqa: E402

os.environ.setdefault("CYCLONEDDS_URI", h.LOOPBACK_URI)

# The node tests' sequence: scenario `occlusion`, seed 1, this many frames.
NODE_FRAMES = 60


def _need_cli():
    if not h.cli_path():
        pytest.skip("ROTRACK_CLI is not set (scripts/test-dds.sh sets it)")


@pytest.fixture(scope="session")
def occ40(tmp_path_factory):
    """`rotrack sim --scenario occlusion --seed 1 --frames 40 --format mcap`: (dir, mcap path)."""
    _need_cli()
    d = tmp_path_factory.mktemp("occ40")
    h.run_cli(["sim", "--scenario", "occlusion", "--seed", "1", "--frames", "40",
               "--out", d / "occ", "--format", "mcap", "--quiet"])
    return d, d / "occ.mcap"


@pytest.fixture(scope="session")
def occ60(tmp_path_factory):
    """The node tests' sequence and its offline reference (`rotrack run` on the MCAP):
    a dict with dir, mcap, det (frame -> rows), run (TrackRow list), points ((frame, id) -> xyz),
    config (the external-detector copy of configs/rotrack.toml) and rec (the Recording)."""
    _need_cli()
    d = tmp_path_factory.mktemp("occ60")
    h.run_cli(["sim", "--scenario", "occlusion", "--seed", "1", "--frames", str(NODE_FRAMES),
               "--out", d / "occ", "--format", "mcap", "--quiet"])
    h.run_cli(["run", "--config", h.REPO_ROOT / "configs" / "rotrack.toml",
               "--sequence", d / "occ.mcap", "--out", d / "run.txt"])
    config = h.external_detector_config(h.REPO_ROOT / "configs" / "rotrack.toml",
                                        d / "rotrack-external.toml")
    rec = h.Recording(d / "occ.mcap")
    return {
        "dir": d,
        "mcap": d / "occ.mcap",
        "det_txt": d / "occ" / "det" / "det.txt",
        "det": h.read_det_txt(d / "occ" / "det" / "det.txt"),
        "run": h.read_run_txt(d / "run.txt"),
        "points": h.read_points_csv(d / "run.points.csv"),
        "config": config,
        "rec": rec,
        "frames": NODE_FRAMES,
    }
