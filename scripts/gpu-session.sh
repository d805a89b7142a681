#!/usr/bin/env bash
# The GPU measurement of one working period, packed into OUT/r.tgz after every scene (so a run cut
# off by the time limit still returns what it finished):
#   bench --peers with the current binary and the binary before the architecture change (c522c1b),
#   alternating, current first, on every scene under SCENES.
set -u
out=$1 s=$2
pack() { (cd "$out" && tar czf r.tgz p 2>/dev/null); }
mkdir -p "$out/p"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > "$out/p/gpu.txt" 2>&1
for sc in builtin $s/conference/conference.obj.gz $s/sponza/sponza.obj.gz $s/sibenik/sibenik.obj.gz \
          $s/teapot/teapot.obj $s/bunny/bunny.obj $s/dragon/dragon.obj.gz; do
  CUT=100 BENCH_ARGS="--peers --reference-rays 1000" \
    scripts/compare-peers.sh "$out/p" ".dev/gridray-cur .dev/gridray-base" "$sc" | tee -a "$out/p/times.txt"
  pack
done
