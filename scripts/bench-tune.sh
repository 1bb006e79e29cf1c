#!/usr/bin/env bash
# TPE against random search at the same budget (BENCHMARKS.md, "Tuning"): `rotrack tune` of
# configs/botsort.toml over configs/tune/botsort-space.toml on simulated `shaky` seeds 1-2
# (100 frames), 20 trials, for study seeds 1..N with each sampler; then each study's best.toml and
# the base config on held-out `shaky` seeds 3-4. Prints a Markdown table of the means.
#
# Usage: scripts/bench-tune.sh [N=8] [WORK=target/bench-tune] [SPACE=configs/tune/botsort-space.toml]
# [TRIALS=20]; ROTRACK = the binary (default target/release/rotrack, built here).
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-8}
work=${2:-target/bench-tune}
space=${3:-configs/tune/botsort-space.toml}
trials=${4:-20}
bin=${ROTRACK:-target/release/rotrack}
[ -n "${ROTRACK:-}" ] || cargo build --quiet --release -p rotrack-cli
mkdir -p "$work/tune-seqs" "$work/held-out"
for s in 1 2; do
  [ -f "$work/tune-seqs/shaky-$s/seqinfo.ini" ] || "$bin" sim --scenario shaky --seed $s --frames 100 --out "$work/tune-seqs/shaky-$s" >/dev/null
done
for s in 3 4; do
  [ -f "$work/held-out/shaky-$s/seqinfo.ini" ] || "$bin" sim --scenario shaky --seed $s --frames 100 --out "$work/held-out/shaky-$s" >/dev/null
done
# HOTA of a config on the held-out sequences (COMBINED).
held_out() {
  local cfg=$1 res=$2
  rm -rf "$res"; mkdir -p "$res"
  for q in "$work"/held-out/*/; do
    "$bin" run --config "$cfg" --sequence "$q" --out "$res/$(basename "$q").txt" --quiet
  done
  "$bin" eval --gt "$work/held-out" --results "$res" --format json \
    | python3 -c 'import json,sys; print(json.load(sys.stdin)["combined"]["scores"]["HOTA"])'
}
base_held=$(held_out configs/botsort.toml "$work/res-base")
echo "sampler,seed,best_tune_hota,base_tune_hota,best_trial,best_after_10,held_out_hota,base_held_out_hota,seconds" > "$work/runs.csv"
for sampler in random tpe; do
  for seed in $(seq 1 "$n"); do
    out="$work/$sampler-$seed"
    t0=$(date +%s.%N)
    "$bin" tune --config configs/botsort.toml --space "$space" \
      --sequences "$work"/tune-seqs/* --trials "$trials" --seed "$seed" --sampler "$sampler" \
      --out "$out" > "$out.log" 2>&1
    t1=$(date +%s.%N)
    read -r best base trial reach < <(python3 - "$out" <<'PY'
import csv, re, sys
rows = [r for r in csv.DictReader(open(sys.argv[1] + "/trials.csv")) if r["status"] == "complete"]
best = max(rows, key=lambda r: (float(r["HOTA"]), -int(r["trial"])))
b = float(best["HOTA"])
reach = max(float(r["HOTA"]) for r in rows if int(r["trial"]) < len(rows) // 2)
md = open(sys.argv[1] + "/report.md").read()
base = re.search(r"\| base \| ([0-9.]+) \|", md).group(1)
print(b, base, best["trial"], reach)
PY
)
    held=$(held_out "$out/best.toml" "$work/res-$sampler-$seed")
    echo "$sampler,$seed,$best,$base,$trial,$reach,$held,$base_held,$(python3 -c "print(round($t1-$t0,2))")" >> "$work/runs.csv"
  done
done
python3 - "$work/runs.csv" <<'PY'
import csv, statistics as st, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print("| sampler | studies | best HOTA after half the trials (mean) | after all (mean ± sd) | base config | held-out HOTA of best.toml (mean) | base held-out | s per study |")
print("|---|---|---|---|---|---|---|---|")
for s in ("random", "tpe"):
    r = [x for x in rows if x["sampler"] == s]
    b = [float(x["best_tune_hota"]) for x in r]
    h = [float(x["held_out_hota"]) for x in r]
    print(f"| {s} | {len(r)} | {st.mean(float(x['best_after_10']) for x in r):.3f} | "
          f"{st.mean(b):.3f} ± {st.pstdev(b):.3f} | {float(r[0]['base_tune_hota']):.3f} | {st.mean(h):.3f} | "
          f"{float(r[0]['base_held_out_hota']):.3f} | {st.mean(float(x['seconds']) for x in r):.1f} |")
PY
