#!/usr/bin/env python3
"""Exports an rsl_rl / legged_gym actor to what `host-sim import` reads: a .safetensors file
and an import spec (TOML).

    python3 scripts/export_policy.py model_1500.pt --robot anymal --out my_policy/
    host-sim import my_policy/policy.import.toml --out my_policy/policy.img

Reads an rsl_rl checkpoint (`torch.load(...)["model_state_dict"]`, needs torch) or the same
state dict saved as .npz (numpy only). Takes the actor's Linear layers (`actor.0`, `actor.2`,
...), its action std (`std`, or `log_std`), and an empirical observation normaliser if the
checkpoint has one (`actor_obs_normalizer._mean` / `._var`, or `obs_normalizer.*`).

The layout written is legged_gym's 48-value actor input (base linear and angular velocity,
projected gravity, the velocity command, joint angles relative to the default pose, joint
velocities, the last action) with the scales given below; edit the spec for another. Joint
order: this project's robots list ANYmal's joints LF, RF, LH, RH (hip, thigh, calf); legged_gym
lists LF, LH, RF, RH. The importer takes tensors as they are: reorder the actor's first-layer
columns and last-layer rows if your order differs (`--reorder-legs 0,2,1,3` does it for
legged_gym's ANYmal).
"""
import argparse
import json
import struct
from pathlib import Path

import numpy as np


