# Sourced by the scripts that test through Python (test-python.sh, test-dds.sh): `skip` and a fresh
# virtual environment. Set SKIP_WHAT (what is skipped, for the message) and VENV (its folder) first;
# afterwards `$vpy` is the environment's interpreter.
#
# - ROTRACK_REQUIRE_PYTHON=1 (set by .ci/run): a missing Python, pip package or failed install is
#   an error. Otherwise `skip` prints `SKIP: <what>: <reason>` and exits 0.
# - PYTHON: the interpreter (default python3; CPython >= 3.9).

skip() {
  if [ "${ROTRACK_REQUIRE_PYTHON:-0}" = 1 ]; then
    echo "error: $1 (ROTRACK_REQUIRE_PYTHON=1)" >&2
    exit 1
  fi
  echo "SKIP: $SKIP_WHAT: $1"
  exit 0
}

python=${PYTHON:-python3}
command -v "$python" >/dev/null || skip "no $python"
"$python" -c 'import sys; assert sys.version_info >= (3, 9)' 2>/dev/null \
  || skip "$python is older than 3.9"
rm -rf "$VENV"
"$python" -m venv "$VENV" || skip "could not create a virtual environment (python3-venv missing?)"
vpy="$VENV/bin/python"
