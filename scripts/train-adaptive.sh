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
# adapt TRAINER STEM IMAGE ITERATIONS: continues robots/ROBOT/training/STEM_checkpoint.bin
# against $defended into $work, then copies IMAGE.img, its manifest and STEM_curve.csv to $out.
adapt() {
  local trainer=$1 stem=$2 image=$3 its=$4 w=$work/$tag-$2
  "$hs" "$trainer" --robot "$robot" --victim "$defended" \
    --adapt-from "$r/training/${stem}_checkpoint.bin" --iterations "$its" \
    --threads "$threads" --checkpoint-every 10 --out "$w" --quiet
  cp "$w/$image.img" "$out/$image.img"
  cp "$w/manifest.json" "$out/$image.manifest.json"
  cp "$w/curve.csv" "$out/${stem}_curve.csv"
}
for defended in "$r/defended.img" "$r/training/defense-sa-ppo/defended.img" "$r/training/defense-control/defended.img"; do
  [ -f "$defended" ] || { echo "skip $defended: not shipped"; continue; }
  out=${defended%.img}-adaptive
  tag=$(echo "${defended#robots/}" | tr '/.' '--')
  mkdir -p "$out" "$work"
  echo "== $defended -> $out"
  "$hs" export-critic --robot "$robot" --checkpoint "${checkpoint[$defended]}" --victim "$defended" \
    --out "$out/critic.img"
  adapt train-adversary optimal optimal "$head_its"
  adapt train-adversary pa-ad pa-ad "$head_its"
  adapt train-star star mask "$mask_its"
done
