#!/bin/sh
# GPU check of the traversal quotients (docs/results.md §18): the two-level and irregular test
# binaries (.dev/tests.txz) with validation off, then bench with .dev/gridray-cur and
# .dev/gridray-div alternating; OUT is the device call's output folder.
# the mirror tests, then a bench of the current and the div_rn binaries
CUT=100 scripts/gpu-tests.sh
S=.dev/scenes
for sc in $S/conference/conference.obj.gz $S/sponza/sponza.obj.gz $S/dragon/dragon.obj.gz $S/teapot/teapot.obj builtin; do
  for st in two-level irregular; do for b in cur div; do
    n=$(basename $sc | cut -d. -f1)
    timeout 60 .dev/gridray-$b bench $sc --size 1024x1024 --runs 5 --no-cpu --mode subgroup --structure $st --markdown $OUT/$n-$st-$b.md > /dev/null 2>&1
    echo "$n $st $b $(grep -E '^\| [a-z:0-9-]+ \| (inside|outside|random) ' $OUT/$n-$st-$b.md | awk -F'|' '{printf "%s %s; ", $3, $5}')"
  done; done
done
(cd $OUT && tar czf r.tgz tests *.md)
