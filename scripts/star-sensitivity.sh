#!/usr/bin/env bash
# The STAR mask trainer's sensitivity (issue 34): ANYmal, raw units, seed 1, 200 iterations per
# setting, one setting changed at a time from the paper's (lr 3e-4, alpha 2e-4, lambda 1):
# lr 1e-4 and 1e-3, alpha 0 and 2e-3, GAE lambda 0.95. Two trainings at once, one thread each.
# Usage: scripts/star-sensitivity.sh [host-sim binary] [names...]; outputs in
# target/sensitivity/<name>/ (train-star's files). The paper's setting itself is the first 200
# iterations of the shipped run when that was trained with these settings, else run 'paper'.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${1:-target/release/host-sim}
shift || true
O=target/sensitivity
mkdir -p "$O"
flags() {
  case "$1" in
    paper) echo "" ;;
    lr1e-4) echo "--lr 1e-4" ;;
    lr1e-3) echo "--lr 1e-3" ;;
    alpha0) echo "--alpha 0" ;;
    alpha2e-3) echo "--alpha 2e-3" ;;
    lambda0.95) echo "--lambda 0.95" ;;
    *) echo "unknown setting $1" >&2; exit 2 ;;
  esac
}
one() {
  # shellcheck disable=SC2046
  "$B" train-star --robot anymal --iterations 200 --seed 1 --eps-unit raw --threads 1 \
    $(flags "$1") --out "$O/$1" --quiet > "$O/$1.log" 2>&1
}
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(lambda0.95 lr1e-3 alpha0 alpha2e-3 lr1e-4)
for ((i = 0; i < ${#names[@]}; i += 2)); do
  one "${names[i]}" & a=$!
  if [ $((i + 1)) -lt ${#names[@]} ]; then one "${names[i + 1]}" & b=$!; wait "$b"; fi
  wait "$a"
done
echo "sensitivity: done (${names[*]})"
