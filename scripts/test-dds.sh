#!/usr/bin/env bash
# The ROS 2 node's DDS interop tests: an independent DDS implementation (Eclipse Cyclone DDS from
# PyPI, `cyclonedds` with its bundled C library) publishes a simulated RGB-D + IMU sequence with
# ROS 2's wire conventions to `rotrack ros2` and checks its outputs against `rotrack run` on the
# same sequence (crates/rotrack-ros2/tests/dds). The self-check of the message types against
# `rotrack sim`'s MCAP needs no node; the node tests SKIP while the CLI has no `ros2` command.
#
# - ROTRACK_REQUIRE_PYTHON=1 (set by .ci/run): a missing Python, pip package or failed install is
#   an error. Otherwise it prints `SKIP: <reason>` and exits 0.
# - ROTRACK_CLI: the `rotrack` binary under test (default: target/debug/rotrack, built here).
# - PYTHON: the interpreter (default python3; CPython >= 3.9).
# - ROTRACK_DDS_VENV: the virtual environment (default target/dds-venv, recreated each run).
# - CYCLONEDDS_URI: default loopback only (with every interface Cyclone gets each sample twice),
#   with a larger socket receive buffer.
# Extra arguments go to pytest (e.g. `-k recording`, `-x`).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

SKIP_WHAT="DDS interop tests"
VENV=${ROTRACK_DDS_VENV:-$root/target/dds-venv}
# shellcheck source=scripts/python-venv.sh
. scripts/python-venv.sh
venv=$VENV
"$vpy" -m pip install --quiet --disable-pip-version-check "cyclonedds==11.0.1" mcap pytest \
  || skip "could not install cyclonedds 11.0.1, mcap and pytest from PyPI"
"$vpy" -c 'import cyclonedds.domain, mcap.reader' \
  || skip "cyclonedds does not load (its bundled C library?)"

if [ -z "${ROTRACK_CLI:-}" ]; then
  cargo build --quiet -p rotrack-cli
  ROTRACK_CLI="$root/target/debug/rotrack"
fi
case "$ROTRACK_CLI" in
  /*) ;;
  */*) ROTRACK_CLI="$root/$ROTRACK_CLI" ;; # relative to the checkout: pytest runs in the tests' folder
esac
# Images are ~1 MB samples of ~800 UDP fragments: Cyclone asks for an 8 MB socket receive buffer
# (what ROS 2's DDS tuning advice gives for large messages; the kernel caps it at
# net.core.rmem_max and `min="default"` keeps a smaller cap from being an error), so that a burst
# is not dropped by the kernel while the reader is busy.
export CYCLONEDDS_URI="${CYCLONEDDS_URI:-<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces><AllowMulticast>true</AllowMulticast></General><Internal><SocketReceiveBufferSize min=\"default\" max=\"8MB\"/></Internal></Domain></CycloneDDS>}"

cd crates/rotrack-ros2/tests/dds
ROTRACK_CLI="$ROTRACK_CLI" timeout 600 "$vpy" -m pytest -q -rs -p no:cacheprovider "$@" .
