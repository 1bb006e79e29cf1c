"""Tuning a tracker config: :func:`local` (``rotrack tune`` on this machine) and :func:`ray` (the
same study, its trials run as Ray tasks across a cluster).

Both take the base config, the search space file (each tuned key in its table with ``uniform``,
``log-uniform``, ``int`` or ``choice``; see ``rotrack tune --help``), the sequence folders (with
``gt/gt.txt``) and the output folder, and write ``trials.csv``, ``best.toml``, ``report.md`` and
the plots there. With the same arguments they propose the same trials and write the same
``trials.csv``: trials are proposed a batch at a time from the results of the earlier batches, so
neither the number of workers nor the order in which trials finish changes them.
"""

from __future__ import annotations

import os
from typing import Any, Optional, Sequence

from . import _rotrack


def _paths(xs: Sequence[Any]) -> list:
    return [os.fspath(x) for x in xs]


def local(config, space, sequences, out, trials: int = 20, objective: str = "HOTA",
          sampler: str = "tpe", seed: int = 0, batch: int = 4, startup: Optional[int] = None,
          halving: Optional[int] = None, resume: bool = False, jobs: int = 0,
          base_trial: bool = True) -> dict:
    """``rotrack tune`` on this machine (``jobs`` trials at once; 0: one per core); returns the
    summary (counts, the best trial, the base config's objective)."""
    return _rotrack.tune(os.fspath(config), os.fspath(space), _paths(sequences), os.fspath(out),
                         trials=trials, objective=objective, sampler=sampler, seed=seed,
                         batch=batch, startup=startup, halving=halving, resume=resume, jobs=jobs,
                         base_trial=base_trial)


def _run_trial(spec: str) -> str:
    # A Ray task: imports the extension on the worker, runs one trial, returns its JSON result.
    from rotrack import _rotrack as ext
    return ext.tune_trial(spec)


def _import_ray():
    try:
        import ray  # noqa: PLC0415
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "rotrack.tune.ray needs Ray: pip install 'ray>=2.9' (or the package's `ray` extra)"
        ) from e
    return ray


def ray(config, space, sequences, out, trials: int = 20, objective: str = "HOTA",
        sampler: str = "tpe", seed: int = 0, batch: int = 4, startup: Optional[int] = None,
        halving: Optional[int] = None, resume: bool = False, address: Optional[str] = None,
        cpus_per_trial: float = 1.0, base_trial: bool = True,
        timeout_s: Optional[float] = None) -> dict:
    """The study of :func:`local`, each trial a Ray task (``cpus_per_trial`` CPUs each).

    Connects to the cluster at ``address`` (``"auto"`` for a running one), or starts a local one
    when none is given and Ray is not initialised yet (and shuts it down at the end). The driver
    (this process) proposes each batch and writes the outputs; the workers run the trials. Each
    trial's spec carries its whole config, so a worker needs this package installed and the
    sequence folders at the same paths (a shared file system), nothing else. A trial whose
    sequence a worker cannot see is recorded as failed with an error naming the folder and the
    worker; the study goes on. ``timeout_s`` bounds the wait for each batch (Ray's
    ``GetTimeoutError`` when it passes; the records of earlier batches stay for ``resume``).
    """
    ray_mod = _import_ray()
    started = False
    if not ray_mod.is_initialized():
        ray_mod.init(address=address, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        study = _rotrack.TuneStudy(os.fspath(config), os.fspath(space), _paths(sequences),
                                   os.fspath(out), trials=trials, objective=objective,
                                   sampler=sampler, seed=seed, batch=batch, startup=startup,
                                   halving=halving, resume=resume, base_trial=base_trial)
        task = ray_mod.remote(num_cpus=cpus_per_trial)(_run_trial)
        while True:
            specs = study.next_batch()
            if not specs:
                break
            for result in ray_mod.get([task.remote(s) for s in specs], timeout=timeout_s):
                study.tell(result)
        summary = study.finish()
        summary["resumed"] = study.resumed
        return summary
    finally:
        if started:
            ray_mod.shutdown()
