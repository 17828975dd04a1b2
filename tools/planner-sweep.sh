#!/usr/bin/env bash
# Robustness sweep of the planner over generated scenarios (docs/planner.md): for every airframe count
# and seed, both initial guesses, the paper's problem and the flight plan (--flight). One line per case
# (status, t_f, subproblems, seconds, dense-grid minimum separation and bound excess), then totals.
# A case that does not converge, or whose plan fails the dense-grid check, makes the sweep exit 1.
#
#   tools/planner-sweep.sh [--airframes "2 3 5 8 12 16"] [--seeds "1 2 3 4 5"] [--out DIR]
#
# Takes about 6 minutes with the defaults on a 2-vCPU VM.
set -euo pipefail
cd "$(dirname "$0")/.."
AIRFRAMES="2 3 5 8 12 16"
SEEDS="1 2 3 4 5"
OUT=""
need_arg() { [ $# -ge 2 ] || { echo "planner-sweep.sh: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --airframes|--seeds|--out) need_arg "$@" ;;
  esac
  case "$1" in
    --airframes) AIRFRAMES="$2"; shift 2 ;;
    --seeds) SEEDS="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "planner-sweep.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
done
cargo build --release -q -p planner
P=target/release/planner
OUT="${OUT:-$(mktemp -d)}"
mkdir -p "$OUT"
echo "# airframes seed guess problem status tf_s subproblems total_s dense_min_sep_m dense_max_bound"
for n in $AIRFRAMES; do
  for seed in $SEEDS; do
    scn="$OUT/gen_${n}_${seed}.toml"
    "$P" gen --airframes "$n" --seed "$seed" --out "$scn"
    for problem in nodes flight; do
      flag=""; [ "$problem" = flight ] && flag="--flight"
      for guess in rrt straight; do
        line="$("$P" solve --scenario "$scn" $flag --guess "$guess" --json 2>"$OUT/err_${n}_${seed}_${guess}_${problem}.txt" \
          | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["status"], "%.6f" % d["tf_s"], d["iterations"], "%.2f" % d["total_s"], "%.4f" % d["dense_min_separation_m"], "%.2e" % d["dense_max_bound_violation"])' \
          || echo "error - - - - -")"
        echo "$n $seed $guess $problem $line"
      done
    done
  done
done | tee "$OUT/sweep.txt"
# `converged` implies the dense-grid check passed: a plan unsafe between the nodes ends
# `unsafe_between_nodes` instead.
status=0
awk '!/^#/ { n++; if ($5 == "converged") ok++; it += $7; t += $8 }
     END { printf "# %d cases, %d converged and dense-grid safe, %d subproblems, %.1f s\n", n, ok, it, t; exit (ok == n ? 0 : 1) }' \
  "$OUT/sweep.txt" || status=1
echo "# table and per-case stderr in $OUT"
exit "$status"
