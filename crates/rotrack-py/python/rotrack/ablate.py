"""``rotrack ablate`` on a Ray cluster: :func:`ray` runs every (config, sequence) job as a Ray
task and writes the same report as a local ``rotrack ablate`` from their results."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional, Sequence

from . import _rotrack
from .tune import _import_ray


def _configs(paths: Sequence) -> list:
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            items = sorted(q for q in p.iterdir() if q.suffix == ".toml" and q.is_file())
            if not items:
                raise ValueError(f"{p} holds no *.toml config")
            out.extend(items)
        else:
            out.append(p)
    return [os.fspath(p) for p in out]


def _sequences(paths: Sequence) -> list:
    def is_seq(q: Path) -> bool:
        return (q / "seqinfo.ini").is_file() or q.suffix in (".mcap", ".bag")

    out = []
    for p in map(Path, paths):
        if is_seq(p):
            out.append(p)
        elif p.is_dir():
            items = sorted(q for q in p.iterdir() if is_seq(q))
            if not items:
                raise ValueError(f"{p} holds no sequence")
            out.extend(items)
        else:
            raise ValueError(f"sequence {p} does not exist")
    return [os.fspath(p) for p in out]


def _run_job(configs: list, index: int, sequence: str, out: str, frame_rate) -> dict:
    # A Ray task: one job's results file and manifest, written under `out/results`.
    from rotrack import _rotrack as ext
    return ext.ablation_job(configs, index, sequence, out, frame_rate)


def ray(configs, sequences, out, frame_rate: Optional[float] = None,
        address: Optional[str] = None, cpus_per_job: float = 1.0,
        timeout_s: Optional[float] = None) -> str:
    """Runs every config (files, or folders of ``*.toml``) on every sequence (folders, or folders
    of them) as Ray tasks, then writes the report into ``out`` exactly as ``rotrack ablate`` would
    (``metrics.csv``, ``report.md``, the plots). ``out`` must be a folder every worker writes to
    and the driver reads (a shared file system; on one machine any folder). Returns the path of
    ``report.md``. A job that fails on a worker is reported as failed with its error.
    ``timeout_s`` bounds the wait for the jobs (Ray's ``GetTimeoutError`` when it passes)."""
    ray_mod = _import_ray()
    configs, sequences = _configs(configs), _sequences(sequences)
    out = os.fspath(out)
    os.makedirs(out, exist_ok=True)
    started = False
    if not ray_mod.is_initialized():
        ray_mod.init(address=address, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        task = ray_mod.remote(num_cpus=cpus_per_job)(_run_job)
        jobs = [(i, s) for i in range(len(configs)) for s in sequences]
        results = ray_mod.get([task.remote(configs, i, s, out, frame_rate) for i, s in jobs],
                              timeout=timeout_s)
        failures = {
            f"{i}|{s}": r.get("error") or "failed"
            for (i, s), r in zip(jobs, results)
            if r["status"] == "failed"
        }
        return _rotrack.ablation_report(configs, sequences, out, failures, frame_rate)
    finally:
        if started:
            ray_mod.shutdown()
