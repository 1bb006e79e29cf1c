#!/usr/bin/env bash
# Peak memory of `rotrack run` against sequence length: det.txt files of 20,000 and 200,000 frames
# (20 boxes per frame, moving smoothly so that the tracks persist), tracked with configs/botsort.toml
# minus its GMC file; prints frames, rows, wall time and peak RSS (GNU time's %M) for each.
#
#   scripts/rss-bench.sh [path/to/rotrack]   (default: target/release/rotrack)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/rotrack}
[ -x "$bin" ] || { echo "build it first: cargo build --release -p rotrack-cli" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cat > "$work/c.toml" <<'TOML'
[detector]
kind = "motfile"
[associator]
kind = "byte"
TOML
printf '| frames | boxes/frame | det.txt | result rows | wall s | peak RSS MiB |\n|---:|---:|---:|---:|---:|---:|\n'
for n in 20000 200000; do
  seq="$work/L$n"
  mkdir -p "$seq/det"
  printf '[Sequence]\nname=L%s\nimDir=img1\nframeRate=30\nseqLength=%s\nimWidth=1920\nimHeight=1080\nimExt=.jpg\n' "$n" "$n" > "$seq/seqinfo.ini"
  awk -v n="$n" 'BEGIN { for (f = 1; f <= n; f++) for (i = 0; i < 20; i++) {
      x = 40 + 90 * i + 20 * sin(f / 50 + i); y = 200 + 300 * (i % 2) + 10 * cos(f / 40);
      printf "%d,-1,%.2f,%.2f,60.00,150.00,0.9\n", f, x, y } }' > "$seq/det/det.txt"
  size=$(du -m "$seq/det/det.txt" | cut -f1)
  /usr/bin/time -f '%e %M' -o "$work/time" "$bin" run --config "$work/c.toml" --sequence "$seq" \
    --out "$work/out$n.txt" > /dev/null
  read -r wall kib < "$work/time"
  rows=$(wc -l < "$work/out$n.txt")
  printf '| %s | 20 | %s MiB | %s | %s | %.1f |\n' "$n" "$size" "$rows" "$wall" "$(echo "$kib / 1024" | bc -l)"
  rm -rf "$seq"
done
