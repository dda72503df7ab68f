#!/usr/bin/env python3
"""Exports an rsl_rl / legged_gym actor to what `host-sim import` reads: a .safetensors file
and an import spec (TOML).

    python3 scripts/export_policy.py model_1500.pt --robot anymal --out my_policy/
    host-sim import my_policy/policy.import.toml --out my_policy/policy.img

Reads a checkpoint as rsl_rl's `OnPolicyRunner.save` writes it (.pt, needs torch), or the
same dictionary saved as .npz (numpy only), each tensor under its key path joined by "/"
(`actor_state_dict/mlp.0.weight`); a bare state dict (`actor.0.weight`, ...) also reads.
The checkpoint layouts read (SUPPORTED below; docs/own-policy.md):

- rsl_rl 2.x: `model_state_dict` holds the actor (`actor.0`, `actor.2`, ...) and its action
  std (`std` or `log_std`); the observation normaliser is `obs_norm_state_dict`.
- rsl_rl 3.x: the same, with the normaliser inside `model_state_dict` (`actor_obs_normalizer`).
- rsl_rl 4.x: `actor_state_dict` holds `mlp.0`, `mlp.2`, ..., `std` or `log_std` and the
  normaliser (`obs_normalizer`).
- rsl_rl 5.x and 6.x: as 4.x, the std in `distribution.std_param` or `.log_std_param`.

Any other layout stops with the keys found and the layouts above.

The layout written is legged_gym's 48-value actor input (base linear and angular velocity,
projected gravity, the velocity command, joint angles relative to the default pose, joint
velocities, the last action) with the scales given below; edit the spec for another. Joint
order: this project's robots list ANYmal's joints LF, RF, LH, RH (hip, thigh, calf); legged_gym
lists LF, LH, RF, RH. The importer takes tensors as they are: reorder the actor's first-layer
columns and last-layer rows if your order differs (`--reorder-legs 0,2,1,3` does it for
legged_gym's ANYmal).
"""
from __future__ import annotations

import argparse
import json
import re
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SUPPORTED = ("rsl_rl 2.x (model_state_dict: actor.N, obs_norm_state_dict), "
             "3.x (model_state_dict: actor.N, actor_obs_normalizer), "
             "4.x (actor_state_dict: mlp.N, obs_normalizer, std) and "
             "5.x-6.x (actor_state_dict: mlp.N, obs_normalizer, distribution.std_param)")


class CheckpointError(Exception):
    """A checkpoint this script cannot read or export; the message says why."""


@dataclass
class Actor:
    """An actor as rsl_rl runs it: `mu = mlp((x - mean) / divisor)`."""

    version: str  # which rsl_rl layout it was found in
    layers: list  # [(weight [out, in], bias [out])], float32
    std: np.ndarray | None  # the action std (network output units)
    mean: np.ndarray | None  # the normaliser's mean, or None for no normaliser
    divisor: np.ndarray | None  # what the normaliser divides by (float64)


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


def unflatten(flat):
    """{"a/b/c": v} -> {"a": {"b": {"c": v}}} (a .npz checkpoint's key paths)."""
    tree = {}
    for path, value in flat.items():
        *parents, leaf = path.split("/")
        node = tree
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise CheckpointError(f"key {path!r} is both a tensor and a folder of tensors")
        node[leaf] = value
    return tree


def to_numpy(obj):
    """Tensors (anything with `.detach`) to numpy arrays, through nested dicts."""
    if isinstance(obj, dict):
        return {str(k): to_numpy(v) for k, v in obj.items()}
    if hasattr(obj, "detach"):
        return obj.detach().cpu().numpy()
    return obj


def load_checkpoint(path):
    """The checkpoint as a nested dict of numpy arrays (and whatever else it holds)."""
    if not path.is_file():
        raise CheckpointError("no such file")
    try:
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as z:
                return unflatten({k: np.asarray(z[k]) for k in z.files})
        try:
            import torch  # only for .pt checkpoints
        except ImportError:
            raise CheckpointError("reading a .pt checkpoint needs torch (or save it as .npz, "
                                  "see docs/own-policy.md)") from None
        # rsl_rl's own runner loads its checkpoints with weights_only=False (they may hold infos).
        return to_numpy(torch.load(path, map_location="cpu", weights_only=False))
    except CheckpointError:
        raise
    except Exception as e:  # a damaged or foreign file: say so, without a traceback
        raise CheckpointError(f"cannot read it as a checkpoint ({type(e).__name__}: {e})") from None


