"""The Python tracker gives exactly the rows of `rotrack run`; `evaluate` gives exactly the data
of `rotrack eval`; `simulate` writes what `rotrack sim` writes; `components` lists what
`rotrack list` prints."""

import json
import subprocess

import numpy as np
import pytest

import rotrack
from helpers import frames_of_det, mot_rows

SEQUENCES = ["TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1", "KITTI-17"]
CONFIGS = ["botsort", "bytetrack"]


def run_cli(cli, repo, config, seq, out):
    subprocess.run(
        [cli, "run", "--config", str(repo / "configs" / f"{config}.toml"),
         "--sequence", str(seq), "--out", str(out), "--frame-rate", "30"],
        check=True, capture_output=True, text=True,
    )
    return out.read_text().splitlines()


def run_python(repo, config, seq):
    tracker = rotrack.Tracker(repo / "configs" / f"{config}.toml", frame_rate=30)
    lines = []
    for f, dets in enumerate(frames_of_det(seq), start=1):
        tracks = tracker.update(dets)
        assert tracks.dtype == np.float64 and tracks.shape[1:] == (8,)
        # det_index names the detection each track was matched to on this frame: its score and
        # class are the row's.
        for row in tracks:
            i = int(row[7])
            assert 0 <= i < len(dets), f"frame {f}: det index {i} of {len(dets)}"
            assert row[5] == dets[i, 4] and row[6] == dets[i, 5]
        lines += mot_rows(f, tracks)
    assert tracker.frame_count == len(frames_of_det(seq))
    return lines


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("name", SEQUENCES)
def test_tracker_rows_equal_rotrack_run(cli, repo, mot15, tmp_path, config, name):
    seq = mot15 / name
    expected = run_cli(cli, repo, config, seq, tmp_path / f"{name}.txt")
    got = run_python(repo, config, seq)
    assert len(expected) > 50
    assert got == expected


def test_builtin_config_is_the_file(repo, mot15):
    seq = mot15 / "TUD-Campus"
    by_name = rotrack.Tracker("bytetrack")
    by_text = rotrack.Tracker((repo / "configs" / "bytetrack.toml").read_text())
    for dets in frames_of_det(seq):
        a, b = by_name.update(dets), by_text.update(dets)
        np.testing.assert_array_equal(a, b)


def test_float32_dets_and_five_columns(mot15):
    seq = mot15 / "TUD-Campus"
    a, b = rotrack.Tracker("botsort"), rotrack.Tracker("botsort")
    for dets in frames_of_det(seq):
        # float32 boxes are other numbers; only check that they are accepted and tracked.
        ta = a.update(dets[:, :5])
        tb = b.update(dets.astype(np.float32))
        assert ta.shape[1] == tb.shape[1] == 8
    assert a.frame_count == b.frame_count == 71


def test_evaluate_equals_rotrack_eval(cli, repo, mot15, tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    for name in ["TUD-Campus", "TUD-Stadtmitte"]:
        run_cli(cli, repo, "botsort", mot15 / name, results / f"{name}.txt")
    out = subprocess.run(
        [cli, "eval", "--gt", str(mot15), "--results", str(results), "--format", "json"],
        check=True, capture_output=True, text=True,
    )
    expected = json.loads(out.stdout)
    got = rotrack.evaluate(mot15, results)
    assert got == expected
    # And the values are TrackEval's on the reference outputs (testdata/README.md), to 1e-3.
    assert got["combined"]["scores"]["HOTA"] == pytest.approx(54.287, abs=1e-3)
    assert got["combined"]["scores"]["IDSW"] == 25
    assert len(got["sequences"]) == 2


def test_evaluate_errors(mot15, tmp_path):
    with pytest.raises(rotrack.RotrackError, match="no sequence"):
        rotrack.evaluate(mot15, tmp_path)
    with pytest.raises(ValueError, match="benchmark"):
        rotrack.evaluate(mot15, tmp_path, benchmark="mot99")
    with pytest.raises(rotrack.RotrackError):
        rotrack.evaluate(tmp_path / "missing", tmp_path)


def test_simulate_writes_what_rotrack_sim_writes(cli, tmp_path):
    s = rotrack.simulate("walk", seed=3, out=tmp_path / "py", frames=12)
    assert s["frames"] == 12 and s["detections"] > 0 and s["imu_samples"] > 0
    subprocess.run(
        [cli, "sim", "--scenario", "walk", "--seed", "3", "--frames", "12", "--quiet",
         "--out", str(tmp_path / "cli")],
        check=True, capture_output=True,
    )
    for rel in ["det/det.txt", "gt/gt.txt", "imu.csv", "seqinfo.ini"]:
        assert (tmp_path / "py" / rel).read_bytes() == (tmp_path / "cli" / rel).read_bytes(), rel
    with pytest.raises(rotrack.RotrackError, match="built-in scenario"):
        rotrack.simulate("no-such-scenario", out=tmp_path / "x")


def test_components_are_rotrack_list(cli):
    text = subprocess.run([cli, "list"], check=True, capture_output=True, text=True).stdout
    listed = []
    role = None
    tracker = []
    common = False
    for line in text.splitlines():
        if line.startswith("["):
            role = line.strip("[]")
            common = False
        elif role == "tracker":
            # The built-in [tracker] table: not a registered component.
            tracker.append(line.strip())
        elif line.startswith("  ("):
            # Keys every kind of the role takes (the pipeline's, not a component's).
            common = True
        elif common and line.startswith("      "):
            continue
        elif line.startswith("  ") and not line.startswith("      "):
            common = False
            kind, _, summary = line.strip().partition(" ")
            listed.append((role, kind, summary.strip(), [], {}))
        elif line.startswith("      "):
            # `key = default` or `key (optional)`, then `    # range` for a ranged key.
            entry, _, stated = line.strip().partition("    # ")
            if entry.endswith(" (optional)"):
                key = entry[: -len(" (optional)")]
            else:
                key = entry.split(" = ")[0]
                listed[-1][3].append(key)
            if stated:
                listed[-1][4][key] = stated
    got = [
        (c["role"], c["kind"], c["summary"], list(c["defaults"]), c["ranges"])
        for c in rotrack.components()
    ]
    # The default wheel is built without the ONNX engines (feature `engines`): the CLI's backends
    # are then the only difference, and every other component is listed alike.
    if not any(c["role"] == "backend" for c in rotrack.components()):
        backends = [c for c in listed if c[0] == "backend"]
        assert {c[1] for c in backends} == {"native", "ort", "tract"}, backends
        listed = [c for c in listed if c[0] != "backend"]
    assert got == listed
    assert "new_track_thresh = 0.7    # a finite number in [0, 1]" in tracker, tracker
    sof = next(c for c in rotrack.components() if c["kind"] == "sof")
    assert sof["ranges"]["win_size"] == "an odd integer in [3, 101]"
    assert ("detector", "external") in {(c[0], c[1]) for c in got}
