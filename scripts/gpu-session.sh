#!/usr/bin/env bash
# GPU measurements of one working period, packed into OUT/r.tgz after every scene (so a run cut off
# by the time limit still returns what it finished):
#   structures  bench --peers with every gridray structure beside the driver's pipeline and Embree
#               (current binary), on every scene under SCENES
#   builds      build of every structure with each sort of SORTS (default: split4 ranked), alternating
#   sweep       the two-level grid's top and leaf densities on Conference (table, JSON, plot)
#   render      the path tracer at 1024x1024, 16 samples, every scene (JSON with per-pass timings,
#               EXR and PNG)
#   buildab     build of every structure (20 timed rebuilds after the first build) with each binary
#               of BINS (default: the current one and .dev/gridray-base), alternating
#   topskip     bench --peers of the two-level and irregular grids (persistent launch) with the
#               top skip on and off (GRIDRAY_TOP_SKIP), alternating, same binary
#   walkab      bench of the two-level and irregular grids (persistent launch) with the top skip
#               and the flat walk each on and off (GRIDRAY_TOP_SKIP, GRIDRAY_FLAT_WALK), alternating,
#               same binary; the peers beside the new default only (VARIANTS: which of 11 10 01 00)
#   irrcaps     the irregular grid with each merge cap / expansion budget of CAPS (default
#               512:4096 128:1024 64:256): its build (10 timed rebuilds) and its rays (persistent
#               launch), alternating
#   tracewg     bench of STRUCTURES (default two-level,irregular; persistent launch) with each traversal
#               workgroup of WGS (default 16x16 32x16 32x24 32x32), alternating, the peers beside the
#               first; --kernel-stats on every run (the driver's registers per invocation), BINS
#               (default: the current binary) each in turn
#   envab       bench of STRUCTURE (default irregular) with launch MODE (default subgroup, the
#               persistent launch; plain: the paper's) under each environment of VARIANTS
#               (space-separated; each a comma-separated list of NAME=VALUE, `-` for none),
#               alternating, the peers beside the first, same binary
#   argab       bench of STRUCTURE (default irregular) with launch MODE (default subgroup) under
#               each argument list of ARGS (separated by `;`, `-` for none), alternating, the
#               peers beside the first, same binary; then `build --runs 20` under each
#   compare     bench --peers with the binaries of BINS (default: the current one and the one
#               before the architecture change, c522c1b), alternating, in that order
set -u
out=$1 s=$2 step=$3
shift 3
# Every step's folder under OUT, so that two steps run in one call both come back.
pack() { (cd "$out" && tar czf r.tgz -- */ 2>/dev/null); }
mkdir -p "$out/$step"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > "$out/$step/gpu.txt" 2>&1
scenes="builtin $s/conference/conference.obj.gz $s/sponza/sponza.obj.gz $s/sibenik/sibenik.obj.gz $s/teapot/teapot.obj $s/bunny/bunny.obj $s/dragon/dragon.obj.gz stadium:100k"
for sc in ${SCENES:-$scenes}; do
  case $step in
    structures)
      CUT=110 BENCH_ARGS="--peers --reference-rays 1000 --structure ${STRUCTURES:-uniform,two-level,irregular} $*" \
        scripts/compare-peers.sh "$out/$step" ".dev/gridray-cur" "$sc" | tee -a "$out/$step/times.txt" ;;
    builds)
      n=$(basename "$sc" | cut -d. -f1 | tr : -)
      for sort in ${SORTS:-split4 ranked}; do for st in ${STRUCTURES:-uniform two-level irregular}; do
        GRIDRAY_SORT=$sort timeout 60 .dev/gridray-cur build "$sc" --structure $st --runs 10 \
          --json "$out/$step/$n-$st-$sort.json" > "$out/$step/$n-$st-$sort.txt" 2>&1
        echo "$n $st $sort rc=$? $(grep 'build total' "$out/$step/$n-$st-$sort.txt")" | tee -a "$out/$step/times.txt"
      done; done ;;
    buildab)
      n=$(basename "$sc" | cut -d. -f1 | tr : -)
      for st in ${STRUCTURES:-uniform two-level irregular}; do for bin in ${BINS:-.dev/gridray-cur .dev/gridray-base}; do
        tag=$(basename "$bin")
        timeout 60 "$bin" build "$sc" --structure $st --runs 20 \
          --json "$out/$step/$n-$st-$tag.json" > "$out/$step/$n-$st-$tag.txt" 2>&1
        echo "$n $st $tag rc=$? $(grep -E 'build total|first build|  sort|top sort|leaf sort' "$out/$step/$n-$st-$tag.txt" | tr -s ' ' | paste -sd'|')" | tee -a "$out/$step/times.txt"
        pack  # after every build, so that a call cut off mid-scene still returns its rows
      done; done ;;
    sweep)
      [ "$sc" = "$s/conference/conference.obj.gz" ] || continue
      timeout 400 .dev/gridray-cur sweep "$sc" --structure two-level --top-densities 0.06,0.12,0.25,0.5 \
        --leaf-densities 1,2.4,4,8 --runs 3 --json "$out/$step/conference.json" \
        --markdown "$out/$step/conference.md" --plot "$out/$step/conference.png" > /dev/null 2> "$out/$step/conference.err"
      echo "sweep rc=$?" | tee -a "$out/$step/times.txt" ;;
    render)
      n=$(basename "$sc" | cut -d. -f1 | tr : -)
      timeout 120 .dev/gridray-cur render "$sc" --size 1024x1024 --spp 16 --structure ${STRUCTURE:-uniform} \
        -o "$out/$step/$n.png" --json "$out/$step/$n.json" > /dev/null 2> "$out/$step/$n.err"
      echo "$n render rc=$?" | tee -a "$out/$step/times.txt" ;;
    topskip)
      n=$(basename "$sc" | cut -d. -f1 | tr : -)
      for v in 1 0; do
        GRIDRAY_TOP_SKIP=$v timeout 90 .dev/gridray-cur bench "$sc" --size 1024x1024 --runs 5 --peers \
          --reference-rays 1000 --no-cpu --mode subgroup --structure two-level,irregular \
          --json "$out/$step/$n-skip$v.json" --markdown "$out/$step/$n-skip$v.md" > /dev/null 2> "$out/$step/$n-skip$v.err"
        echo "$n skip=$v rc=$?" | tee -a "$out/$step/times.txt"
      done ;;
    walkab)
      n=$(basename "$sc" | cut -d. -f1 | tr : -)
      for v in ${VARIANTS:-11 10 01 00}; do
        if [ $v = 11 ]; then runs="peers:two-level,irregular"; else runs="two-level irregular"; fi
        for r in $runs; do
          st=${r#peers:}; tag=$n-sf$v-${st%%,*}; peers=; [ "$st" != "$r" ] && peers="--peers --reference-rays 1000"
          GRIDRAY_TOP_SKIP=${v:0:1} GRIDRAY_FLAT_WALK=${v:1:1} timeout 90 .dev/gridray-cur bench "$sc" --size 1024x1024 \
            --runs 5 $peers --no-cpu --mode subgroup --structure $st \
            --json "$out/$step/$tag.json" --markdown "$out/$step/$tag.md" > /dev/null 2> "$out/$step/$tag.err"
          echo "$n skip,flat=$v $st rc=$? $(grep -E '^\| [a-z:0-9-]+ \| (inside|outside|random) ' "$out/$step/$tag.md" | awk -F'|' '{printf "%s %s; ", $3, $5}')" | tee -a "$out/$step/times.txt"
        done
      done ;;
    irrcaps)
      n=$(basename "$sc" | cut -d. -f1 | tr : -)
      for cap in ${CAPS:-512:4096 128:1024 64:256}; do
        m=${cap%:*} e=${cap#*:} tag=$n-m${cap%:*}-e${cap#*:}
        timeout 60 .dev/gridray-cur build "$sc" --structure irregular --runs 10 --merge-cap $m --expand-work $e \
          --json "$out/$step/$tag-build.json" > "$out/$step/$tag-build.txt" 2>&1
        timeout 90 .dev/gridray-cur bench "$sc" --size 1024x1024 --runs 5 --no-cpu --mode subgroup --structure irregular \
          --merge-cap $m --expand-work $e --json "$out/$step/$tag.json" --markdown "$out/$step/$tag.md" > /dev/null 2> "$out/$step/$tag.err"
        echo "$n merge-cap $m expand-work $e rc=$? $(grep -E '  (merge|expand) |build total' "$out/$step/$tag-build.txt" | tr -s ' ' | paste -sd'|') $(grep -E '^\| [a-z:0-9-]+ \| (inside|outside|random) ' "$out/$step/$tag.md" | awk -F'|' '{printf "%s %s; ", $3, $5}')" | tee -a "$out/$step/times.txt"
      done ;;
    tracewg)
      # A bench of several structures needs --peers: without the peers each structure runs alone.
      n=$(basename "$sc" | cut -d. -f1 | tr : -)
      sts=${STRUCTURES:-two-level,irregular}
      first=1
      for wg in ${WGS:-16x16 32x16 32x24 32x32}; do for bin in ${BINS:-.dev/gridray-cur}; do
        if [ $first = 1 ]; then runs="peers:$sts"; else runs=$(echo "$sts" | tr , ' '); fi
        for r in $runs; do
          st=${r#peers:}; tag=$n-$(basename "$bin")-$wg-${st%%,*}; peers=; [ "$st" != "$r" ] && peers="--peers --reference-rays 1000"
          timeout 120 "$bin" bench "$sc" --size 1024x1024 --runs 5 $peers --no-cpu --mode subgroup --workgroup $wg \
            --structure $st --kernel-stats \
            --json "$out/$step/$tag.json" --markdown "$out/$step/$tag.md" > /dev/null 2> "$out/$step/$tag.err"
          echo "$n $(basename "$bin") wg=$wg $st rc=$? $(grep -E '^\| [a-z:0-9-]+ \| (inside|outside|random) ' "$out/$step/$tag.md" | awk -F'|' '{printf "%s %s; ", $3, $5}') $(grep -o 'traverse \[[A-Za-z]*.*Register Count [0-9]*' "$out/$step/$tag.err" | sed 's/,.*Register Count/:/' | paste -sd' ')" | tee -a "$out/$step/times.txt"
          pack
        done
      done; first=0; done ;;
    envab)
      n=$(basename "$sc" | cut -d. -f1 | tr : -)
      first=1
      for v in ${VARIANTS:--}; do
        tag=$n-$(echo "$v" | tr ',=' '_-'); peers=; [ $first = 1 ] && peers="--peers --reference-rays 1000"
        env $(echo "$v" | tr ',' ' ' | sed 's/^-$//') timeout 120 .dev/gridray-cur bench "$sc" --size 1024x1024 --runs 5 \
          $peers --no-cpu --mode ${MODE:-subgroup} --structure ${STRUCTURE:-irregular} --kernel-stats \
          --json "$out/$step/$tag.json" --markdown "$out/$step/$tag.md" > /dev/null 2> "$out/$step/$tag.err"
        echo "$n $v rc=$? $(grep -E '^\| [a-z:0-9-]+ \| (inside|outside|random) ' "$out/$step/$tag.md" | awk -F'|' '{printf "%s %s; ", $3, $5}')" | tee -a "$out/$step/times.txt"
        pack
        first=0
      done ;;
    argab)
      n=$(basename "$sc" | cut -d. -f1 | tr : -)
      first=1 i=0
      IFS=';' read -ra lists <<< "${ARGS:--}"
      for a in "${lists[@]}"; do
        i=$((i + 1)); tag=$n-$i; peers=; [ $first = 1 ] && peers="--peers --reference-rays 1000"
        [ "$a" = - ] && a=
        # shellcheck disable=SC2086
        timeout 120 .dev/gridray-cur bench "$sc" --size 1024x1024 --runs 5 $peers --no-cpu \
          --mode ${MODE:-subgroup} --structure ${STRUCTURE:-irregular} --kernel-stats $a \
          --json "$out/$step/$tag.json" --markdown "$out/$step/$tag.md" > /dev/null 2> "$out/$step/$tag.err"
        echo "$n [$a] rc=$? $(grep -E '^\| [a-z:0-9-]+ \| (inside|outside|random) ' "$out/$step/$tag.md" | awk -F'|' '{printf "%s %s; ", $3, $5}')" | tee -a "$out/$step/times.txt"
        pack
        first=0
      done
      i=0
      for a in "${lists[@]}"; do
        i=$((i + 1)); [ "$a" = - ] && a=
        # shellcheck disable=SC2086
        timeout 60 .dev/gridray-cur build "$sc" --structure ${STRUCTURE:-irregular} --runs 20 $a \
          --json "$out/$step/$n-build-$i.json" > "$out/$step/$n-build-$i.txt" 2>&1
        echo "$n build [$a] rc=$? $(grep -E 'build total|first build|memory' "$out/$step/$n-build-$i.txt" | tr -s ' ' | paste -sd'|')" | tee -a "$out/$step/times.txt"
      done ;;
    compare)
      CUT=100 BENCH_ARGS="--peers --reference-rays 1000" \
        scripts/compare-peers.sh "$out/$step" "${BINS:-.dev/gridray-cur .dev/gridray-base}" "$sc" | tee -a "$out/$step/times.txt" ;;
  esac
  pack
done
