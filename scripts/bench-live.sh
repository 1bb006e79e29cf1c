#!/usr/bin/env bash
# The end-to-end live benchmark (BENCHMARKS.md): configs/rotrack-full.toml through the streaming
# API (examples/live-loop) on simulated `occlusion` and `shaky` sequences replayed at 30 fps.
# Per run: latency p50 / p99 / max of push_frame, frames processed per second (a late tracker
# skips to the newest frame, as a camera queue does; the skipped ones are counted), and the
# asynchronous segmentation's counts and lag from trigger to applied mask.
#
# Runs: YOLOX detections (the system a robot runs) and the simulator's own detections passed in
# with each frame (`--detections`: they keep occluded people, so segmentation triggers more
# often), each with ONNX Runtime and with the pure-Rust engines only (no ORT_DYLIB_PATH), and each
# config of CONFIGS (default: rotrack-full with the f32 MobileSAM encoder and rotrack-full-int8 with
# the int8 one, made first by `rotrack models fetch mobilesam/encoder_int8`) in the same run. The
# mask lag is given in frames and in seconds (frames / the sequence's frame rate).
#
#   [CONFIGS="rotrack-full ..."] [ENGINES="ort pure-rust"] [SEQS="occlusion shaky"] scripts/bench-live.sh [out-dir]
#   (out-dir default /tmp/rotrack-live-bench)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-/tmp/rotrack-live-bench}
mkdir -p "$out"
export ROTRACK_MODEL_CACHE="${ROTRACK_MODEL_CACHE:-$(cd .. && pwd)/shared/models}"
ort=$(scripts/install-ort.sh | tail -n 1)
configs=${CONFIGS:-rotrack-full rotrack-full-int8}
engines_list=${ENGINES:-ort pure-rust}
seqs=${SEQS:-occlusion shaky}
cargo build --release -q -p rotrack-cli -p rotrack-live-loop
case " $configs " in *int8*) target/release/rotrack models fetch mobilesam/encoder_int8 >/dev/null ;; esac
for s in $seqs; do
  [ -f "$out/sim-$s-1/seqinfo.ini" ] || target/release/rotrack sim --scenario "$s" --seed 1 --out "$out/sim-$s-1" >/dev/null
done
printf '| sequence | detections | engines | config | processed/s | dropped | p50 ms | p99 ms | max ms | trigger frames (slowest ms) | seg requested / completed / superseded / dropped | lag frames mean / max | lag s mean / max |\n'
printf '|---|---|---|---|---|---|---|---|---|---|---|---|---|\n'
for s in $seqs; do
  seq="$out/sim-$s-1"
  fps=$(sed -n 's/^frameRate *= *//p' "$seq/seqinfo.ini")
  for dets in yolox sim; do
    for engines in $engines_list; do
      for config in $configs; do
      extra=()
      [ "$dets" = sim ] && extra=(--detections "$seq/det/det.txt")
      cfgfile="configs/$config.toml"
      [ -f "$config" ] && cfgfile=$config   # a config file given by path
      json="$out/$s-$dets-$engines-$(basename "$config" .toml).json"
      if [ "$engines" = ort ]; then
        ORT_DYLIB_PATH="$ort" target/release/live-loop --config "$cfgfile" \
          --sequence "$seq" --quiet --json "$json" "${extra[@]}" 2>"$json.log"
      else
        env -u ORT_DYLIB_PATH target/release/live-loop --config "$cfgfile" \
          --sequence "$seq" --quiet --json "$json" "${extra[@]}" 2>"$json.log"
      fi
      python3 - "$json" "$s" "$dets" "$engines" "$config" "${fps:-30}" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
l, g = j["latency_ms"], j["segmentation"] or {}
fps = float(sys.argv[6])
print(f"| {sys.argv[2]} | {sys.argv[3]} | {sys.argv[4]} | {sys.argv[5]} | {j['processed_per_s']:.1f} | {j['dropped']} | "
      f"{l['p50']:.1f} | {l['p99']:.1f} | {l['max']:.1f} | {j['trigger_frames']} ({j['trigger_latency_max_ms']:.1f}) | "
      f"{g.get('requested',0)} / {g.get('completed',0)} / {g.get('superseded',0)} / {g.get('dropped',0)} | "
      f"{g.get('lag_frames_mean',0):.1f} / {g.get('lag_frames_max',0)} | "
      f"{g.get('lag_frames_mean',0) / fps:.2f} / {g.get('lag_frames_max',0) / fps:.2f} |")
PY
      done
    done
  done
done
