#!/usr/bin/env bash
# Fuzzes the firmware and the host's file readers for a fixed time per target and prints how
# many cases each ran:
#   bash scripts/fuzz.sh [seconds-per-target]      (default 60)
#
# Targets, in two cargo-fuzz workspaces:
# - firmware/fuzz (bodies in firmware/fuzz/targets.rs): image_parse, frame_decoder, messages,
#   session;
# - host-sim/fuzz (bodies in host-sim/fuzz/targets.rs): urdf (parse, then build the model),
#   partial (a shard partial read and merged), plan (a plan.json read with the command
#   line's check of its command). cargo-fuzz + libFuzzer with AddressSanitizer, overflow
# checks and debug assertions on, on the stable toolchain (RUSTC_BOOTSTRAP=1 lets stable
# take cargo-fuzz's -Z flags; no nightly needed). Installs cargo-fuzz from crates.io if it
# is missing (about 2.5 min on 2 cores; the first fuzz build, libFuzzer included, about 4).
#
# Each target starts from its committed corpus (<workspace>/corpus/<target>/, read only)
# and writes what it finds to a scratch folder, so the committed corpus stays small. A crash,
# a failed property, a leak or a hang (> 10 s on one input) stops that target, its input is
# saved under <workspace>/artifacts/<target>/, the log tail is printed, and the script exits
# nonzero after the other targets have run. Add a crash's input to the corpus once it is
# fixed: `cargo test -p star-firmware --test fuzz_corpus` and
# `cargo test -p host-sim --test fuzz_corpus` replay the corpora every run.
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-60}"
case "$secs" in
  '' | *[!0-9]*) echo "usage: $0 [seconds-per-target]" >&2; exit 2 ;;
esac
CARGO_FUZZ_VERSION=0.13.2

if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "installing cargo-fuzz $CARGO_FUZZ_VERSION from crates.io"
  t0=$(date +%s)
  cargo install cargo-fuzz --version "$CARGO_FUZZ_VERSION" --locked
  echo "cargo-fuzz installed in $(( $(date +%s) - t0 )) s"
fi

export RUSTC_BOOTSTRAP=1
root="$PWD"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
failed=()
declare -A cases
all=()

# fuzz_workspace DIR TARGET...: builds DIR's targets, then runs each for $secs.
fuzz_workspace() {
  local dir="$1"
  shift
  cd "$root/$dir"
  local t0
  t0=$(date +%s)
  cargo fuzz build --debug-assertions
  echo "$dir: fuzz targets built in $(( $(date +%s) - t0 )) s"
  for t in "$@"; do
    all+=("$t")
    mkdir -p "$scratch/$t" "artifacts/$t"
    local log="$scratch/$t.log" rc
    echo "== $t: ${secs} s"
    set +e
    cargo fuzz run --debug-assertions "$t" "$scratch/$t" "corpus/$t" -- \
      -max_total_time="$secs" -timeout=10 -print_final_stats=1 >"$log" 2>&1
    rc=$?
    set -e
    cases[$t]="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)"
    if [ "$rc" -ne 0 ]; then
      failed+=("$t")
      echo "!! $t FAILED (exit $rc); input saved under $dir/artifacts/$t/; log tail:"
      grep -v '^#[0-9]' "$log" | tail -n 40
    fi
  done
}

fuzz_workspace firmware/fuzz image_parse frame_decoder messages session
fuzz_workspace host-sim/fuzz urdf partial plan

echo
printf '%-14s %12s %8s\n' target cases status
for t in "${all[@]}"; do
  status=ok
  for f in "${failed[@]:-}"; do [ "$f" = "$t" ] && status=CRASH; done
  printf '%-14s %12s %8s\n' "$t" "${cases[$t]:-?}" "$status"
done
if [ ${#failed[@]} -ne 0 ]; then
  echo "fuzzing found a failure in: ${failed[*]}" >&2
  exit 1
fi
echo "no crash in ${#all[@]} targets x ${secs} s"
