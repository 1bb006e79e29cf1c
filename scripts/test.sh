#!/usr/bin/env bash
# The project's test command (README and CI): sets up what the tests need, then runs every test.
#
# - ROTRACK_SHARED: the shared test data (default: ../shared beside the checkout). Tests that need it
#   print `SKIP: ...` when it is absent.
# - ROTRACK_REQUIRE_SHARED=1: missing shared data (the folder or a file a test needs) fails the
#   test instead (CI).
# - ROTRACK_MODEL_CACHE: where models are looked up first (default: $ROTRACK_SHARED/models when present).
# - ROTRACK_REQUIRE_PYTHON=1: the Python package tests must run (CI); otherwise a missing Python
#   or PyPI prints `SKIP: ...` (scripts/test-python.sh).
# - ROTRACK_PYAV_PYTHON: a Python with PyAV for the video tests (scripts/video-venv.sh when not
#   set; under ROTRACK_REQUIRE_PYTHON=1 a failed install fails the run).
# - ORT_DYLIB_PATH: the ONNX Runtime library; installed from the PyPI wheel by scripts/install-ort.sh
#   when not set (tests that need it print `SKIP: ...` when it cannot be installed; under
#   ROTRACK_REQUIRE_SHARED=1, as in CI, a failed install fails the run).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

export ROTRACK_SHARED="${ROTRACK_SHARED:-$(cd "$root/.." && pwd)/shared}"
if [ -z "${ROTRACK_MODEL_CACHE:-}" ] && [ -d "$ROTRACK_SHARED/models" ]; then
  export ROTRACK_MODEL_CACHE="$ROTRACK_SHARED/models"
fi
if [ -z "${ORT_DYLIB_PATH:-}" ] && [ -x scripts/install-ort.sh ]; then
  if lib=$(scripts/install-ort.sh | tail -n 1) && [ -f "$lib" ]; then
    export ORT_DYLIB_PATH="$lib"
  elif [ "${ROTRACK_REQUIRE_SHARED:-0}" = 1 ]; then
    # CI: the tests that run ONNX Runtime must run there, not pass as skips.
    echo "error: could not install ONNX Runtime (ROTRACK_REQUIRE_SHARED=1)" >&2
    exit 1
  else
    echo "warning: could not install ONNX Runtime; ort tests will SKIP" >&2
  fi
fi
# The independent H.264 codec (PyAV) of the video tests; they SKIP without it (fail in CI).
if [ -z "${ROTRACK_PYAV_PYTHON:-}" ]; then
  vpy=$(scripts/video-venv.sh | tail -n 1)
  if [ -x "$vpy" ]; then
    export ROTRACK_PYAV_PYTHON="$vpy"
  else
    echo "$vpy"
  fi
fi
echo "ROTRACK_SHARED=$ROTRACK_SHARED"
echo "ROTRACK_MODEL_CACHE=${ROTRACK_MODEL_CACHE:-<unset>}"
echo "ORT_DYLIB_PATH=${ORT_DYLIB_PATH:-<unset>}"
echo "ROTRACK_PYAV_PYTHON=${ROTRACK_PYAV_PYTHON:-<unset>}"

cargo fmt --all -- --check
# The whole log is kept; when a test fails, the output of the failed tests is printed again at
# the end, where a reader of the log's tail (a CI summary) sees it.
mkdir -p target
log="$root/target/test-log.txt"
set +e
cargo test --workspace --no-fail-fast "$@" 2>&1 | tee "$log"
rc=${PIPESTATUS[0]}
set -e
if [ "$rc" -ne 0 ]; then
  echo "=== cargo test failed (exit $rc); the failed tests' output, from $log: ==="
  awk '/^failures:$/ {p = 1} p {print} /^test result:/ {p = 0}' "$log" | tail -n 300
  grep -E '^error(\[|:)' "$log" | tail -n 40 || true
  exit "$rc"
fi
# The Python package (crates/rotrack-py): its wheel and pytest suite, against the CLI just built.
ROTRACK_CLI="$root/target/debug/rotrack" scripts/test-python.sh
ROTRACK_CLI="$root/target/debug/rotrack" scripts/test-dds.sh
