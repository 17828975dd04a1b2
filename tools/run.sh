#!/usr/bin/env bash
# tools/run.sh: fly a scenario through the real processes of the flight stack and summarise the run.
#
#   tools/run.sh [--scenario FILE | --airframes N] [--lockstep] [--duration S] [--out DIR]
#                [--wake timer|event] [--plant-config FILE] [--hover S] [--baseline-s S] [--no-baselines]
#                [--prefix P] [--bin-dir DIR] [--plan plan.json] [--no-cpu-dma-latency]
#                [--plant emulator|mavlink] [--sim-host H] [--sim-port-base P]
#                [--mavlink-state odometry|hil-state-quaternion] [--rate-hz R] [--ap-config FILE]
#                [--phase-step-us US]
#
# From a fresh clone it builds in release mode if needed (cargo is quick when nothing changed), then:
#   1. `planner solve --flight --publish PREFIX` solves the scenario, writes plan.json and stays up
#      serving the plan over iceoryx2 (history, for late subscribers). A malformed or unsolvable
#      scenario ends here: the planner's message, a non-zero exit, and nothing else started.
#      With --plan FILE a plan solved earlier is flown instead (`plan-serve` publishes it).
#   2. `status-monitor` follows every process's heartbeat (health.json at the end); then `plant` and
#      one `autopilot --airframe I` per airframe fly the plan, in real time (default:
#      absolute CLOCK_MONOTONIC deadlines, SCHED_FIFO and mlockall where permitted) or --lockstep.
#      The plant ends the run once the formation is reached plus --hover seconds (or at --duration).
#      Real time holds /dev/cpu_dma_latency at 0 (idle CPUs poll instead of halting), in the plant,
#      the autopilots and the baselines alike, as cyclictest does by default; on these VMs it cuts
#      wake-up latency and ms-long stalls several-fold (docs/latency.md). --no-cpu-dma-latency lets
#      idle CPUs halt everywhere, cyclictest included (--laptop).
#   3. Real time only: the same-run latency baselines (`baseline-periodic`, `baseline-udp`, on the
#      stack's cores; the plain loop also beside the flight, on the second core at the autopilots'
#      priority), then `latency-report` on the run folder.
#   4. `flight-report` draws the paper's figures from the flight logs (ap<I>.ulg) into report/, and
#      `flight-summary` prints the summary and writes summary.json in the run folder.
# --plant mavlink: the plant's place is taken by the MAVLink bridge (`mavlink-bridge`, the same
# services and files) flying the emulator's MAVLink mode (`plant mavlink-sim`, on free loopback ports)
# over PX4's simulator interface; with --sim-host and/or --sim-port-base only the bridge starts, for a
# simulator of your own (PX4 convention: airframe i on port P + i), and waits for it. The states come
# from ODOMETRY (asked of the simulator, float precision); --mavlink-state hil-state-quaternion flies
# on HIL_STATE_QUATERNION instead (1e-7 deg positions: docs/mavlink.md). --rate-hz R sets the step rate
# of the plant, simulator and bridge; the autopilots' rates.inner_hz must be R (--ap-config FILE, passed
# to every autopilot; run.sh checks it says inner_hz = R).
# During the flight one line shows the progress (plant time against t_f, airframes arrived, the worst
# tracking error so far, missed deadlines): updated in place on a terminal, a plain line every 5 s
# otherwise.
#
# Placement on two cores (change with CORES=a,b): the plant's real-time thread on the first core,
# autopilot I on core (I+1) mod 2, so airframes alternate and the plant's core carries one autopilot
# fewer; the planner, idle after publishing, is pinned to the first core. With one core, everything
# shares it.
#
# --out DIR must be new or empty (default out/run-<UTC time>): a folder with an earlier run's files is
# refused before anything starts, so nothing recorded is overwritten or mistaken for this run's.
# Ctrl-C (SIGINT) or SIGTERM stops every process this script started, by PID, and only those; each
# ends its loop and closes its files, and the summary (marked interrupted) and the report are still
# made from what was recorded.
#
# Exit status: 0 the run ended as planned; 1 a process failed (the plant died or exited non-zero, the
# planner found no plan, a file could not be written); 2 bad usage or input (an option, the scenario,
# the plan file), nothing started; 130 interrupted by SIGINT/SIGTERM (after the summary is written).
set -euo pipefail
# A standard descriptor the script was started without (closed) is /dev/null: a write to a closed
# one fails, which would end the script under set -e, and so would saving it for the signal handler.
[ -e "/proc/$$/fd/0" ] || exec </dev/null
[ -e "/proc/$$/fd/1" ] || exec >/dev/null
[ -e "/proc/$$/fd/2" ] || exec 2>/dev/null