def safetensors_bytes(tensors):
    """The safetensors encoding of {name: float32 array} (names sorted, header padded to 8)."""
    header, blobs, offset = {}, [], 0
    for name in sorted(tensors):
        data = np.ascontiguousarray(tensors[name], dtype="<f4").tobytes()
        header[name] = {"dtype": "F32", "shape": list(tensors[name].shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + b"".join(blobs)


def load_state_dict(path):
    """The actor's state dict; rsl_rl 2.x keeps the observation normaliser beside it, in
    `obs_norm_state_dict`, whose tensors are returned here as `obs_normalizer.*`."""
    if path.suffix == ".npz":
        return {k: np.asarray(v) for k, v in np.load(path).items()}
    import torch  # only for .pt checkpoints

    ckpt = torch.load(path, map_location="cpu")
    state = {k: v.detach().cpu().numpy() for k, v in ckpt.get("model_state_dict", ckpt).items()}
    for k, v in (ckpt.get("obs_norm_state_dict") or {}).items():
        state["obs_normalizer." + k] = v.detach().cpu().numpy()
    return state


def leg_permutation(order, per_leg=3):
    return [leg * per_leg + j for leg in order for j in range(per_leg)]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--robot", required=True, help="a folder of robots/ (anymal, aliengo)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--activation", default="elu", help="identity, relu, leaky_relu, elu, tanh (rsl_rl: elu)")
    ap.add_argument("--action-scale", type=float, default=0.5)
    ap.add_argument("--default-pose", help="12 comma-separated angles (rad), robot order; default: robot.toml")
    ap.add_argument("--command", default="1.0,0.0,0.0", help="vx, vy, yaw rate")
    ap.add_argument("--obs-scales", default="2.0,0.25,1.0,0.05", help="lin_vel, ang_vel, dof_pos, dof_vel")
    ap.add_argument("--command-scales", default="2.0,2.0,0.25")
    ap.add_argument("--reorder-legs", help="the policy's leg i is the robot's leg ORDER[i], e.g. 0,2,1,3")
    ap.add_argument("--normaliser-eps", type=float, default=1e-2, help="rsl_rl EmpiricalNormalization's eps")
    a = ap.parse_args()

    state = load_state_dict(a.checkpoint)
    names = sorted((k for k in state if k.startswith("actor.") and k.endswith(".weight")),
                   key=lambda k: int(k.split(".")[1]))
    if not names:
        raise SystemExit(f"{a.checkpoint}: no actor.N.weight tensors (keys: {', '.join(sorted(state))})")
    tensors = {}
    for k, name in enumerate(names):
        tensors[f"layers.{k}.weight"] = state[name].astype(np.float32)
        tensors[f"layers.{k}.bias"] = state[name[: -len("weight")] + "bias"].astype(np.float32)
    if "std" in state:
        tensors["action_std"] = state["std"].astype(np.float32)
    elif "log_std" in state:
        tensors["action_std"] = np.exp(state["log_std"]).astype(np.float32)
    n_in = tensors["layers.0.weight"].shape[1]
    for prefix in ("actor_obs_normalizer.", "obs_normalizer."):
        if prefix + "_mean" in state:
            # rsl_rl's EmpiricalNormalization divides by sqrt(var) + eps (eps = --normaliser-eps);
            # the firmware by sqrt(var + 1e-8): export the variance that gives the same divisor.
            std = np.sqrt(state[prefix + "_var"].reshape(-1).astype(np.float64)) + a.normaliser_eps
            tensors["obs_mean"] = state[prefix + "_mean"].reshape(-1).astype(np.float32)
            tensors["obs_var"] = np.maximum(std * std - 1e-8, 0.0).astype(np.float32)
            print(f"normaliser: {prefix}_mean / _var (divisor sqrt(var) + {a.normaliser_eps})")
            break
    else:
        print("normaliser: none in the checkpoint (the spec leaves it out: mean 0, variance 1)")
    if a.reorder_legs:
        perm = leg_permutation([int(x) for x in a.reorder_legs.split(",")])
        inv = np.argsort(perm)
        last = len(names) - 1
        tensors[f"layers.{last}.weight"] = tensors[f"layers.{last}.weight"][inv]
        tensors[f"layers.{last}.bias"] = tensors[f"layers.{last}.bias"][inv]
        if "action_std" in tensors:
            tensors["action_std"] = tensors["action_std"][inv]
        cols = np.arange(n_in)
        for start in (12, 24, 36):  # joint angles, joint velocities, last action
            cols[start:start + 12] = start + np.asarray(perm)
        inv_cols = np.argsort(cols)
        tensors["layers.0.weight"] = tensors["layers.0.weight"][:, inv_cols]
        for key in ("obs_mean", "obs_var"):
            if key in tensors:
                tensors[key] = tensors[key][inv_cols]

    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "policy.safetensors").write_bytes(safetensors_bytes(tensors))
    lin, ang, dof_pos, dof_vel = (float(x) for x in a.obs_scales.split(","))
    cmd = [float(x) for x in a.command.split(",")]
    cmd_scale = [float(x) for x in a.command_scales.split(",")]
    lines = [f'# Exported by scripts/export_policy.py from {a.checkpoint.name}.',
             f'robot = "{a.robot}"', 'weights = "policy.safetensors"', ""]
    for k in range(len(names)):
        act = a.activation if k < len(names) - 1 else "identity"
        lines += ["[[layers]]", f'weight = "layers.{k}.weight"', f'bias = "layers.{k}.bias"', f'activation = "{act}"', ""]
    if "obs_mean" in tensors:
        lines += ["[normaliser]", 'mean = "obs_mean"', 'var = "obs_var"', ""]
    lines += ["[action]", f"scale = {a.action_scale!r}"]
    if a.default_pose:
        lines.append("offset = [" + ", ".join(a.default_pose.split(",")) + "]")
    if "action_std" in tensors:
        lines.append('std = "action_std"')
    lines.append("")
    layout = [("lin_vel", lin, None), ("ang_vel", ang, None), ("up_axis", -1.0, None)]
    layout += [("command", s, v) for s, v in zip(cmd_scale, cmd)]
    layout += [("joint_pos_relative", dof_pos, None), ("joint_vel", dof_vel, None), ("last_action", 1.0, None)]
    for source, scale, value in layout:
        lines += ["[[layout]]", f'source = "{source}"', f"scale = {scale!r}"]
        if value is not None:
            lines.append(f"value = {value!r}")
        lines.append("")
    (a.out / "policy.import.toml").write_text("\n".join(lines))
    print(f"wrote {a.out}/policy.safetensors and {a.out}/policy.import.toml "
          f"({len(names)} layers, {n_in} inputs); next: host-sim import {a.out}/policy.import.toml --out {a.out}/policy.img")


if __name__ == "__main__":
    main()
