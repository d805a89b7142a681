#!/usr/bin/env bash
# The GPU measurements of one working period, in order of importance, each step's results packed
# into OUT/r.tgz as soon as it is done (so a cut-off run still returns what it finished):
#   1. bench --peers with the binary before and after the architecture change, alternating;
#   2. scaling to 100M triangles with the current binary;
#   3. bench (no CPU mirror) with the binary before and after the reliability changes.
set -u
out=$1 s=$2
pack() { (cd "$out" && tar czf r.tgz p c s 2>/dev/null); }
mkdir -p "$out/p" "$out/c" "$out/s"
L="builtin $s/sponza/sponza.obj.gz $s/conference/conference.obj.gz"
BENCH_ARGS="--peers --reference-rays 1000" scripts/compare-peers.sh "$out/p" ".dev/gridray-base .dev/gridray-new" $L | tee "$out/p/times.txt"; pack
timeout 150 .dev/gridray-cur scaling --families sphere --sizes 100M --runs 2 --json "$out/s/scaling.json" > "$out/s/scaling.md" 2> "$out/s/scaling.err"; pack
BENCH_ARGS="--no-cpu" scripts/compare-peers.sh "$out/c" ".dev/gridray-new .dev/gridray-cur" $L | tee "$out/c/times.txt"; pack
