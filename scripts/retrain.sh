#!/usr/bin/env bash
# Every shipped trained artifact, in dependency order, with the recipes the manifests record:
#   victims  train-victim (PPO, seed 1, 80 iterations each), on the
#            dc-motor plant through the firmware controller;
#   masks    train-star against each victim, in raw units (the shipped mask.img: ANYmal 300
#            iterations, Aliengo 200) and in normalised units (mask_normalised.img, same
#            counts), seed 1;
#   defense  STAR adversarial training from each victim's checkpoint (50 iterations, warm-up
#            5, seed 1, raw units, the raw mask) and the clean fine-tuning control (warm-up 50).
# Outputs go to target/retrain/<stage>-<robot>/; copy them into robots/<robot>/ as the
# manifests say. Usage: scripts/retrain.sh [victims|masks|defense|all] [host-sim binary]
# Each stage reads the robots/ artifacts of the stage before it, so ship a stage before the
# next. Two trainings run at once, one thread each (the 2-core machine this was made on).
set -euo pipefail
cd "$(dirname "$0")/.."
STAGE=${1:-all}
B=${2:-target/release/host-sim}
O=target/retrain
mkdir -p "$O"
both() { "$@" anymal & local a=$!; "$@" aliengo & local b=$!; wait "$a" && wait "$b"; }
iters() { case "$1:$2" in victim:*) echo 80 ;; star:anymal) echo 300 ;; star:aliengo) echo 200 ;; esac; }

victim() {
  "$B" train-victim --robot "$1" --iterations "$(iters victim "$1")" --seed 1 --threads 1 \
    --out "$O/victim-$1" --quiet
}
mask() {
  local unit=$1 r=$2
  "$B" train-star --robot "$r" --iterations "$(iters star "$r")" --seed 1 --eps-unit "$unit" \
    --threads 1 --out "$O/star-$unit-$r" --quiet
}
# Two chains of equal length (300 + 200 iterations), one per core.
masks() {
  (mask raw anymal && mask normalised aliengo) & local a=$!
  (mask raw aliengo && mask normalised anymal) & local b=$!
  wait "$a" && wait "$b"
}
defense() {
  "$B" defend --robot "$1" --iterations 50 --warmup 5 --seed 1 --eps-unit raw \
    --mask "robots/$1/mask.img" --threads 1 --out "$O/defend-$1" --quiet
}
control() {
  "$B" defend --robot "$1" --iterations 50 --warmup 50 --seed 1 --eps-unit raw \
    --mask "robots/$1/mask.img" --threads 1 --out "$O/defend-control-$1" --quiet
}

case "$STAGE" in
  victims) both victim ;;
  masks) masks ;;
  defense) both defense; both control ;;
  all) both victim; masks; both defense; both control ;;
  *) echo "usage: $0 [victims|masks|defense|all] [host-sim binary]" >&2; exit 2 ;;
esac
echo "$STAGE: done"
