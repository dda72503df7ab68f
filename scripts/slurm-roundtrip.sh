#!/usr/bin/env bash
# The Slurm round trip of issue 20, as .ci/run runs it: a real single-node Slurm
# (scripts/local-slurm.sh: munged, slurmctld, slurmd on localhost), a sharded eval submitted
# with `host-sim plan --slurm` (a job array and a dependent merge job), and the merged tables
# compared with an unsharded run's, byte for byte apart from the wall-time lines.
# If the daemons cannot start here, the same plan runs through its local runner
# (run-local.sh) and the script says FALLBACK with the reason.
#   HS=target/debug/host-sim bash scripts/slurm-roundtrip.sh
set -euo pipefail
cd "$(dirname "$0")/.."
HS=$(realpath "${HS:-target/debug/host-sim}")
W=$(mktemp -d /tmp/star-slurm-rt.XXXXXX)
SHARDS=${SHARDS:-4}
ARGS=(eval --robot anymal --eps-unit raw --episodes 4 --control-steps 50 --quiet)
export STAR_SLURM_DIR=$W/slurm
start=$(date +%s)

ok=0
cleanup() {
  bash scripts/local-slurm.sh stop >/dev/null 2>&1 || true
  if [ "$ok" = 1 ]; then rm -rf "$W" 2>/dev/null || true; else echo "kept $W for its logs" >&2; fi
}
trap cleanup EXIT

plan=(plan --shards "$SHARDS" --dir "$W/plan" --slurm --local)
mode=slurm
if ! command -v sbatch >/dev/null; then
  bash scripts/local-slurm.sh install >/dev/null || true
fi
if ! out=$(bash scripts/local-slurm.sh start 2>&1); then
  mode="FALLBACK (local srun-compatible runner): Slurm daemons did not start: $(echo "$out" | tail -n 3 | tr '\n' ' ')"
fi
if [ "$mode" = slurm ]; then
  export SLURM_CONF=$STAR_SLURM_DIR/slurm.conf
  out=$("$HS" "${plan[@]}" --submit -- "${ARGS[@]}" --out "$W/sharded")
  echo "$out"
  merge_id=$(echo "$out" | sed -n 's/^submitted; merge job \([0-9]*\).*/\1/p')
  [ -n "$merge_id" ] || { echo "plan --submit gave no merge job id" >&2; exit 1; }
  echo "submitted $SHARDS shards and merge job $merge_id"
  for _ in $(seq 240); do
    if [ -z "$(squeue -h -j "$merge_id" 2>/dev/null)" ]; then break; fi
    sleep 1
  done
  state=$(sacct -n -X -j "$merge_id" -o State 2>/dev/null | head -n1 | tr -d ' ' || true)
  if [ ! -f "$W/sharded/attacks_raw.md" ]; then
    echo "the merge job ($merge_id, ${state:-state unknown}) wrote no tables; logs:" >&2
    tail -n 20 "$W"/plan/logs/*.log >&2 || true
    exit 1
  fi
else
  "$HS" "${plan[@]}" -- "${ARGS[@]}" --out "$W/sharded"
  bash "$W/plan/run-local.sh"
fi
sharded_s=$(( $(date +%s) - start ))
"$HS" "${ARGS[@]}" --out "$W/unsharded"
timing='wall|threads|per_s'
for f in "$W"/unsharded/*; do
  b=$(basename "$f")
  if ! diff <(grep -Ev "$timing" "$f") <(grep -Ev "$timing" "$W/sharded/$b") >/dev/null; then
    echo "$b: the merged shards differ from the unsharded eval" >&2
    diff "$f" "$W/sharded/$b" | head -n 20 >&2
    exit 1
  fi
done
ok=1
echo "slurm round trip: $SHARDS shards via $mode, merged tables equal the unsharded eval's ($sharded_s s for plan, shards and merge)"
