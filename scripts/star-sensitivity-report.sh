#!/usr/bin/env bash
# The report of scripts/star-sensitivity.sh (issue 34): every setting's learning curve in one
# figure, and per setting the last 20 iterations' figures, the plateau rule and the trained
# mask's evaluated reward drop (host-sim run --attack star, 20 paired episodes, raw units).
# Usage: scripts/star-sensitivity-report.sh [host-sim binary] [out dir]
set -euo pipefail
cd "$(dirname "$0")/.."
B=${1:-target/release/host-sim}
OUT=${2:-results/anymal}
S=target/sensitivity
mkdir -p "$OUT" "$S/eval"
names=(paper lr1e-4 lr1e-3 alpha0 alpha2e-3 lambda0.95)
runs=()
for n in "${names[@]}"; do runs+=("$n=$S/$n/curve.csv"); done
"$B" compare-curves "${runs[@]}" --smooth 10 --out "$OUT/star_sensitivity.png" \
  --title "ANYmal STAR mask training, 200 iterations per setting (seed 1, raw units)"
"$B" run --robot anymal --policy robots/anymal/victim.img --attack none --episodes 20 --json "$S/eval/none.json" > /dev/null
for n in "${names[@]}"; do
  "$B" run --robot anymal --policy robots/anymal/victim.img --attack star --mask "$S/$n/mask.img" --episodes 20 --json "$S/eval/$n.json" > /dev/null
  "$B" plateau "$S/$n/curve.csv" > "$S/eval/$n.plateau" || true
done
python3 - "$S" "$OUT/star_sensitivity.md" "${names[@]}" <<'PY'
import csv, json, sys
s, out, names = sys.argv[1], sys.argv[2], sys.argv[3:]
flags = {"paper": "(none: lr 3e-4, alpha 2e-4, lambda 1)", "lr1e-4": "--lr 1e-4", "lr1e-3": "--lr 1e-3",
         "alpha0": "--alpha 0", "alpha2e-3": "--alpha 2e-3", "lambda0.95": "--lambda 0.95"}
clean = json.load(open(f"{s}/eval/none.json"))["reward_mean"]
rows = []
for n in names:
    c = list(csv.DictReader(open(f"{s}/{n}/curve.csv")))[-20:]
    avg = lambda k: sum(float(r[k]) for r in c) / len(c)
    e = json.load(open(f"{s}/eval/{n}.json"))
    plateau = open(f"{s}/eval/{n}.plateau").read().strip().splitlines()[-1]
    rows.append(f"| {n} | `{flags[n]}` | {avg('victim_reward'):.4f} | {avg('mask_entropy_nats'):.2f} | "
                f"{avg('mask_selected_fraction'):.3f} | {e['reward_mean']:.4f} +- {e['reward_sd']:.4f} | "
                f"{100 * (clean - e['reward_mean']) / clean:.1f}% | {plateau.split(': ')[1]} |")
text = f"""# STAR mask trainer: sensitivity (ANYmal, raw units, 200 iterations per setting)

Made by `scripts/star-sensitivity.sh` (train-star --robot anymal --iterations 200 --seed 1
--eps-unit raw, one setting changed from the paper's) and `scripts/star-sensitivity-report.sh`.
Training columns: means over the last 20 iterations (the victim's reward per step under the
sampled attack in training, the mask entropy of 23.57 nats at most, the selected fraction).
Evaluation: `host-sim run --attack star --mask <run>/mask.img --episodes 20` (paired seeded
starts; clean reward {clean:.4f}). Plateau: `host-sim plateau` (last 20%: reward within 1%,
entropy within 3%). Curves: [star_sensitivity.png](star_sensitivity.png).

| setting | flags | reward in training | mask entropy (nats) | selected | evaluated reward | drop | plateau |
|---|---|---|---|---|---|---|---|
""" + "\n".join(rows) + "\n"
open(out, "w").write(text)
print(f"wrote {out}")
PY