def key_paths(tree, prefix=""):
    """Every leaf's key path ("a/b/c"), in the checkpoint's order."""
    out = []
    for k, v in tree.items():
        if isinstance(v, dict):
            out += key_paths(v, f"{prefix}{k}/")
        else:
            out.append(f"{prefix}{k}")
    return out


def unknown_layout(ckpt, why):
    keys = key_paths(ckpt) if isinstance(ckpt, dict) else []
    shown = ", ".join(keys[:40]) + (f", ... ({len(keys) - 40} more)" if len(keys) > 40 else "")
    return CheckpointError(f"{why}. Keys found: {shown or 'none'}. Supported: {SUPPORTED}")


def linear_layers(state, prefix, ckpt):
    """The Linear layers `PREFIX.N.weight` / `.bias` in index order, as float32."""
    pattern = re.compile(re.escape(prefix) + r"(\d+)\.(weight|bias)$")
    found = {}
    for key in state:
        m = pattern.match(key)
        if m:
            found.setdefault(int(m.group(1)), {})[m.group(2)] = np.asarray(state[key], dtype=np.float32)
        elif key.startswith(prefix):
            raise unknown_layout(ckpt, f"{key!r} is not a Linear layer's weight or bias (only MLPs export)")
    if not found:
        raise unknown_layout(ckpt, f"no {prefix}N.weight tensors")
    layers = []
    for n in sorted(found):
        if set(found[n]) != {"weight", "bias"} or found[n]["weight"].ndim != 2:
            raise unknown_layout(ckpt, f"{prefix}{n} is not a Linear layer (a 2-D weight and a bias)")
        layers.append((found[n]["weight"], found[n]["bias"].reshape(-1)))
    return layers


def action_std(state, names):
    """The action std from the first of `names` present (`log_*` names hold its log)."""
    for name in names:
        if name in state:
            v = np.asarray(state[name], dtype=np.float64).reshape(-1)
            return (np.exp(v) if "log_std" in name else v).astype(np.float32)
    return None


def normaliser(stats, eps):
    """(mean, divisor) of an rsl_rl EmpiricalNormalization state (`_mean`, `_var`, `_std`):
    its forward pass is `(x - _mean) / (_std + eps)`; `_std` is sqrt(_var) where absent."""
    mean = np.asarray(stats["_mean"], dtype=np.float64).reshape(-1)
    std = stats.get("_std")
    std = np.sqrt(np.asarray(stats["_var"], dtype=np.float64)) if std is None else np.asarray(std, dtype=np.float64)
    return mean, std.reshape(-1) + eps


def sub_dict(state, prefix):
    """The entries of `state` under `prefix`, with it stripped."""
    return {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}


def find_actor(ckpt, eps):
    """The actor of a checkpoint in one of the SUPPORTED layouts; CheckpointError otherwise."""
    if not isinstance(ckpt, dict):
        raise unknown_layout({}, f"the file holds a {type(ckpt).__name__}, not a checkpoint dictionary")
    if isinstance(ckpt.get("actor_state_dict"), dict) or any(k.startswith("mlp.") for k in ckpt):
        state = ckpt.get("actor_state_dict", ckpt)  # rsl_rl 4.x to 6.x (or the actor's bare state dict)
        version = "5.x-6.x" if any(k.startswith("distribution.") for k in state) else "4.x"
        stats = sub_dict(state, "obs_normalizer.")
        std = action_std(state, ("distribution.std_param", "distribution.log_std_param", "std", "log_std"))
        layers = linear_layers(state, "mlp.", ckpt)
    elif isinstance(ckpt.get("model_state_dict"), dict) or any(k.startswith("actor.") for k in ckpt):
        state = ckpt.get("model_state_dict", ckpt)  # a bare state dict reads as model_state_dict
        stats = sub_dict(state, "actor_obs_normalizer.")
        version = "3.x"
        if not stats:
            stats = ckpt.get("obs_norm_state_dict") or {}
            version = "2.x" if stats else "2.x-3.x (no normaliser)"
        std = action_std(state, ("std", "log_std"))
        layers = linear_layers(state, "actor.", ckpt)
    else:
        raise unknown_layout(ckpt, "no rsl_rl actor in this checkpoint (neither actor_state_dict nor model_state_dict)")
    if stats and "_mean" not in stats:
        raise unknown_layout(ckpt, "the observation normaliser has no _mean")
    mean, divisor = normaliser(stats, eps) if stats else (None, None)
    if std is None and layers[-1][0].shape[0] % 2 == 0 and layers[-1][0].shape[0] > 12:
        raise CheckpointError(f"no action std and {layers[-1][0].shape[0]} outputs: a state-dependent std "
                              "(mean and std from the network) does not export; the firmware needs 12 outputs")
    return Actor(f"rsl_rl {version}", layers, std, mean, divisor)


