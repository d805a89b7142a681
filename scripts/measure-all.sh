#!/usr/bin/env bash
# Runs every measurement docs/ records, on one device, into OUTDIR:
#   scripts/measure-all.sh BIN SCENE_DIR OUTDIR [PART]
# PART a: build before/after (if BIN_before exists), bench, sweeps; PART b: scaling, accuracy,
# render measurements; default both. Results: JSON, markdown, CSV and PNG files under OUTDIR.
set -uo pipefail
B=$1 S=$2 M=$3 part=${4:-ab}
mkdir -p "$M"
"$B" devices > "$M/devices.txt"; head -1 "$M/devices.txt"
if [[ $part == *a* ]]; then
  for s in builtin $S/sponza/sponza.obj.gz $S/conference/conference.obj.gz $S/dragon/dragon.obj.gz; do
    n=$(basename "$s"); n=${n%%.*}
    "$B" build "$s" --runs 7 --json > "$M/build-$n-new.json"
    [ -x "${B}_before" ] && "${B}_before" build "$s" --runs 7 --json > "$M/build-$n-before.json"
  done
  timeout 300 "$B" bench --scene-dir "$S" --runs 5 --json "$M/bench.json" --markdown "$M/bench.md" > "$M/bench.out" 2>&1 || echo "bench failed: $(tail -3 "$M/bench.out")"
  for s in sponza/sponza.obj.gz conference/conference.obj.gz sibenik/sibenik.obj.gz; do
    n=$(basename "$s"); n=${n%%.*}
    timeout 120 "$B" sweep "$S/$s" --runs 5 --csv "$M/sweep-$n.csv" --markdown "$M/sweep-$n.md" --plot "$M/sweep-$n.png" > /dev/null 2> "$M/sweep-$n.err" || echo "sweep $n failed: $(tail -2 "$M/sweep-$n.err")"
  done
fi
if [[ $part == *b* ]]; then
  timeout 300 "$B" scaling --runs 3 --markdown "$M/scaling.md" --plot "$M/scaling.png" > "$M/scaling.out" 2>&1 || echo "scaling failed: $(tail -3 "$M/scaling.out")"
  for s in bunny/bunny.obj sponza/sponza.obj.gz sibenik/sibenik.obj.gz conference/conference.obj.gz dragon/dragon.obj.gz teapot/teapot.obj; do
    n=$(basename "$s"); n=${n%%.*}
    timeout 150 "$B" accuracy "$S/$s" --runs 5 --markdown "$M/acc-$n.md" > /dev/null 2> "$M/acc-$n.err" || echo "accuracy $n failed: $(tail -2 "$M/acc-$n.err")"
  done
  "$(dirname "$0")/measure.sh" "$B" "$M/render" 5 1024x1024 builtin $S/bunny/bunny.obj $S/sponza/sponza.obj.gz $S/conference/conference.obj.gz $S/dragon/dragon.obj.gz
fi
