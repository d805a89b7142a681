#!/bin/sh
# The test binaries packed in .dev/tests.txz (target/release/deps/<test>-<hash>), run on the device
# machine with validation off (its loader carries no layers): OUT/tests/<binary>.txt per binary, a
# line each on stdout with the result and any GPU-against-mirror differences.
mkdir -p "$OUT/tests" /tmp/tb && tar xJf .dev/tests.txz -C /tmp/tb
for t in /tmp/tb/*; do
  GRIDRAY_VALIDATE=0 timeout "${CUT:-150}" "$t" --test-threads 8 > "$OUT/tests/$(basename "$t").txt" 2>&1
  echo "$(basename "$t") rc=$? $(grep 'test result' "$OUT/tests/$(basename "$t").txt") $(grep -h 'rays differ\|panicked' "$OUT/tests/$(basename "$t").txt" | head -3 | paste -sd';')"
done
