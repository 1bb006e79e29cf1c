"""`rotrack.tune.ray` and `rotrack.ablate.ray` on a local Ray cluster of 2 worker processes
(loopback only), against the local `rotrack tune` and `rotrack ablate` of the CLI: the same seeded
trials (trials.csv byte for byte, the same best.toml) and the same report numbers (metrics.csv).

Skipped (`SKIP: ...`) when Ray is not installed, unless ROTRACK_REQUIRE_RAY=1 (set by .ci/run
through scripts/test-python.sh), where a missing Ray fails.
"""

import os
import pathlib
import subprocess
import time

import pytest

import rotrack


def _ray():
    try:
        import ray
    except ImportError as e:
        reason = f"Ray is not installed ({e}); pip install 'ray>=2.9'"
        if os.environ.get("ROTRACK_REQUIRE_RAY") == "1":
            pytest.fail(f"{reason} (ROTRACK_REQUIRE_RAY=1: a missing Ray is a failure)")
        pytest.skip(f"SKIP: {reason}")
    return ray


@pytest.fixture(scope="module")
def cluster():
    ray = _ray()
    started = time.monotonic()
    # Two worker processes, on loopback, no dashboard; a small object store (trial specs and
    # results are short strings).
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        object_store_memory=80 * 1024 * 1024,
        _node_ip_address="127.0.0.1",
    )
    try:
        yield ray
    finally:
        ray.shutdown()
        # Each wait on the cluster is bounded (timeout_s, timeout=); so is the whole module.
        assert time.monotonic() - started < 600


@pytest.fixture(scope="module")
def sequences(tmp_path_factory):
    root = tmp_path_factory.mktemp("ray-seqs")
    for seed in (1, 2):
        rotrack.simulate("shaky", seed=seed, out=str(root / f"shaky-{seed}"), frames=40)
    return root


def _run(cli, *args):
    r = subprocess.run([cli, *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, f"rotrack {args}: {r.stdout}\n{r.stderr}"
    return r.stdout


def test_tune_on_ray_gives_the_local_trials(cluster, sequences, cli, repo, tmp_path):
    base = repo / "configs" / "botsort.toml"
    space = repo / "configs" / "tune" / "botsort-space.toml"
    seqs = sorted(sequences.iterdir())
    _run(cli, "tune", "--config", base, "--space", space, "--trials", 8, "--seed", 7,
         "--halving", 2, "--out", tmp_path / "local", "--sequences", *seqs)
    summary = rotrack.tune.ray(base, space, seqs, tmp_path / "ray", trials=8, seed=7, halving=2,
                               timeout_s=300)
    local_csv = (tmp_path / "local" / "trials.csv").read_text()
    assert (tmp_path / "ray" / "trials.csv").read_text() == local_csv
    assert (tmp_path / "ray" / "best.toml").read_text() == (tmp_path / "local" / "best.toml").read_text()
    assert summary["complete"] + summary["pruned"] == 8 and summary["failed"] == 0
    assert len(local_csv.splitlines()) == 9

    # A sequence the workers cannot see: every trial is recorded as failed, naming it.
    missing = tmp_path / "nowhere" / "shaky-9"
    study = rotrack._rotrack.TuneStudy(base, space, [str(s) for s in seqs], str(tmp_path / "gone"),
                                       trials=2, seed=1)
    specs = study.next_batch()
    specs = [s.replace(str(seqs[1]), str(missing)) for s in specs]
    task = cluster.remote(num_cpus=1)(rotrack.tune._run_trial)
    for r in cluster.get([task.remote(s) for s in specs], timeout=300):
        study.tell(r)
    out = study.finish()
    assert out["failed"] == 2, out
    csv = (tmp_path / "gone" / "trials.csv").read_text()
    assert str(missing) in csv and "does not exist on" in csv, csv


def test_ablate_on_ray_gives_the_local_report(cluster, sequences, cli, repo, tmp_path):
    configs = [repo / "configs" / "botsort.toml", repo / "configs" / "bytetrack.toml"]
    _run(cli, "ablate", "--configs", *configs, "--sequences", sequences, "--out", tmp_path / "local")
    report = rotrack.ablate.ray(configs, [sequences], tmp_path / "ray", timeout_s=300)
    assert pathlib.Path(report).name == "report.md"
    local = (tmp_path / "local" / "metrics.csv").read_text()
    assert (tmp_path / "ray" / "metrics.csv").read_text() == local
    assert local.count("\n") == 1 + 2 * 3, local  # 2 configs x (2 sequences + COMBINED)
