#!/usr/bin/env bash
# Installs the ONNX Runtime shared library for the `ort` inference backend and prints its path.
#
# The library ships inside the PyPI wheel `onnxruntime` (onnxruntime/capi/libonnxruntime.so.<version>);
# this downloads that wheel with pip (no other network access), extracts only the library into
# `.ort/` (git-ignored) and prints the absolute path, so that
#
#     export ORT_DYLIB_PATH="$(scripts/install-ort.sh)"
#
# enables the backend. Idempotent: an existing library is reused without touching the network.
# Environment: ORT_VERSION (default 1.31.1), ORT_DIR (default <repo>/.ort).
set -euo pipefail

version="${ORT_VERSION:-1.31.1}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="${ORT_DIR:-$root/.ort}"
lib="$dest/onnxruntime-$version/libonnxruntime.so.$version"

if [ ! -f "$lib" ]; then
    wheels="$dest/wheels"
    mkdir -p "$wheels" "$(dirname "$lib")"
    python3 -m pip download --quiet --no-deps --only-binary=:all: --dest "$wheels" "onnxruntime==$version" >&2
    wheel="$(ls "$wheels"/onnxruntime-"$version"-*.whl 2>/dev/null | head -n 1)"
    if [ -z "$wheel" ]; then
        echo "install-ort: pip did not produce an onnxruntime $version wheel in $wheels" >&2
        exit 1
    fi
    # Extract with Python's zipfile (unzip is not always installed); write to a temporary name so an
    # interrupted run never leaves a truncated library behind.
    python3 - "$wheel" "onnxruntime/capi/libonnxruntime.so.$version" "$lib" <<'PY'
import os, shutil, sys, zipfile
wheel, member, out = sys.argv[1:4]
with zipfile.ZipFile(wheel) as z:
    if member not in z.namelist():
        sys.exit(f"install-ort: {member} not found in {wheel}")
    with z.open(member) as src, open(out + ".part", "wb") as dst:
        shutil.copyfileobj(src, dst)
os.replace(out + ".part", out)
PY
    rm -f "$wheel"
    echo "install-ort: extracted $lib" >&2
fi

echo "install-ort: export ORT_DYLIB_PATH=$lib" >&2
echo "$lib"
