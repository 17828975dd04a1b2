#!/usr/bin/env bash
# Robustness sweep of the planner over generated scenarios (docs/planner.md): for every airframe count
# and seed, both initial guesses, the paper's problem and the flight plan (--flight). One line per case
# (status, t_f, subproblems, seconds, dense-grid minimum separation, state-bound and control excess),
# then totals. A case that does not converge (a plan that fails the dense-grid check, controls
# included, is not converged) makes the sweep exit 1. A thin wrapper over `planner sweep`.
#
#   tools/planner-sweep.sh [--airframes "2 3 5 8 12 16"] [--seeds "1 2 3 4 5"] [--jobs N] [--out DIR]
#
# Takes several minutes with the defaults on a 2-vCPU VM (`--jobs 2` uses both cores).
set -euo pipefail
cd "$(dirname "$0")/.."
AIRFRAMES="2 3 5 8 12 16"
SEEDS="1 2 3 4 5"
JOBS=1
OUT=""
need_arg() { [ $# -ge 2 ] || { echo "planner-sweep.sh: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --airframes|--seeds|--jobs|--out) need_arg "$@" ;;
  esac
  case "$1" in
    --airframes) AIRFRAMES="$2"; shift 2 ;;
    --seeds) SEEDS="$2"; shift 2 ;;
    --jobs) JOBS="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "planner-sweep.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
done
cargo build --release -q -p planner
OUT="${OUT:-$(mktemp -d)}"
status=0
target/release/planner sweep --airframes "$(echo $AIRFRAMES | tr ' ' ',')" --seeds "$(echo $SEEDS | tr ' ' ',')" \
  --jobs "$JOBS" --out "$OUT" || status=$?
echo "# ordered table in $OUT/sweep.txt"
exit "$status"
