#!/usr/bin/env bash
# rapier (host-sim) against MuJoCo on the same robots, alternately on one pinned core:
# ROUNDS rounds of [rapier, MuJoCo] per robot, each STEPS standing steps at 400 Hz with the
# same PD law; prints each round's rates and the ratio rapier / MuJoCo (median, min-max).
# MuJoCo is optional (pip install mujoco): without it the peer is skipped with a message.
# Usage: benches/peer/run.sh [ROUNDS] [STEPS] [CORE]
set -euo pipefail
cd "$(dirname "$0")/../.."
ROUNDS=${1:-5}
STEPS=${2:-20000}
CORE=${3:-0}
if ! python3 -c "import mujoco" 2>/dev/null; then
  echo "mujoco not installed (pip install mujoco): peer comparison skipped"
  exit 0
fi
cargo build --release --locked -q -p host-sim --example physics_rate
bin=target/release/examples/physics_rate
for robot in anymal aliengo; do
  ratios=()
  for _ in $(seq "$ROUNDS"); do
    r=$(taskset -c "$CORE" "$bin" "$robot" "$STEPS" | awk '{print $3}')
    m=$(taskset -c "$CORE" python3 benches/peer/mujoco_peer.py --robot "$robot" --steps "$STEPS" | awk '{print $3}')
    ratios+=("$(python3 -c "print(f'{$r / $m:.3f}')")")
    echo "$robot: rapier $r, mujoco $m steps/s"
  done
  python3 - "$robot" "${ratios[@]}" <<'PY'
import statistics, sys
robot, rs = sys.argv[1], [float(x) for x in sys.argv[2:]]
print(f"{robot}: rapier / MuJoCo = {statistics.median(rs):.2f} (min {min(rs):.2f}, max {max(rs):.2f}, {len(rs)} rounds)")
PY
done
