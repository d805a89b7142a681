#!/usr/bin/env bash
# The two quick-start commands:
#   ./dev.sh render [ARGS...]   install what is missing, build, render the built-in scene (render.png)
#   ./dev.sh test [ARGS...]     install what is missing, run the test suite on lavapipe under validation:
#                               all of it with the Embree peer (feature `embree`), then the peer tests
#                               again without it (the backend must report itself unavailable)
set -euo pipefail
cd "$(dirname "$0")"
cmd=${1:-}
shift || true
case "$cmd" in
  render) scripts/deps.sh; exec cargo run --release --quiet -- render "$@" ;;
  test) scripts/deps.sh
        cargo test --release --features embree "$@"
        exec cargo test --release --test peers "$@" ;;
  *) echo "usage: ./dev.sh render [ARGS...] | ./dev.sh test [ARGS...]" >&2; exit 2 ;;
esac
