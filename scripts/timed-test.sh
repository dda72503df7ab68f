#!/usr/bin/env bash
# cargo's test runner in scripts/test.sh (`--config target.'cfg(all())'.runner`): runs one
# test binary with its arguments, unchanged, and appends its wall time to $STAR_TEST_TIMES
# as "SECONDS PHASE BINARY" (the binary's name without cargo's hash).
bin="$1"
shift
t0=$(date +%s%N)
set +e
"$bin" "$@"
rc=$?
if [ -n "${STAR_TEST_TIMES:-}" ]; then
  name="$(basename "$bin")"
  ms=$(( ($(date +%s%N) - t0) / 1000000 ))
  echo "$ms ${STAR_TEST_PHASE:-test} ${name%-*}" | awk '{ printf "%.1f %s %s\n", $1 / 1000, $2, $3 }' >>"$STAR_TEST_TIMES"
fi
exit "$rc"
