#!/usr/bin/env bash
# The independent H.264 codec of the video tests: PyAV (FFmpeg's libx264 encoder and H.264
# decoder, bundled in the `av` wheel from PyPI) in a virtual environment. Prints the environment's
# interpreter on the last line, for ROTRACK_PYAV_PYTHON (scripts/test.sh sets it).
#
# - ROTRACK_REQUIRE_PYTHON=1 (set by .ci/run): a missing Python or failed install is an error;
#   otherwise it prints `SKIP: ...` and exits 0 with no interpreter line.
# - ROTRACK_VIDEO_VENV: the environment (default target/video-venv; reused when it works).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${ROTRACK_VIDEO_VENV:-$(pwd)/target/video-venv}
if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import av, numpy; assert av.__version__ == "18.1.1"' 2>/dev/null; then
  echo "$VENV/bin/python"
  exit 0
fi
SKIP_WHAT="video tests against PyAV"
# shellcheck source=scripts/python-venv.sh
. scripts/python-venv.sh
"$vpy" -m pip install --quiet --disable-pip-version-check "av==18.1.1" numpy >&2 \
  || skip "could not install av 18.1.1 and numpy from PyPI"
"$vpy" -c 'import av; assert "libx264" in av.codecs_available' >&2 \
  || skip "PyAV has no libx264 encoder"
echo "$vpy"