ROOT="$(cd "$(dirname "$0")/.." && pwd)"
SCENARIO="$ROOT/planner/scenarios/paper10.toml"
AIRFRAMES=""
LOCKSTEP=0
DURATION=""
OUT=""
WAKE="timer"
PHASE_STEP_US=""
PLANT_CONFIG=""
HOVER=3
BASELINE_S=10
BASELINES=1
PREFIX=""
SCENARIO_SET=0
BIN_DIR=""
PLAN_FILE=""
DMA_ZERO=1
# SCHED_FIFO priority of the autopilots' attitude loops, and of the plain-loop baselines that are
# compared with them (the plant runs at its own default, 80).
AP_PRIORITY=70
PLANT_KIND=emulator
SIM_HOST=""
SIM_PORT_BASE=""
MAVLINK_STATE=odometry
RATE_HZ=""
AP_CONFIG=""

usage() { sed -n '2,53p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "run.sh: $*" >&2; exit 2; }
need_arg() { [ $# -ge 2 ] && [ -n "$2" ] || die "$1 needs a value"; }

while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) need_arg "$@"; SCENARIO="$2"; SCENARIO_SET=1; shift 2 ;;
    --airframes) need_arg "$@"; AIRFRAMES="$2"; shift 2 ;;
    --lockstep) LOCKSTEP=1; shift ;;
    --duration) need_arg "$@"; DURATION="$2"; shift 2 ;;
    --out) need_arg "$@"; OUT="$2"; shift 2 ;;
    --wake) need_arg "$@"; WAKE="$2"; shift 2 ;;
    --phase-step-us) need_arg "$@"; PHASE_STEP_US="$2"; shift 2 ;;
    --plant-config) need_arg "$@"; PLANT_CONFIG="$2"; shift 2 ;;
    --hover) need_arg "$@"; HOVER="$2"; shift 2 ;;
    --baseline-s) need_arg "$@"; BASELINE_S="$2"; shift 2 ;;
    --no-baselines) BASELINES=0; shift ;;
    --prefix) need_arg "$@"; PREFIX="$2"; shift 2 ;;
    --bin-dir) need_arg "$@"; BIN_DIR="$2"; shift 2 ;;
    --plan) need_arg "$@"; PLAN_FILE="$2"; shift 2 ;;
    --no-cpu-dma-latency) DMA_ZERO=0; shift ;;
    --plant) need_arg "$@"; PLANT_KIND="$2"; shift 2 ;;
    --sim-host) need_arg "$@"; SIM_HOST="$2"; shift 2 ;;
    --sim-port-base) need_arg "$@"; SIM_PORT_BASE="$2"; shift 2 ;;
    --mavlink-state) need_arg "$@"; MAVLINK_STATE="$2"; shift 2 ;;
    --rate-hz) need_arg "$@"; RATE_HZ="$2"; shift 2 ;;
    --ap-config) need_arg "$@"; AP_CONFIG="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
