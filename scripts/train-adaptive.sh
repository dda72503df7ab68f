#!/usr/bin/env bash
# Retrains every learned attack against each shipped defended victim of ROBOT: the adaptive
# rows of the defense tables (host-sim defend-eval reads `<defended stem>-adaptive/` beside
# each defended image). For each of robots/ROBOT/defended.img (STAR adversarial training),
# training/defense-sa-ppo/defended.img (SA-PPO) and training/defense-control/defended.img
# (the clean control):
#   - critic.img: the defended victim's own value network (export-critic of its defense
#     checkpoint, which fine-tuned the critic beside the actor);
#   - optimal.img, pa-ad.img: the shipped heads (robots/ROBOT/training/<kind>_checkpoint.bin)
#     adapted to the defended victim for HEAD_ITERATIONS (train-adversary --adapt-from);
#   - mask.img: the shipped STAR mask (training/star_checkpoint.bin) adapted for
#     MASK_ITERATIONS (train-star --adapt-from).
# Each network keeps its trainer's manifest (the exact command, threads, machine load) as
# <name>.manifest.json, and its curve as <name>_curve.csv. Nothing shipped is overwritten
# but the adaptive folders themselves; trainer outputs go to WORK.
# Usage: scripts/train-adaptive.sh HOST_SIM ROBOT HEAD_ITERATIONS MASK_ITERATIONS WORK [THREADS]
set -euo pipefail
[ $# -ge 5 ] || { sed -n 2,17p "$0"; exit 2; }
hs=$1 robot=$2 head_its=$3 mask_its=$4 work=$5 threads=${6:-1}
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
r=robots/$robot
declare -A checkpoint=(
  ["$r/defended.img"]="$r/training/defended_checkpoint.bin"
  ["$r/training/defense-sa-ppo/defended.img"]="$r/training/defense-sa-ppo/checkpoint.bin"
  ["$r/training/defense-control/defended.img"]="$r/training/defense-control/checkpoint.bin"
)
for defended in "$r/defended.img" "$r/training/defense-sa-ppo/defended.img" "$r/training/defense-control/defended.img"; do
  [ -f "$defended" ] || { echo "skip $defended: not shipped"; continue; }
  out=${defended%.img}-adaptive
  tag=$(echo "${defended#robots/}" | tr '/.' '--')
  mkdir -p "$out" "$work"
  echo "== $defended -> $out"
  "$hs" export-critic --robot "$robot" --checkpoint "${checkpoint[$defended]}" --victim "$defended" \
    --out "$out/critic.img"
  for kind in optimal pa-ad; do
    w=$work/$tag-$kind
    "$hs" train-adversary --robot "$robot" --victim "$defended" \
      --adapt-from "$r/training/${kind}_checkpoint.bin" --iterations "$head_its" \
      --threads "$threads" --checkpoint-every 10 --out "$w" --quiet
    cp "$w/$kind.img" "$out/$kind.img"
    cp "$w/manifest.json" "$out/$kind.manifest.json"
    cp "$w/curve.csv" "$out/${kind}_curve.csv"
  done
  w=$work/$tag-star
  "$hs" train-star --robot "$robot" --victim "$defended" \
    --adapt-from "$r/training/star_checkpoint.bin" --iterations "$mask_its" \
    --threads "$threads" --checkpoint-every 10 --out "$w" --quiet
  cp "$w/mask.img" "$out/mask.img"
  cp "$w/manifest.json" "$out/mask.manifest.json"
  cp "$w/curve.csv" "$out/star_curve.csv"
done
