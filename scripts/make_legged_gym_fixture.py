#!/usr/bin/env python3
"""Writes the legged_gym-shaped fixture policy (issue 16) and its float64 reference outputs.

    python3 scripts/make_legged_gym_fixture.py [OUT_DIR]   # default tests/fixtures/legged_gym

Needs numpy only (no torch). The network has legged_gym's ANYmal actor shape, 48 -> 512 ->
256 -> 128 -> 12 with ELU, named as rsl_rl names it (actor.0 .. actor.6, std), with random
weights: uniform in +-1/sqrt(fan_in), PyTorch's default Linear scale, from a fixed seed.
A random network cannot walk: the fixture is for the numerical, timing and parity paths.

The reference (reference.json) is computed in float64 from the float32 weights, for a set
of observations near standing: the network input the layout of policy.import.toml builds,
the action and the joint targets. `cargo test -p host-sim --test import` checks the
firmware's float32 results against it.
"""
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from export_policy import safetensors_bytes  # noqa: E402  (one safetensors writer)

SEED = 16
WIDTHS = [48, 512, 256, 128, 12]
# Our ANYmal joint order (LF, RF, LH, RH x HAA, HFE, KFE); legged_gym's anymal_c default pose.
NOMINAL = [0.0, 0.4, -0.6, 0.0, 0.4, -0.6, 0.0, -0.4, 0.6, 0.0, -0.4, 0.6]
ACTION_SCALE = 0.5
COMMAND = [1.0, 0.0, 0.0]  # vx (m/s), vy (m/s), yaw rate (rad/s)
# legged_gym obs_scales: lin_vel 2.0, ang_vel 0.25, dof_pos 1.0, dof_vel 0.05; commands
# [2.0, 2.0, 0.25]; projected gravity is minus the up axis.


def layout(obs, last):
    """legged_gym's 48 inputs from our 34-value observation (float64)."""
    height, up, q, v, w, qd = obs[0], obs[1:4], obs[4:16], obs[16:19], obs[19:22], obs[22:34]
    cmd = np.array([2.0 * COMMAND[0], 2.0 * COMMAND[1], 0.25 * COMMAND[2]])
    return np.concatenate([2.0 * v, 0.25 * w, -1.0 * up, cmd, q - np.array(NOMINAL), 0.05 * qd, last])


def elu(x):
    return np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0)))


def main():
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "tests/fixtures/legged_gym")
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    tensors = {}
    for k, (n_in, n_out) in enumerate(zip(WIDTHS, WIDTHS[1:])):
        bound = 1.0 / np.sqrt(n_in)
        tensors[f"actor.{2 * k}.weight"] = rng.uniform(-bound, bound, (n_out, n_in)).astype(np.float32)
        tensors[f"actor.{2 * k}.bias"] = rng.uniform(-bound, bound, n_out).astype(np.float32)
    tensors["std"] = np.full(12, 0.8, dtype=np.float32)
    (out / "policy.safetensors").write_bytes(safetensors_bytes(tensors))

    cases = []
    for _ in range(16):
        obs = np.zeros(34)
        obs[0] = 0.55 + 0.05 * rng.uniform(-1, 1)
        tilt = 0.1 * rng.uniform(-1, 1, 2)
        obs[1:4] = [tilt[0], tilt[1], np.sqrt(1.0 - tilt @ tilt)]
        obs[4:16] = np.array(NOMINAL) + 0.3 * rng.uniform(-1, 1, 12)
        obs[16:22] = rng.uniform(-1, 1, 6)
        obs[22:34] = 5.0 * rng.uniform(-1, 1, 12)
        last = rng.uniform(-1, 1, 12)
        obs, last = obs.astype(np.float32).astype(np.float64), last.astype(np.float32).astype(np.float64)
        x = layout(obs, last)
        h = x
        for k in range(len(WIDTHS) - 1):
            w = tensors[f"actor.{2 * k}.weight"].astype(np.float64)
            b = tensors[f"actor.{2 * k}.bias"].astype(np.float64)
            h = w @ h + b
            if k < len(WIDTHS) - 2:
                h = elu(h)
        target = np.array(NOMINAL, dtype=np.float32).astype(np.float64) + ACTION_SCALE * h
        cases.append({k: v.tolist() for k, v in
                      {"obs": obs, "last_action": last, "input": x, "action": h, "target": target}.items()})
    doc = {"what": "float64 reference of tests/fixtures/legged_gym (scripts/make_legged_gym_fixture.py)",
           "seed": SEED, "widths": WIDTHS, "cases": cases}
    (out / "reference.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}/policy.safetensors and {out}/reference.json ({len(cases)} cases)")


if __name__ == "__main__":
    main()
