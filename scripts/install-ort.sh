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
#
# `--gpu` takes the `onnxruntime-gpu` wheel instead (about 250 MB) and extracts its library with the
# CUDA and TensorRT provider libraries beside it (`.ort/onnxruntime-gpu-<version>/`), for
# `execution_provider = "cuda" | "tensorrt"`; the providers also need CUDA and cuDNN on the
# library path at run time (without them the models run on the CPU, with a warning).
set -euo pipefail

package=onnxruntime
if [ "${1:-}" = "--gpu" ]; then
    package=onnxruntime-gpu
elif [ -n "${1:-}" ]; then
    echo "install-ort: unknown argument $1 (only --gpu)" >&2
    exit 2
fi
version="${ORT_VERSION:-1.31.1}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="${ORT_DIR:-$root/.ort}"
lib="$dest/$package-$version/libonnxruntime.so.$version"
# The CPU library keeps the folder name it always had.
if [ "$package" = onnxruntime ]; then
    lib="$dest/onnxruntime-$version/libonnxruntime.so.$version"
fi

if [ ! -f "$lib" ]; then
    wheels="$dest/wheels"
    mkdir -p "$wheels" "$(dirname "$lib")"
    python3 -m pip download --quiet --no-deps --only-binary=:all: --dest "$wheels" "$package==$version" >&2
    wheel="$(ls "$wheels"/"${package//-/_}"-"$version"-*.whl 2>/dev/null | head -n 1)"
    if [ -z "$wheel" ]; then
        echo "install-ort: pip did not produce a $package $version wheel in $wheels" >&2
        exit 1
    fi
    # Extract with Python's zipfile (unzip is not always installed); write to temporary names so an
    # interrupted run never leaves a truncated library behind (the main library last).
    python3 - "$wheel" "$version" "$lib" <<'PY'
import os, shutil, sys, zipfile
wheel, version, out = sys.argv[1:4]
main = f"onnxruntime/capi/libonnxruntime.so.{version}"
with zipfile.ZipFile(wheel) as z:
    names = z.namelist()
    if main not in names:
        sys.exit(f"install-ort: {main} not found in {wheel}")
    providers = [n for n in names if n.startswith("onnxruntime/capi/libonnxruntime_providers_")]
    for member in providers + [main]:
        target = out if member == main else os.path.join(os.path.dirname(out), os.path.basename(member))
        with z.open(member) as src, open(target + ".part", "wb") as dst:
            shutil.copyfileobj(src, dst)
        os.replace(target + ".part", target)
PY
    rm -f "$wheel"
    echo "install-ort: extracted $lib" >&2
fi

echo "install-ort: export ORT_DYLIB_PATH=$lib" >&2
echo "$lib"