case "$WAKE" in timer|event) ;; *) die "--wake '$WAKE': must be timer or event" ;; esac
if [ -n "$PHASE_STEP_US" ]; then [[ "$PHASE_STEP_US" =~ ^[0-9]+$ ]] || die "--phase-step-us '$PHASE_STEP_US': must be a whole number of µs"; fi
case "$PLANT_KIND" in emulator|mavlink) ;; *) die "--plant '$PLANT_KIND': must be emulator or mavlink" ;; esac
case "$MAVLINK_STATE" in odometry|hil-state-quaternion) ;; *) die "--mavlink-state '$MAVLINK_STATE': must be odometry or hil-state-quaternion" ;; esac
EXTERNAL_SIM=0; [ -n "$SIM_HOST$SIM_PORT_BASE" ] && EXTERNAL_SIM=1
[ "$EXTERNAL_SIM" = 0 ] || [ "$PLANT_KIND" = mavlink ] || die "--sim-host and --sim-port-base need --plant mavlink"
if [ -n "$RATE_HZ" ]; then [[ "$RATE_HZ" =~ ^[0-9]+$ ]] && [ "$RATE_HZ" -ge 1 ] || die "--rate-hz '$RATE_HZ': must be a positive integer"; fi
if [ -n "$AP_CONFIG" ]; then [ -f "$AP_CONFIG" ] || die "--ap-config '$AP_CONFIG': no such file"; AP_CONFIG="$(cd "$(dirname "$AP_CONFIG")" && pwd)/$(basename "$AP_CONFIG")"; fi
# One state sample per step: the autopilots' inner rate must be the plant's (docs/mavlink.md, Rates).
if [ -n "$RATE_HZ" ] && [ "$RATE_HZ" != 1000 ]; then
  [ -n "$AP_CONFIG" ] && grep -Eq "^[[:space:]]*inner_hz[[:space:]]*=[[:space:]]*$RATE_HZ[[:space:]]*(#.*)?$" "$AP_CONFIG" \
    || die "--rate-hz $RATE_HZ: give --ap-config with [rates] inner_hz = $RATE_HZ (the autopilots step once per state)"
fi
if [ -n "$AIRFRAMES" ]; then
  [[ "$AIRFRAMES" =~ ^[0-9]+$ ]] && [ "$AIRFRAMES" -ge 1 ] || die "--airframes '$AIRFRAMES': must be a positive integer"
  [ "$SCENARIO_SET" = 0 ] || die "--scenario and --airframes exclude each other"
