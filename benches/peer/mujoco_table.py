#!/usr/bin/env python3
"""The attack table in MuJoCo: the firmware's attacks on one or more victims, run by
mujoco_victim.py with the firmware's controller (host-sim serve) and the plant's motors,
printed as a markdown table (reward per control step mean +- SD over episodes, its drop
against the same victim's no-attack row, velocity, falls).

Usage: mujoco_table.py --robot anymal|aliengo [--victims victim.img,defended.img]
       [--attacks none,random,fgsm,pgd-10,star] [--episodes 20] [--seed 1] [--out FILE.md]
Victims are files in robots/<robot>/ or paths; the attacks are firmware names (name-N for N
steps), at robot.toml's budget.
"""
import argparse
import datetime
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from mujoco_peer import ROOT, mujoco  # noqa: E402  (mujoco_peer exits if absent)
from mujoco_victim import evaluate, parse_args  # noqa: E402


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--robot", default="anymal")
    p.add_argument("--victims", default="victim.img")
    p.add_argument("--attacks", default="none,random,fgsm,pgd-10,star")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", help="also write the table here")
    a = p.parse_args()
    attacks = a.attacks.split(",")
    if attacks[0] != "none":
        p.error("--attacks must start with none: the drops are against it")
    victims = [v if "/" in v else str(ROOT / "robots" / a.robot / v) for v in a.victims.split(",")]
    rows = {}
    for v in victims:
        for at in attacks:
            args = parse_args(["--robot", a.robot, "--victim", v, "--controller", "firmware",
                               "--attack", at, "--episodes", str(a.episodes), "--seed", str(a.seed)])
            rows[v, at] = evaluate(args)
            r, vel, falls = rows[v, at]
            print(f"{pathlib.Path(v).name} {at}: reward {r.mean():.3f}, {falls} falls", file=sys.stderr)
    names = [pathlib.Path(v).name for v in victims]
    lines = [
        f"### {a.robot} in MuJoCo {mujoco.__version__}: the firmware's attacks at robot.toml's budget",
        "",
        f"Made by `python3 benches/peer/mujoco_table.py --robot {a.robot} --victims {a.victims} "
        f"--attacks {a.attacks} --episodes {a.episodes} --seed {a.seed}` on "
        f"{datetime.date.today().isoformat()}: {a.episodes} episodes x 400 control steps per row, "
        "the plant's dc-motor torque-speed line, the controller in `host-sim serve`.",
        "",
        "| attack | " + " | ".join(f"{n}: reward (drop) | velocity | falls" for n in names) + " |",
        "|---|" + "---|---|---|" * len(names),
    ]
    for at in attacks:
        cells = []
        for v in victims:
            r, vel, falls = rows[v, at]
            base = rows[v, "none"][0].mean()
            drop = "" if at == "none" else f" ({100 * (base - r.mean()) / base:.1f}%)"
            cells.append(f"{r.mean():.3f} +- {r.std(ddof=1):.3f}{drop} | {vel.mean():.2f} m/s | {falls}")
        lines.append(f"| {at} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        pathlib.Path(a.out).write_text(text)


if __name__ == "__main__":
    try:
        main()
    except RuntimeError as e:  # firmware_link.LinkError
        sys.exit(f"error: {e}")
