#!/usr/bin/env bash
# The Python package's tests: builds the `rotrack` wheel (maturin, dev profile, the workspace's
# target dir) into a fresh virtual environment and runs its pytest suite (crates/rotrack-py/tests)
# against the `rotrack` CLI of the same checkout.
#
# - ROTRACK_REQUIRE_PYTHON=1 (set by .ci/run): a missing Python, pip package or failed install is
#   an error. Otherwise it prints `SKIP: <reason>` and exits 0.
# - ROTRACK_CLI: the `rotrack` binary the golden tests compare with (default: built here).
# - PYTHON: the interpreter (default python3; CPython >= 3.9).
# - ROTRACK_PY_VENV: the virtual environment (default target/python-venv, recreated each run).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

SKIP_WHAT="Python package tests"
VENV=${ROTRACK_PY_VENV:-$root/target/python-venv}
# shellcheck source=scripts/python-venv.sh
. scripts/python-venv.sh
venv=$VENV
"$vpy" -m pip install --quiet --disable-pip-version-check "maturin>=1.7,<2" numpy pytest \
  || skip "could not install maturin, numpy and pytest from PyPI"
# Ray, for the distributed tuning and ablation tests (test_ray.py): required where Python is
# (ROTRACK_REQUIRE_PYTHON=1 makes a failed install an error); elsewhere those tests print SKIP.
if "$vpy" -m pip install --quiet --disable-pip-version-check "ray>=2.9"; then
  :
elif [ "${ROTRACK_REQUIRE_PYTHON:-0}" = 1 ]; then
  echo "error: could not install ray from PyPI (ROTRACK_REQUIRE_PYTHON=1)" >&2
  exit 1
else
  echo "SKIP: Ray tests: could not install ray from PyPI"
fi
export ROTRACK_REQUIRE_RAY=${ROTRACK_REQUIRE_PYTHON:-0}

# The CLI the golden tests compare with: $ROTRACK_CLI (scripts/test.sh passes the binary that
# `cargo test --workspace` built), else built here.
if [ -z "${ROTRACK_CLI:-}" ]; then
  cargo build --quiet -p rotrack-cli
  ROTRACK_CLI="$root/target/debug/rotrack"
fi
# The wheel, with the dev profile in the same target dir as the tests: reuses their builds.
rm -rf target/wheels
"$venv/bin/maturin" build --quiet --profile dev -m crates/rotrack-py/Cargo.toml \
  --interpreter "$vpy" --out target/wheels
"$vpy" -m pip install --quiet --disable-pip-version-check --no-deps target/wheels/rotrack-*.whl
# Import from the installed wheel, not from the source tree.
cd crates/rotrack-py/tests
ROTRACK_CLI="$ROTRACK_CLI" "$vpy" -m pytest -q -rs -p no:cacheprovider .
