#!/usr/bin/env bash
# Measures render/build for a list of scenes with both traversal variants and writes one JSON report
# per run into OUTDIR. Usage: scripts/measure.sh BIN OUTDIR RUNS SIZE SCENE...
# (SCENE is a path or `builtin`). Used for docs/results.md on every device.
set -uo pipefail
bin=$1 out=$2 runs=$3 size=$4
shift 4
mkdir -p "$out"
"$bin" devices > "$out/devices.txt" 2>&1
for s in "$@"; do
  name=$(basename "$s"); name=${name%%.*}
  for mode in plain subgroup; do
    "$bin" render "$s" --size "$size" --runs "$runs" --mode "$mode" --json -o "$out/$name.png" \
      > "$out/$name-$mode.json" 2> "$out/$name-$mode.err" || echo "FAILED $name $mode: $(tail -1 "$out/$name-$mode.err")"
  done
done
