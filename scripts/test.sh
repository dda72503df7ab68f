#!/usr/bin/env bash
# The test suite, in two tiers:
#
#   bash scripts/test.sh [CARGO-TEST-ARGS...]           the full run (the README's)
#   bash scripts/test.sh --quick [CARGO-TEST-ARGS...]   no cross builds, no QEMU
#
# The full run installs the cross toolchain and QEMU if missing (Debian packages), then runs
# every test, then the Cortex-M tests (MCU parity and cost, processor-in-the-loop), which are
# #[ignore]d in a plain `cargo test` ("needs the Cortex-M toolchain") and run here with
# --ignored, where a missing tool fails them instead of skipping; last, the PIL link's
# Python client (benches/peer/firmware_link.py) in a checked session with `host-sim serve`.
#
# Both tiers install Debian's chromium if missing (the report page's browser test).
#
# --quick runs all of that except what needs the cross toolchain or QEMU: no
# install-cross.sh, no --ignored MCU and PIL tests (the Python client's check still runs,
# with `host-sim serve`, when python3 is installed). About 3 minutes on 2 cores with a warm
# build.
#
# Other arguments go to the first `cargo test` (the workspace's tests), as before. Both
# tiers end with the wall time of the slowest test binaries (each binary timed by
# scripts/timed-test.sh, cargo's test runner here) and of the Python client's check, and name
# the tests libtest saw running for over 60 seconds.
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
args=()
for a in "$@"; do
  if [ "$a" = "--quick" ]; then quick=1; else args+=("$a"); fi
done

t_start=$(date +%s)
times="$(mktemp)"
log="$(mktemp)"
trap 'summary; rm -f "$times" "$log"' EXIT
export STAR_TEST_TIMES="$times"
runner=(--config "target.'cfg(all())'.runner = ['bash', '$PWD/scripts/timed-test.sh']")

# `cargo test` with the timing runner, its output kept for the summary; `phase` labels the
# binaries' times.
timed_cargo_test() {
  local phase="$1"
  shift
  STAR_TEST_PHASE="$phase" cargo test "${runner[@]}" "$@" 2>&1 | tee -a "$log"
}

summary() {
  echo
  echo "== slowest test binaries (wall s; whole run $(( $(date +%s) - t_start )) s)"
  sort -rn "$times" | head -n 12 | awk '{ printf "%8.1f  %s\n", $1, substr($0, index($0, $2)) }'
  if grep -q "has been running for over 60 seconds" "$log"; then
    echo "tests libtest saw running for over 60 s:"
    grep -o "test .* has been running for over 60 seconds" "$log" | sed 's/^test /  /; s/ has been.*//' | sort -u
  fi
}

if [ "$quick" -eq 0 ]; then
  bash scripts/install-cross.sh
fi
# The export script's tests (host-sim/tests/act.rs) run python3 with numpy.
if command -v python3 >/dev/null && ! python3 -c 'import numpy' 2>/dev/null; then
  python3 -m pip install --quiet numpy || { apt-get update -qq && apt-get install -y -qq python3-numpy; }
fi
# The report page's browser test (host-sim/tests/report_page.rs) runs Debian's chromium
# headless, in both tiers; it fails, naming the package, when chromium is missing.
if [ ! -x /usr/bin/chromium ] && [ -z "${STAR_CHROMIUM:-}" ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -q && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends chromium
fi
timed_cargo_test workspace --workspace --locked ${args[@]+"${args[@]}"}
if [ "$quick" -eq 0 ]; then
  # --workspace (the tests exist in integration-tests only) keeps the first run's feature set,
  # so nothing is rebuilt for these two (with -p the dependencies' features differ).
  timed_cargo_test cortex-m --workspace --locked --test mcu_parity --test pil -- --ignored
fi
# host-sim itself, in the dev profile: the tests above built it, unless they were filtered;
# `test --no-run` keeps their feature set, so this rebuilds nothing after a full run.
cargo test --workspace --locked -q --no-run
if [ "$quick" -eq 1 ] && ! command -v python3 >/dev/null; then
  echo "WARNING: python3 is not installed: the PIL link's Python client was not checked (the full run installs it)"
else
  t0=$(date +%s%N)
  python3 benches/peer/firmware_link.py --smoke "${CARGO_TARGET_DIR:-target}/debug/host-sim"
  echo "$(( ($(date +%s%N) - t0) / 1000000 ))" | awk '{ printf "%.1f python firmware_link.py --smoke\n", $1 / 1000 }' >>"$times"
fi
