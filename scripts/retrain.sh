#!/usr/bin/env bash
# Every shipped trained artifact, in dependency order, with the recipes the manifests record:
#   victims  train-victim (PPO, seed 1, 80 iterations each), on the
#            dc-motor plant through the firmware controller;
#   masks    train-star against each victim in raw units (mask.img: 2000 iterations, GAE lambda
#            0.95, the paper's other settings; issue 34) and in normalised units
#            (mask_normalised.img: ANYmal 300, Aliengo 200 iterations, lambda 1, as shipped), seed 1;
#   heads    train-adversary against each victim, raw units, seed 1: the optimal attack
#            (ANYmal 3430, Aliengo 2270 iterations) and PA-AD (ANYmal 2260, Aliengo 2000), the
#            shipped counts (a run resumed in parts ends on the bits of one uninterrupted run);
#   defense  STAR adversarial training from each victim's checkpoint (50 iterations, warm-up
#            5, seed 1, raw units, the raw mask), the clean fine-tuning control (warm-up 50)
#            and SA-PPO (--method sa-ppo, the same iterations and warm-up);
#   adaptive every learned attack retrained against each defended victim
#            (scripts/train-adaptive.sh: heads and masks 100 iterations from the shipped ones).
# Outputs go to target/retrain/<stage>-<robot>/; copy them into robots/<robot>/ as the
# manifests say. Usage: scripts/retrain.sh [victims|masks|masks-normalised|heads|defense|adaptive|all] [host-sim binary]
# Each stage reads the robots/ artifacts of the stage before it, so ship a stage before the
# next. Two trainings run at once, one thread each (the 2-core machine this was made on).
set -euo pipefail
cd "$(dirname "$0")/.."
STAGE=${1:-all}
B=${2:-target/release/host-sim}
O=target/retrain
mkdir -p "$O"
both() { "$@" anymal & local a=$!; "$@" aliengo & local b=$!; wait "$a" && wait "$b"; }
iters() { case "$1:$2" in victim:*) echo 80 ;; star:anymal) echo 300 ;; star:aliengo) echo 200 ;; star-raw:*) echo 2000 ;;
  optimal:anymal) echo 3430 ;; optimal:aliengo) echo 2270 ;; pa-ad:anymal) echo 2260 ;; pa-ad:aliengo) echo 2000 ;; esac; }

victim() {
  "$B" train-victim --robot "$1" --iterations "$(iters victim "$1")" --seed 1 --threads 1 \
    --out "$O/victim-$1" --quiet
}
# The raw-unit masks (issue 34): 2000 iterations with GAE lambda 0.95; resumable with
# RESUME=1 (continues target/retrain/star-raw-<robot>/checkpoint.bin exactly).
mask_raw() {
  local r=$1 out="$O/star-raw-$1"
  if [ "${RESUME:-0}" = 1 ] && [ -f "$out/checkpoint.bin" ]; then
    "$B" train-star --robot "$r" --iterations "$(iters star-raw "$r")" --resume "$out/checkpoint.bin" \
      --threads 1 --checkpoint-every 10 --out "$out" --quiet
  else
    "$B" train-star --robot "$r" --iterations "$(iters star-raw "$r")" --seed 1 --eps-unit raw --lambda 0.95 \
      --threads 1 --checkpoint-every 10 --out "$out" --quiet
  fi
}
mask_normalised() {
  local r=$1
  "$B" train-star --robot "$r" --iterations "$(iters star "$r")" --seed 1 --eps-unit normalised --lambda 1 \
    --threads 1 --out "$O/star-normalised-$r" --quiet
}
masks() { both mask_raw; }
head() {
  local kind=$1 r=$2
  "$B" train-adversary --kind "$kind" --robot "$r" --iterations "$(iters "$kind" "$r")" --seed 1 --eps-unit raw \
    --threads 1 --checkpoint-every 10 --out "$O/adv-$kind-$r" --quiet
}
heads() { both head optimal; both head pa-ad; }
adaptive() { both adaptive_one; }
adaptive_one() { scripts/train-adaptive.sh "$B" "$1" 100 100 "$O/adaptive"; }
masks_normalised() { both mask_normalised; }
defense() {
  "$B" defend --robot "$1" --iterations 50 --warmup 5 --seed 1 --eps-unit raw \
    --mask "robots/$1/mask.img" --threads 1 --out "$O/defend-$1" --quiet
}
sappo() {
  "$B" defend --robot "$1" --method sa-ppo --iterations 50 --warmup 5 --seed 1 --eps-unit raw \
    --mask "robots/$1/mask.img" --threads 1 --out "$O/sappo-$1" --quiet
}
control() {
  "$B" defend --robot "$1" --iterations 50 --warmup 50 --seed 1 --eps-unit raw \
    --mask "robots/$1/mask.img" --threads 1 --out "$O/defend-control-$1" --quiet
}

case "$STAGE" in
  victims) both victim ;;
  masks) masks ;;
  masks-normalised) masks_normalised ;;
  heads) heads ;;
  defense) both defense; both control; both sappo ;;
  adaptive) adaptive ;;
  all) both victim; masks; masks_normalised; heads; both defense; both control; both sappo; adaptive ;;
  *) echo "usage: $0 [victims|masks|masks-normalised|heads|defense|adaptive|all] [host-sim binary]" >&2; exit 2 ;;
esac
echo "$STAGE: done"
