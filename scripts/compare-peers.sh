#!/usr/bin/env bash
# Runs `bench` with several gridray binaries on the same machine, scene by scene and alternating
# between them, so that all see the same clocks and the same host load:
#   BENCH_ARGS="--peers --reference-rays 1000" scripts/compare-peers.sh OUTDIR "BIN..." SCENE...
# Writes OUTDIR/<binary>-<scene>.{json,md,err}; each run is cut at ${CUT:-240} s.
set -u
out=$1 bins=$2
shift 2
mkdir -p "$out"
for s in "$@"; do
  n=$(basename "$s" | cut -d. -f1 | tr : -)
  for bin in $bins; do
    tag=$(basename "$bin")
    start=$(date +%s%N)
    # shellcheck disable=SC2086
    timeout "${CUT:-240}" "$bin" bench "$s" --size 1024x1024 --runs 5 ${BENCH_ARGS:-} \
      --json "$out/$tag-$n.json" --markdown "$out/$tag-$n.md" >/dev/null 2>"$out/$tag-$n.err"
    rc=$?
    echo "$tag $n rc=$rc $(( ($(date +%s%N) - start) / 1000000 )) ms"
  done
done