def leg_permutation(order, per_leg=3):
    return [leg * per_leg + j for leg in order for j in range(per_leg)]


def actor_tensors(actor):
    """The tensors the spec names: layers.K.weight / .bias, action_std, obs_mean / obs_var.
    The firmware divides by sqrt(var + 1e-8): obs_var is the variance of the same divisor."""
    tensors = {}
    for k, (w, b) in enumerate(actor.layers):
        tensors[f"layers.{k}.weight"], tensors[f"layers.{k}.bias"] = w, b
    if actor.std is not None:
        tensors["action_std"] = actor.std
    if actor.mean is not None:
        tensors["obs_mean"] = actor.mean.astype(np.float32)
        tensors["obs_var"] = np.maximum(actor.divisor * actor.divisor - 1e-8, 0.0).astype(np.float32)
    return tensors


def reorder_legs(tensors, order, n_layers):
    """The policy's leg i is the robot's leg order[i]: permutes the last layer's rows (and the
    std) and the first layer's joint columns (angles, velocities, last action)."""
    perm = leg_permutation(order)
    inv = np.argsort(perm)
    last = n_layers - 1
    tensors[f"layers.{last}.weight"] = tensors[f"layers.{last}.weight"][inv]
    tensors[f"layers.{last}.bias"] = tensors[f"layers.{last}.bias"][inv]
    if "action_std" in tensors:
        tensors["action_std"] = tensors["action_std"][inv]
    cols = np.arange(tensors["layers.0.weight"].shape[1])
    for start in (12, 24, 36):  # joint angles, joint velocities, last action
        cols[start:start + 12] = start + np.asarray(perm)
    inv_cols = np.argsort(cols)
    tensors["layers.0.weight"] = tensors["layers.0.weight"][:, inv_cols]
    for key in ("obs_mean", "obs_var"):
        if key in tensors:
            tensors[key] = tensors[key][inv_cols]


def spec_text(a, tensors, n_layers):
    """The import spec (TOML) for the exported tensors and legged_gym's layout."""
    lin, ang, dof_pos, dof_vel = (float(x) for x in a.obs_scales.split(","))
    cmd = [float(x) for x in a.command.split(",")]
    cmd_scale = [float(x) for x in a.command_scales.split(",")]
    lines = [f'# Exported by scripts/export_policy.py from {a.checkpoint.name}.',
             f'robot = "{a.robot}"', 'weights = "policy.safetensors"', ""]
    for k in range(n_layers):
        act = a.activation if k < n_layers - 1 else "identity"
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
    return "\n".join(lines)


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

    try:
        actor = find_actor(load_checkpoint(a.checkpoint), a.normaliser_eps)
    except CheckpointError as e:
        sys.exit(f"error: {a.checkpoint}: {e}")
    tensors = actor_tensors(actor)
    n_in = tensors["layers.0.weight"].shape[1]
    print(f"layout: {actor.version}, {len(actor.layers)} Linear layers")
    if actor.mean is not None:
        print(f"normaliser: mean and std of the checkpoint (divisor std + {a.normaliser_eps})")
    else:
        print("normaliser: none in the checkpoint (the spec leaves it out: mean 0, variance 1)")
    if a.reorder_legs:
        reorder_legs(tensors, [int(x) for x in a.reorder_legs.split(",")], len(actor.layers))

    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "policy.safetensors").write_bytes(safetensors_bytes(tensors))
    (a.out / "policy.import.toml").write_text(spec_text(a, tensors, len(actor.layers)))
    print(f"wrote {a.out}/policy.safetensors and {a.out}/policy.import.toml "
          f"({len(actor.layers)} layers, {n_in} inputs); next: host-sim import {a.out}/policy.import.toml --out {a.out}/policy.img")


if __name__ == "__main__":
    main()