fi
if [ -n "$DURATION" ]; then [[ "$DURATION" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--duration '$DURATION': must be a number of seconds"; fi

OUT="${OUT:-$ROOT/out/run-$(date -u +%Y%m%dT%H%M%SZ)}"
# A run folder holds one run: files left by an earlier run (plan.json, plant-summary.json) would be
# taken for this run's, and overwriting them would lose what was recorded.
if [ -d "$OUT" ] && [ -n "$(ls -A "$OUT" 2>/dev/null)" ]; then
  die "--out '$OUT' is not empty (an earlier run's files are there); give a new or empty folder"
fi
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
PREFIX="${PREFIX:-r$$-$(date +%s)}"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
BIN="${BIN_DIR:-$TARGET/release}"

# Cores: the first two the machine has (or CORES=a,b).
if [ -n "${CORES:-}" ]; then IFS=, read -r CORE_A CORE_B <<<"$CORES"; else
  NCPU="$(nproc)"; CORE_A=0; if [ "$NCPU" -ge 2 ]; then CORE_B=1; else CORE_B=0; fi
fi
NCORES=2; [ "$CORE_A" = "$CORE_B" ] && NCORES=1

# --bin-dir: use binaries built elsewhere (the e2e tests, which run inside cargo and cannot build).
if [ -z "$BIN_DIR" ]; then
  # latency-report draws its PNG with plotters' ttf backend (fontconfig to build, a font to draw); the
  # latency baseline uses Debian's cyclictest when present. Installed only if missing and only as root.
  need=()
  dpkg -s libfontconfig1-dev fonts-dejavu-core >/dev/null 2>&1 || need+=(libfontconfig1-dev fonts-dejavu-core)
  command -v cyclictest >/dev/null 2>&1 || need+=(rt-tests)
  if [ ${#need[@]} -gt 0 ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "run.sh: installing ${need[*]}" >&2
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}") >/dev/null 2>&1 \
      || echo "run.sh: could not install ${need[*]}; continuing without" >&2
  fi
  echo "run.sh: building (release) ..." >&2
  (cd "$ROOT" && cargo build --release --quiet -p planner -p plant -p autopilot -p tools --bin planner --bin plant \
    --bin autopilot --bin plan-serve --bin flight-summary --bin latency-report --bin baseline-periodic --bin baseline-udp \
    --bin status-monitor --bin flight-report --bin stack-services --bin mavlink-bridge) \
    || { echo "run.sh: build failed" >&2; exit 1; }
fi
for b in planner plant autopilot flight-summary plan-serve stack-services $([ "$PLANT_KIND" = mavlink ] && echo mavlink-bridge); do
  [ -x "$BIN/$b" ] || { echo "run.sh: $BIN/$b missing (build with cargo build --release --bins)" >&2; exit 1; }
done
# A plan given to fly is read and checked (and its airframe count against --airframes) before
# anything starts: a bad one ends the run here with plan-serve's message and status 2.
if [ -n "$PLAN_FILE" ]; then
  [ "$SCENARIO_SET" = 0 ] || die "--scenario and --plan exclude each other (the plan is what flies)"
  PLAN_CHECK=("$BIN/plan-serve" --plan "$PLAN_FILE" --check)
  [ -n "$AIRFRAMES" ] && PLAN_CHECK+=(--airframes "$AIRFRAMES")
  if ! "${PLAN_CHECK[@]}" >/dev/null; then
    echo "run.sh: --plan '$PLAN_FILE' cannot be flown; nothing was started" >&2
    exit 2
  fi
fi

# The plant's and the autopilots' configuration files are read and checked before anything starts
# (a bad field ends the run here with the process's message naming file, field and value, status 2).
if [ -n "$PLANT_CONFIG" ]; then
  "$BIN/plant" --prefix check --airframes 1 ${RATE_HZ:+--rate-hz "$RATE_HZ"} --config "$PLANT_CONFIG" --check >/dev/null \
    || { echo "run.sh: --plant-config '$PLANT_CONFIG' cannot be used; nothing was started" >&2; exit 2; }
fi
if [ -n "$AP_CONFIG" ]; then
  "$BIN/autopilot" --airframe 0 --airframes 1 --config "$AP_CONFIG" --check >/dev/null \
    || { echo "run.sh: --ap-config '$AP_CONFIG' cannot be used; nothing was started" >&2; exit 2; }
fi

PIDS=()      # every process we started, by PID
NAMES=()
CORESOF=()
declare -A PEAK=() LAST=() EXIT=() STOPPED=()
STOPPING=0
INTERRUPTED=0
FINISHED=0
ANY_DIED=0
PLANT_PID=""
N=0

stop_all() {
  # SIGTERM to our processes that still run (marked as stopped by us), then SIGKILL to any that did not
  # stop within 5 s.
  local pid
  [ ${#PIDS[@]} -gt 0 ] || return 0
  for pid in "${PIDS[@]}"; do
    if kill -0 "$pid" 2>/dev/null; then STOPPED[$pid]=1; kill -TERM "$pid" 2>/dev/null || true; fi
  done
  for _ in $(seq 50); do
    local alive=0
    for pid in "${PIDS[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [ "$alive" = 0 ] && return 0
    sleep 0.1
  done
  for pid in "${PIDS[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
}

# Shell builtins only, no command substitution: this runs once a second while the flight does, and bash
# 5.2 can lose a trapped SIGINT that arrives while it waits for a command substitution's child (the
# trap does not run, the script goes on): a loop of `x="$(/bin/true)"` interrupted by a SIGINT to its
# process group exited 0 in 5 of 120 runs, the same loop on builtins in none of 140. The awk calls
# that were here let a Ctrl-C end the flight without the summary marked interrupted or exit 130.
sample_rss() {
  local i pid key val _
  for i in "${!PIDS[@]}"; do
    pid="${PIDS[$i]}"
    [ -r "/proc/$pid/status" ] || continue
    while read -r key val _; do
      case "$key" in
        VmHWM:) PEAK[$pid]="$val" ;;
        VmRSS:) LAST[$pid]="$val" ;;
      esac
    done 2>/dev/null <"/proc/$pid/status" || true
  done
  return 0
}

# pids.tsv: every process as it starts (name, pid), for whoever watches the run.
started() { PIDS+=("$1"); NAMES+=("$2"); CORESOF+=("$3"); printf '%s\t%s\n' "$2" "$1" >>"$OUT/pids.tsv"; }

start() { # name core cmd...
  local name="$1" core="$2"; shift 2
  "$@" >"$OUT/$name.log" 2>&1 {SAVED_IN}<&- {SAVED_OUT}>&- {SAVED_ERR}>&- &
  started "$!" "$name" "$core"
}

# How a process ended, from the shell's status: `exit N` or `killed by signal S (NAME)`.
how() {
  local st="$1"
  if [ "$st" -gt 128 ] && [ "$st" -lt 193 ]; then
    echo "killed by signal $((st - 128)) (SIG$(kill -l $((st - 128)) 2>/dev/null || echo '?'))"
  else
    echo "exit $st"
  fi
}

# Reaps every process, writes processes.tsv and left-behind.tsv, makes the report and the summary.
# Called once: at the end of the run, or from the signal handler.
finish_run() {
  [ "$FINISHED" = 1 ] && return 0
  FINISHED=1
  local pid i
  sample_rss
  stop_all
  for pid in "${PIDS[@]}"; do
    [ -n "${EXIT[$pid]:-}" ] && continue
    wait "$pid" 2>/dev/null && EXIT[$pid]=0 || EXIT[$pid]=$?
  done
  : >"$OUT/processes.tsv"
  for i in "${!PIDS[@]}"; do
    pid="${PIDS[$i]}"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "${NAMES[$i]}" "$pid" "${CORESOF[$i]}" "${PEAK[$pid]:-0}" "${LAST[$pid]:-0}" \
      "${EXIT[$pid]}" "${STOPPED[$pid]:-0}" >>"$OUT/processes.tsv"
    # A process that ended on its own with a failure, or was killed by someone else, is named.
    if [ "${EXIT[$pid]}" != 0 ] && [ "${STOPPED[$pid]:-0}" = 0 ]; then
      ANY_DIED=1
      echo "run.sh: ${NAMES[$i]} (pid $pid) died: $(how "${EXIT[$pid]}")" >&2
    fi
  done
  local left=0
  for pid in "${PIDS[@]}"; do kill -0 "$pid" 2>/dev/null && left=$((left + 1)); done
  # iceoryx2 services and nodes of this run still registered (found through iceoryx2's configuration).
  { printf 'processes\t%s\n' "$left"; "$BIN/stack-services" --prefix "$PREFIX"; } >"$OUT/left-behind.tsv" 2>/dev/null || true
  echo "run.sh: left behind: $left processes; $(grep services "$OUT/left-behind.tsv" | cut -f2) iceoryx2 services, $(grep nodes "$OUT/left-behind.tsv" | cut -f2) nodes of prefix $PREFIX" >&2
  if [ "$N" -ge 1 ] && [ -x "$BIN/flight-report" ]; then
    REPORT_ARGS=("$OUT" --airframes "$N")
    # Logs of a process that died (or of a run stopped early) end where it stopped: report what is there.
    [ "$INTERRUPTED" = 1 ] || [ "$ANY_DIED" = 1 ] || [ "${EXIT[${PLANT_PID:-x}]:-0}" != 0 ] && REPORT_ARGS+=(--allow-incomplete)
    "$BIN/flight-report" "${REPORT_ARGS[@]}" >"$OUT/flight-report.log" 2>&1 \
      || echo "run.sh: flight-report failed: $(tail -1 "$OUT/flight-report.log")" >&2
  fi
  SUMMARY_ARGS=(--run "$OUT")
  [ "$INTERRUPTED" = 1 ] && SUMMARY_ARGS+=(--interrupted)
  "$BIN/flight-summary" "${SUMMARY_ARGS[@]}" || echo "run.sh: flight-summary failed" >&2
}

# The script's own stdin, stdout and stderr, for the signal handler: bash runs a trap wherever the
# signal finds the script, inside a compound command's redirections too (sample_rss's loop reads a file
# with stderr to /dev/null), and the handler's messages and the summary must reach the user (a loop
# like sample_rss's, sent SIGTERM, lost the handler's stderr in 20 of 20 runs). The processes started in
# the background do not inherit them (a closed one is /dev/null by now, above).
exec {SAVED_IN}<&0 {SAVED_OUT}>&1 {SAVED_ERR}>&2
on_signal() {
  [ "$STOPPING" = 1 ] && return
  STOPPING=1
  exec <&"$SAVED_IN" >&"$SAVED_OUT" 2>&"$SAVED_ERR"
  INTERRUPTED=1
  echo "" >&2
  echo "run.sh: interrupted; stopping the ${#PIDS[@]} processes started by this run, then the summary" >&2
  finish_run
  exit 130
}
trap on_signal INT TERM
# Whatever ends this script (an error under set -e included) stops what it started.
trap 'stop_all' EXIT

# 0. Scenario.
if [ -n "$AIRFRAMES" ] && [ -z "$PLAN_FILE" ]; then
  SCENARIO="$OUT/scenario.toml"
  "$BIN/planner" gen --airframes "$AIRFRAMES" --seed 1 --out "$SCENARIO" || { echo "run.sh: planner gen failed" >&2; exit 1; }
fi
if [ -z "$PLAN_FILE" ]; then
  [ -f "$SCENARIO" ] || { echo "run.sh: scenario '$SCENARIO': no such file" >&2; exit 2; }
  cp "$SCENARIO" "$OUT/scenario.toml" 2>/dev/null || true
fi

# 1. Planner: solve, write plan.json, publish and serve (or serve a given plan).
if [ -n "$PLAN_FILE" ]; then
  cp "$PLAN_FILE" "$OUT/plan.json.tmp" && mv "$OUT/plan.json.tmp" "$OUT/plan.json"
  start planner "$CORE_A" taskset -c "$CORE_A" "$BIN/plan-serve" --plan "$OUT/plan.json" --prefix "$PREFIX"
  SCENARIO_NAME="$(basename "$PLAN_FILE")"
else
  echo "run.sh: solving $SCENARIO (run folder $OUT, service prefix $PREFIX)" >&2
  start planner "$CORE_A" taskset -c "$CORE_A" "$BIN/planner" solve --scenario "$SCENARIO" --flight \
    --out "$OUT/plan.json" --json --publish "$PREFIX"
  SCENARIO_NAME="$(basename "$SCENARIO")"
fi
PLANNER_PID="${PIDS[0]}"
while [ ! -s "$OUT/plan.json" ]; do
  if ! kill -0 "$PLANNER_PID" 2>/dev/null; then
    wait "$PLANNER_PID" && rc=0 || rc=$?
    cat "$OUT/planner.log" >&2
    # The planner's table: 2 bad input (the scenario), 1 solved without a plan or failed.
    echo "run.sh: no plan for $SCENARIO (planner exit status $rc); nothing else was started" >&2
    [ "$rc" = 2 ] && exit 2
    exit 1
  fi
  sleep 0.05
done
N="$(grep -o '"airframe": *[0-9]*' "$OUT/plan.json" | wc -l)"
[ "$N" -ge 1 ] || { stop_all; echo "run.sh: $OUT/plan.json holds no trajectory" >&2; exit 2; }
TF="$(grep -o '"tf_s": *[0-9.eE+-]*' "$OUT/plan.json" | head -1 | sed 's/.*: *//')"
VER_SW="$(git -C "$ROOT" describe --always --dirty 2>/dev/null || echo unknown)"

# 2. Plant and autopilots.
MODE=realtime; [ "$LOCKSTEP" = 1 ] && MODE=lockstep
PLANT_ARGS=(--prefix "$PREFIX" --airframes "$N" --mode "$MODE" --hover "$HOVER" --out "$OUT" --core "$CORE_A")
[ -n "$DURATION" ] && PLANT_ARGS+=(--duration "$DURATION")
[ -n "$PLANT_CONFIG" ] && PLANT_ARGS+=(--config "$PLANT_CONFIG")
[ "$WAKE" = event ] && PLANT_ARGS+=(--notify)
[ -n "$RATE_HZ" ] && PLANT_ARGS+=(--rate-hz "$RATE_HZ")
AP_EXTRA=()
[ -n "$AP_CONFIG" ] && AP_EXTRA+=(--config "$AP_CONFIG")
# Timer wake: the phase step between the airframes that share a core (autopilot --phase-step-us, default 80).
[ -n "$PHASE_STEP_US" ] && AP_EXTRA+=(--phase-step-us "$PHASE_STEP_US")
RT_ARGS=()
[ "$DMA_ZERO" = 1 ] && [ "$MODE" = realtime ] && RT_ARGS+=(--cpu-dma-latency-zero)
# The health monitor (heartbeats of every process; health.json at the end), not real time. It also
# shows the progress line on this script's standard error (fd 3).
if [ -x "$BIN/status-monitor" ]; then
  "$BIN/status-monitor" --prefix "$PREFIX" --airframes "$N" --out "$OUT" --progress /dev/fd/3 --tf-s "${TF:-0}" \
    3>&2 >"$OUT/monitor.log" 2>&1 {SAVED_IN}<&- {SAVED_OUT}>&- {SAVED_ERR}>&- &
  started "$!" monitor "$CORE_A"
fi
SIM_PID=""
if [ "$PLANT_KIND" = emulator ]; then
  start plant "$CORE_A" "$BIN/plant" "${PLANT_ARGS[@]}" ${RT_ARGS[@]+"${RT_ARGS[@]}"}
else
  # The bridge in the plant's place; the emulator's MAVLink mode (unless the simulator is yours) on the
  # other core, running a little longer than the bridge so the bridge ends the run.
  BRIDGE_ARGS=(--sim-host "${SIM_HOST:-127.0.0.1}")
  [ "$MAVLINK_STATE" = odometry ] && BRIDGE_ARGS+=(--odometry)
  if [ "$EXTERNAL_SIM" = 0 ]; then
    SIM_DURATION="$(awk -v t="${TF:-0}" -v d="${DURATION:-0}" 'BEGIN { x = (d > 0 ? d : t + 40) + 5; printf "%.3f", x }')"
    SIM_ARGS=(mavlink-sim --plan "$OUT/plan.json" --mode "$MODE" --base-port 0 --port-file "$OUT/mavlink-sim.port"
      --duration "$SIM_DURATION" --out "$OUT" --core "$CORE_B")
    [ "$MAVLINK_STATE" = odometry ] && SIM_ARGS+=(--odometry)
    [ -n "$PLANT_CONFIG" ] && SIM_ARGS+=(--config "$PLANT_CONFIG")
    [ -n "$RATE_HZ" ] && SIM_ARGS+=(--rate-hz "$RATE_HZ")
    start mavlink-sim "$CORE_B" "$BIN/plant" "${SIM_ARGS[@]}" ${RT_ARGS[@]+"${RT_ARGS[@]}"}
    SIM_PID="${PIDS[-1]}"
    while [ ! -s "$OUT/mavlink-sim.port" ]; do
      kill -0 "$SIM_PID" 2>/dev/null || { cat "$OUT/mavlink-sim.log" >&2; echo "run.sh: the emulator's MAVLink mode did not start" >&2; exit 1; }
      sleep 0.05
    done
    SIM_PORT_BASE="$(cat "$OUT/mavlink-sim.port")"
  fi
  BRIDGE_ARGS+=(--sim-port-base "${SIM_PORT_BASE:-4560}")
  start bridge "$CORE_A" "$BIN/mavlink-bridge" "${PLANT_ARGS[@]}" "${BRIDGE_ARGS[@]}" ${RT_ARGS[@]+"${RT_ARGS[@]}"}
fi
PLANT_PID="${PIDS[-1]}"
FIRST_AP=${#PIDS[@]}
for ((i = 0; i < N; i++)); do
  if [ "$NCORES" = 2 ] && [ $(((i + 1) % 2)) = 1 ]; then c="$CORE_B"; else c="$CORE_A"; fi
  start "ap$i" "$c" "$BIN/autopilot" --airframe "$i" --airframes "$N" --prefix "$PREFIX" --mode "$MODE" \
    --wake "$WAKE" --cores "$NCORES" --core "$c" --fifo-priority "$AP_PRIORITY" --out "$OUT" \
    --ver-sw "$VER_SW" --scenario "$SCENARIO_NAME" ${AP_EXTRA[@]+"${AP_EXTRA[@]}"} ${RT_ARGS[@]+"${RT_ARGS[@]}"}
done
# Real time: the plain-loop baseline also runs beside the flight, on the second core at the autopilots'
# priority, so one wake-up baseline shares the flight's window of host noise (the one after the flight
# does not). It ends on its own a second before the planned t_f (or --duration).
if [ "$MODE" = realtime ] && [ "$BASELINES" = 1 ] && [ -x "$BIN/baseline-periodic" ]; then
  IN_FLIGHT_S="$(awk -v t="${TF:-0}" -v d="${DURATION:-0}" \
    'BEGIN { x = t - 1; if (d > 0 && d - 1 < x) x = d - 1; if (x < 1) x = 1; printf "%d", x }')"
  start baseline-flight "$CORE_B" "$BIN/baseline-periodic" --duration "$IN_FLIGHT_S" --core "$CORE_B" \
    --priority "$AP_PRIORITY" --no-cyclictest --out "$OUT/baseline-periodic-in-flight.hlog" ${RT_ARGS[@]+"${RT_ARGS[@]}"}
fi
WHAT="plant pid $PLANT_PID"
[ "$PLANT_KIND" = mavlink ] && WHAT="MAVLink bridge pid $PLANT_PID${SIM_PID:+, simulator (plant mavlink-sim) pid $SIM_PID}"
echo "run.sh: flying $N airframes ($MODE, wake $WAKE); $WHAT; logs in $OUT" >&2

# Wait for the plant to end the run, sampling memory once a second.
while kill -0 "$PLANT_PID" 2>/dev/null; do sample_rss; sleep 1 & wait $! 2>/dev/null || true; done
wait "$PLANT_PID" && EXIT[$PLANT_PID]=0 || EXIT[$PLANT_PID]=$?
# Autopilots stop on the plant's last state (or find it gone); give them 5 s, then stop what is left.
for _ in $(seq 50); do
  alive=0
  for ((i = FIRST_AP; i < ${#PIDS[@]}; i++)); do
    [ "${NAMES[$i]}" = baseline-flight ] && continue
    kill -0 "${PIDS[$i]}" 2>/dev/null && alive=1
  done
  [ "$alive" = 0 ] && break
  sleep 0.1
done
# The emulator's MAVLink mode ends once the bridge has closed its links.
if [ -n "$SIM_PID" ]; then
  for _ in $(seq 50); do kill -0 "$SIM_PID" 2>/dev/null || break; sleep 0.1; done
fi

# 3. Latency: same-run baselines on the same cores, then the report (real time only, a whole run).
if [ "$MODE" = realtime ] && [ "${EXIT[$PLANT_PID]}" = 0 ]; then
  sample_rss
  for ((i = FIRST_AP; i < ${#PIDS[@]}; i++)); do
    [ "${NAMES[$i]}" = baseline-flight ] && { wait "${PIDS[$i]}" 2>/dev/null && EXIT[${PIDS[$i]}]=0 || EXIT[${PIDS[$i]}]=$?; }
  done
  if [ "$BASELINES" = 1 ]; then
    echo "run.sh: latency baselines (${BASELINE_S} s each) on cores $CORE_A/$CORE_B ..." >&2
    "$BIN/baseline-periodic" --duration "$BASELINE_S" --out "$OUT/baseline-periodic.hlog" --core "$CORE_B" \
      --priority "$AP_PRIORITY" ${RT_ARGS[@]+"${RT_ARGS[@]}"} >"$OUT/baseline-periodic.log" 2>&1 \
      || echo "run.sh: baseline-periodic failed (see its log)" >&2
    "$BIN/baseline-udp" --duration "$BASELINE_S" --out "$OUT/baseline-udp.hlog" --plant-core "$CORE_A" \
      --autopilot-core "$CORE_B" ${RT_ARGS[@]+"${RT_ARGS[@]}"} >"$OUT/baseline-udp.log" 2>&1 \
      || echo "run.sh: baseline-udp failed (see its log)" >&2
  fi
  if "$BIN/latency-report" "$OUT" >"$OUT/latency-report.txt" 2>&1; then
    grep -i -m1 'verdict' "$OUT/latency-report.txt" | sed 's/^[[:space:]]*//' >"$OUT/latency-verdict.txt" || true
    [ -s "$OUT/latency-verdict.txt" ] || echo "see latency-report.txt" >"$OUT/latency-verdict.txt"
  else
    echo "latency-report failed: $(tail -1 "$OUT/latency-report.txt")" >"$OUT/latency-verdict.txt"
  fi
  cat "$OUT/latency-report.txt"
elif [ "$MODE" = lockstep ]; then
  echo "not measured (lock-step run: timing is simulated)" >"$OUT/latency-verdict.txt"
else
  echo "not measured (the plant did not end its run)" >"$OUT/latency-verdict.txt"
fi

# 4. Report and summary.
finish_run
[ "${EXIT[$PLANT_PID]}" = 0 ] || { echo "run.sh: the plant $(how "${EXIT[$PLANT_PID]}")" >&2; exit 1; }
for ((i = FIRST_AP; i < ${#PIDS[@]}; i++)); do
  pid="${PIDS[$i]}"
  if [ "${EXIT[$pid]}" != 0 ] && [ "${STOPPED[$pid]:-0}" = 0 ]; then exit 1; fi
done
