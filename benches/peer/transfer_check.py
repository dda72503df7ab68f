#!/usr/bin/env python3
"""CI gate: the shipped victims keep their gait in another physics engine.

For each robot, the shipped victim runs 20 episodes (seed 1) in host-sim (`host-sim run`,
rapier) and in MuJoCo's model of the same URDF, with the firmware's own controller behind
the PIL link (`host-sim serve`) and the plant's dc-motor torque-speed line
(`mujoco_victim.py --controller firmware`). It fails (exit 1) if a victim keeps less than
--min-reward-ratio of its host-sim reward per step in MuJoCo, or falls in more than
--max-fall-pct of MuJoCo's control steps: a gait that has learnt rapier's quirks rather than
walking. Measured 2026-12-18 (MuJoCo 4.1.0): ANYmal keeps 0.888, Aliengo 0.993; falls 0.062%
and 0%. With --motor no-envelope (MuJoCo's motors without the torque-speed line, as the peer
had them before) the Aliengo gait keeps 0.295 and falls in 1.09% of the steps: the gate fails.
MuJoCo must be installed: without it this gate fails (exit 1) rather than skip.

Usage: transfer_check.py --host-sim PATH [--robots anymal,aliengo] [--episodes 20]
       [--control-steps 400] [--min-reward-ratio 0.8] [--max-fall-pct 0.5] [--motor dc-motor|no-envelope]
"""
import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

try:
    import mujoco  # noqa: F401  (a gate fails without its engine; mujoco_peer would skip)
except ImportError:
    sys.exit("error: mujoco is not installed (pip install mujoco): the cross-engine gate cannot run")

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from mujoco_peer import ROOT, mujoco  # noqa: E402  (mujoco_peer exits if absent)
from mujoco_victim import check_drive_torque, evaluate, parse_args  # noqa: E402


def host_sim_run(program, robot, episodes, steps):
    """`host-sim run` of the shipped victim: (reward per step, fall rate %), episode means."""
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "run.json"
        subprocess.run([program, "run", "--robot", robot, "--policy",
                        str(ROOT / "robots" / robot / "victim.img"), "--episodes", str(episodes),
                        "--control-steps", str(steps),
                        "--seed", "1", "--quiet", "--json", str(out)], check=True,
                       stdout=subprocess.DEVNULL)
        report = json.loads(out.read_text())
    return report["reward_mean"], report["fall_rate_pct_mean"]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--host-sim", required=True)
    p.add_argument("--robots", default="anymal,aliengo")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--control-steps", type=int, default=400)
    p.add_argument("--min-reward-ratio", type=float, default=0.8)
    p.add_argument("--max-fall-pct", type=float, default=0.5)
    p.add_argument("--motor", choices=["dc-motor", "no-envelope"], default="dc-motor",
                   help="MuJoCo's motors (no-envelope: without the torque-speed line, as the peer had "
                        "them before; the Aliengo gait fails then)")
    a = p.parse_args()
    if not pathlib.Path(a.host_sim).is_file():
        p.error(f"--host-sim {a.host_sim} does not exist (cargo build -p host-sim)")
    # The envelope in MuJoCo must be host-sim's: the same values as its Rust test.
    check_drive_torque()
    print(f"MuJoCo {mujoco.__version__}; {a.episodes} episodes x {a.control_steps} control steps per robot")
    print("| robot | host-sim reward | MuJoCo reward | ratio | MuJoCo falls % | verdict |")
    print("|---|---|---|---|---|---|")
    failed = []
    for robot in a.robots.split(","):
        host_reward, _ = host_sim_run(a.host_sim, robot, a.episodes, a.control_steps)
        rewards, _, falls = evaluate(parse_args(["--robot", robot, "--controller", "firmware",
                                                 "--host-sim", a.host_sim, "--episodes", str(a.episodes),
                                                 "--steps", str(a.control_steps), "--motor", a.motor]))
        ratio = rewards.mean() / host_reward
        fall_pct = 100.0 * falls / (a.episodes * a.control_steps)
        ok = ratio >= a.min_reward_ratio and fall_pct <= a.max_fall_pct
        print(f"| {robot} | {host_reward:.4f} | {rewards.mean():.4f} | {ratio:.3f} | {fall_pct:.3f} | "
              f"{'pass' if ok else 'FAIL'} |")
        if not ok:
            failed.append(robot)
    if failed:
        sys.exit(f"the gait of {', '.join(failed)} does not carry over to MuJoCo (ratio under "
                 f"{a.min_reward_ratio} or falls over {a.max_fall_pct}%)")


if __name__ == "__main__":
    try:
        main()
    except RuntimeError as e:  # firmware_link.LinkError
        sys.exit(f"error: {e}")
