#!/usr/bin/env bash
# The two quick-start commands:
#   ./dev.sh render [ARGS...]   install what is missing, build, render the built-in scene (render.png)
#   ./dev.sh test [ARGS...]     install what is missing, run the test suite on lavapipe under validation
set -euo pipefail
cd "$(dirname "$0")"
cmd=${1:-}
shift || true
case "$cmd" in
  render) scripts/deps.sh; exec cargo run --release --quiet -- render "$@" ;;
  test) scripts/deps.sh; exec cargo test --release "$@" ;;
  *) echo "usage: ./dev.sh render [ARGS...] | ./dev.sh test [ARGS...]" >&2; exit 2 ;;
esac
