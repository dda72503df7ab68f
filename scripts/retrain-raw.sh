#!/usr/bin/env bash
# The raw-unit artifacts of issue 13, in order: both robots' STAR masks (the shipped recipes:
# ANYmal 300 iterations, Aliengo 200, seed 1), then the STAR adversarial training of each
# shipped victim under its new mask (50 iterations, warm-up 5, seed 1) and the clean
# fine-tuning control (warm-up 50). Each step is one host-sim command (the manifests record
# it); outputs go to target/raw/. Usage: scripts/retrain-raw.sh [host-sim binary]
set -euo pipefail
cd "$(dirname "$0")/.."
B=${1:-target/debug/host-sim}
O=target/raw
mkdir -p "$O"
"$B" train-star --robot anymal --iterations 300 --seed 1 --eps-unit raw --out "$O/star-anymal" --quiet
"$B" train-star --robot aliengo --iterations 200 --seed 1 --eps-unit raw --out "$O/star-aliengo" --quiet
for r in anymal aliengo; do
  "$B" defend --robot "$r" --iterations 50 --warmup 5 --seed 1 --eps-unit raw \
    --mask "$O/star-$r/mask.img" --out "$O/defend-$r" --quiet
done
for r in anymal aliengo; do
  "$B" defend --robot "$r" --iterations 50 --warmup 50 --seed 1 --eps-unit raw \
    --mask "$O/star-$r/mask.img" --out "$O/defend-control-$r" --quiet
done
echo "all done"
