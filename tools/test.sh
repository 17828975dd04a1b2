#!/usr/bin/env bash
# Runs every test of the workspace, after installing what the tests need.
# Usage: tools/test.sh [extra cargo test args]
set -euo pipefail
cd "$(dirname "$0")/.."

# Test peers from Debian (cyclictest is used by the latency baseline when present). Installed only if
# missing and only when we can (root, apt available); tests that use them fall back without them.
need=()
command -v cyclictest >/dev/null 2>&1 || need+=(rt-tests)
# latency-report draws its PNG with plotters' ttf backend: fontconfig to build, a font to draw.
dpkg -s libfontconfig1-dev fonts-dejavu-core >/dev/null 2>&1 || need+=(libfontconfig1-dev fonts-dejavu-core)
if [ ${#need[@]} -gt 0 ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "tools/test.sh: installing ${need[*]}" >&2
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}") >/dev/null 2>&1 \
    || echo "tools/test.sh: could not install ${need[*]}; continuing without" >&2
fi

# Independent test peers from PyPI: pyulog (PX4's ULog reader) reads the flight logs, pymavlink plays
# the simulator and the flight controller of PX4's MAVLink interface. Installed if missing; a failed
# install stops here with the reason (the tests would fail on it anyway, later and less clearly).
for peer in pyulog pymavlink; do
  if ! python3 -c "import $peer" >/dev/null 2>&1; then
    echo "tools/test.sh: installing $peer (pip)" >&2
    python3 -m pip install -q "$peer" >/dev/null 2>&1 || {
      echo "tools/test.sh: could not install $peer with pip (python3 -m pip install $peer); its tests need it" >&2
      exit 1
    }
  fi
done

# Style and lints first: a formatting slip or a clippy warning fails CI like a failing test.
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --release -- -D warnings

# The math libraries (the model, the control laws, plans and trajectories) build without the runtime:
# no iceoryx2, clap, crossbeam or mavlink in their dependency tree (features `runtime`, `ipc` off).
cargo check --release -q -p plant -p autopilot -p ipc-types --no-default-features --lib
for c in plant autopilot ipc-types; do
  extra="$(cargo tree -p "$c" --no-default-features -e normal --prefix none | awk '{print $1}' | sort -u \
    | grep -E '^(iceoryx2|clap|crossbeam|mavlink)$' || true)"
  [ -z "$extra" ] || { echo "tools/test.sh: $c without its runtime features still depends on: $extra" >&2; exit 1; }
done

# The end-to-end tests (tests/) start the stack's real binaries from the same target folder.
cargo build --workspace --release --bins

# Every test except the end-to-end ones, in parallel; then the end-to-end tests one at a time: each
# starts a dozen processes, and four flights at once on two cores starved an autopilot's start-up
# (its commands never reached the plant in one clean-clone run; see the issue note).
cargo test --workspace --release --exclude e2e-tests "$@"
# Selected by target name within the workspace rather than with `-p e2e-tests`: the features the
# workspace resolves are then the ones the binaries were built with, so nothing is built again (with
# `-p` a clean clone rebuilt nalgebra and our crates for two minutes).
e2e=()
for f in tests/tests/*.rs; do e2e+=(--test "$(basename "$f" .rs)"); done
exec cargo test --release --workspace "${e2e[@]}" "$@" -- --test-threads=1
