#!/usr/bin/env bash
# Runs `bench --peers` with two gridray binaries on the same machine, scene by scene and
# alternating between them, so that both see the same clocks and the same host load:
#   scripts/compare-peers.sh BIN_A BIN_B OUTDIR SCENE...
# Writes OUTDIR/<binary>-<scene>.{json,md,err}; each run is cut at 240 s.
set -u
a=$1 b=$2 out=$3
shift 3
mkdir -p "$out"
for s in "$@"; do
  n=$(basename "$s" | cut -d. -f1)
  for bin in "$a" "$b"; do
    tag=$(basename "$bin")
    start=$(date +%s.%N)
    timeout 240 "$bin" bench "$s" --size 1024x1024 --runs 5 --peers --reference-rays 1000 \
      --json "$out/$tag-$n.json" --markdown "$out/$tag-$n.md" >/dev/null 2>"$out/$tag-$n.err"
    echo "$tag $n rc=$? $(echo "$(date +%s.%N) - $start" | bc) s"
  done
done
