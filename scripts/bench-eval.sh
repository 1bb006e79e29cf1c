#!/usr/bin/env bash
# `rotrack eval` against TrackEval 1.3.0 on a MOT17-sized case, side by side in one run
# (BENCHMARKS.md, "Evaluation"): builds the release CLI, installs TrackEval into
# target/trackeval-venv (PyPI), then runs scripts/bench_eval_trackeval.py with both cores and with
# one thread (RAYON_NUM_THREADS=1).
#
# Usage: scripts/bench-eval.sh [REPEATS=9]
set -euo pipefail
cd "$(dirname "$0")/.."
repeats=${1:-9}
cargo build --quiet --release -p rotrack-cli
venv=target/trackeval-venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "trackeval==1.3.0" numpy scipy
fi
work=target/bench-eval
mkdir -p "$work"
grep -m1 "model name" /proc/cpuinfo || true
echo "cores: $(nproc)"
"$venv/bin/python" scripts/bench_eval_trackeval.py target/release/rotrack "$work" "$repeats"
"$venv/bin/python" scripts/bench_eval_trackeval.py target/release/rotrack "$work" "$repeats" 1
