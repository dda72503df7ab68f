#!/usr/bin/env python3
"""Writes small rsl_rl checkpoints in the key layouts of four releases, and their reference
actions, for `scripts/export_policy.py`'s test (host-sim/tests/export_rsl_rl.rs).

    python3 scripts/make_rsl_rl_fixtures.py [OUT_DIR]   # default tests/fixtures/rsl_rl

Needs numpy only. Each checkpoint is the dictionary `OnPolicyRunner.save` of that release
passes to `torch.save` (read from the release's source: runners/on_policy_runner.py,
algorithms/ppo.py, the actor-critic or model classes, the normaliser), saved as .npz with its
key paths joined by "/", as export_policy.py reads it. Every release's file holds the same
actor, a 48 -> 32 -> 16 -> 12 ELU MLP with an empirical normaliser, from one seed, so one
reference serves all four; `unknown-layout.npz` is a checkpoint of no supported layout.

The reference (reference.json) is rsl_rl's forward pass in float64 from the float32 tensors,
`mu = mlp((x - _mean) / (_std + 0.01))`, for observations x as the training framework feeds
the actor (48 values, layout order), with the Jacobian `d mu / d x` for the first two.
"""
import io
import json
import sys
import zipfile
from pathlib import Path

import numpy as np

SEED = 35
WIDTHS = [48, 32, 16, 12]
CRITIC_WIDTHS = [48, 32, 16, 1]
EPS = 1e-2  # EmpiricalNormalization's default eps in every release read
STD = 0.8


def mlp(rng, widths, prefix):
    """nn.Sequential's keys: Linear layers at 0, 2, 4, ... (activations hold no tensors)."""
    out = {}
    for k, (n_in, n_out) in enumerate(zip(widths, widths[1:])):
        bound = 1.0 / np.sqrt(n_in)
        out[f"{prefix}{2 * k}.weight"] = rng.uniform(-bound, bound, (n_out, n_in)).astype(np.float32)
        out[f"{prefix}{2 * k}.bias"] = rng.uniform(-bound, bound, n_out).astype(np.float32)
    return out


def normaliser_state(rng, n, prefix=""):
    """EmpiricalNormalization's buffers: _mean, _var, _std of shape [1, n], count."""
    mean = rng.uniform(-0.5, 0.5, (1, n)).astype(np.float32)
    var = rng.uniform(0.05, 4.0, (1, n)).astype(np.float32)
    return {f"{prefix}_mean": mean, f"{prefix}_var": var, f"{prefix}_std": np.sqrt(var).astype(np.float32),
            f"{prefix}count": np.array(4096, dtype=np.int64)}


def adam_state(params):
    """torch.optim.Adam.state_dict() of these parameters after some steps."""
    state = {str(i): {"step": np.array(2.0, dtype=np.float32), "exp_avg": np.zeros_like(p),
                      "exp_avg_sq": np.zeros_like(p)} for i, p in enumerate(params)}
    return {"state": state, "param_groups": {"0": {"lr": np.array(1e-3), "eps": np.array(1e-8)}}}


def networks():
    """The actor, its normaliser and the critic, shared by every release's file."""
    rng = np.random.default_rng(SEED)
    actor = mlp(rng, WIDTHS, "")
    norm = normaliser_state(rng, WIDTHS[0])
    critic = mlp(rng, CRITIC_WIDTHS, "")
    critic_norm = normaliser_state(rng, CRITIC_WIDTHS[0])
    return rng, actor, norm, critic, critic_norm


def prefixed(d, prefix):
    return {prefix + k: v for k, v in d.items()}


def checkpoints(actor, norm, critic, critic_norm):
    """{file name: the saved dictionary} in each release's key layout."""
    std = np.full(WIDTHS[-1], STD, dtype=np.float32)
    # rsl_rl 2.3.3: ActorCritic (actor, critic, std); the runner saves the normalisers beside it.
    model = {**prefixed(actor, "actor."), **prefixed(critic, "critic."), "std": std}
    v2 = {"model_state_dict": model, "optimizer_state_dict": adam_state(list(model.values())),
          "iter": np.array(2), "obs_norm_state_dict": norm, "privileged_obs_norm_state_dict": critic_norm}
    # rsl_rl 3.3.0: ActorCritic registers actor, actor_obs_normalizer, critic,
    # critic_obs_normalizer, std.
    model = {**prefixed(actor, "actor."), **prefixed(norm, "actor_obs_normalizer."),
             **prefixed(critic, "critic."), **prefixed(critic_norm, "critic_obs_normalizer."), "std": std}
    v3 = {"model_state_dict": model, "optimizer_state_dict": adam_state([model["std"]]), "iter": np.array(2)}
    # rsl_rl 4.0.1: MLPModel registers obs_normalizer, mlp, then std; PPO saves actor and critic.
    act4 = {**prefixed(norm, "obs_normalizer."), **prefixed(actor, "mlp."), "std": std}
    crit = {**prefixed(critic_norm, "obs_normalizer."), **prefixed(critic, "mlp.")}
    v4 = {"actor_state_dict": act4, "critic_state_dict": crit, "optimizer_state_dict": adam_state([std]),
          "iter": np.array(2)}
    # rsl_rl 6.1.0 (and 5.x): obs_normalizer, distribution (GaussianDistribution.std_param), mlp.
    act6 = {**prefixed(norm, "obs_normalizer."), "distribution.std_param": std, **prefixed(actor, "mlp.")}
    v6 = {"actor_state_dict": act6, "critic_state_dict": crit, "optimizer_state_dict": adam_state([std]),
          "iter": np.array(2)}
    # No supported layout: a policy under another name, with other module names.
    unknown = {"policy": {**prefixed(actor, "net.layers."), "log_std": np.log(std)}, "epoch": np.array(2)}
    return {"rsl_rl-2.3.3.npz": v2, "rsl_rl-3.3.0.npz": v3, "rsl_rl-4.0.1.npz": v4, "rsl_rl-6.1.0.npz": v6,
            "unknown-layout.npz": unknown}


def flatten(tree, prefix=""):
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}/"))
        else:
            out[f"{prefix}{k}"] = v
    return out


def write_npz(path, arrays):
    """np.savez_compressed's format, with fixed timestamps: the same bytes on every run."""
    with zipfile.ZipFile(path, "w") as z:
        for name, value in arrays.items():
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(value), allow_pickle=False)
            z.writestr(info, buf.getvalue())


def elu(x):
    return np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0)))


def reference(rng, actor, norm, rows=8, with_jacobian=2):
    """Observations (float32 values), rsl_rl's deterministic actions for them and, for the
    first `with_jacobian`, the Jacobian d action / d obs ([12][48]), all float64."""
    mean = norm["_mean"].astype(np.float64).reshape(-1)
    divisor = norm["_std"].astype(np.float64).reshape(-1) + EPS
    cases = []
    for i in range(rows):
        x = rng.uniform(-2.0, 2.0, WIDTHS[0]).astype(np.float32).astype(np.float64)
        h, jac = (x - mean) / divisor, np.diag(1.0 / divisor)
        for k in range(len(WIDTHS) - 1):
            w = actor[f"{2 * k}.weight"].astype(np.float64)
            h, jac = w @ h + actor[f"{2 * k}.bias"].astype(np.float64), w @ jac
            if k < len(WIDTHS) - 2:
                jac = np.where(h > 0.0, 1.0, np.exp(np.minimum(h, 0.0)))[:, None] * jac  # ELU's slope
                h = elu(h)
        case = {"obs": x.tolist(), "action": h.tolist()}
        if i < with_jacobian:
            case["jacobian"] = jac.tolist()
        cases.append(case)
    return cases


def main():
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "tests/fixtures/rsl_rl")
    out.mkdir(parents=True, exist_ok=True)
    rng, actor, norm, critic, critic_norm = networks()
    for name, ckpt in checkpoints(actor, norm, critic, critic_norm).items():
        write_npz(out / name, flatten(ckpt))
    doc = {"what": "rsl_rl's actions for tests/fixtures/rsl_rl (scripts/make_rsl_rl_fixtures.py), float64",
           "seed": SEED, "widths": WIDTHS, "eps": EPS, "std": STD, "cases": reference(rng, actor, norm)}
    (out / "reference.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}/: four rsl_rl layouts, unknown-layout.npz and reference.json")


if __name__ == "__main__":
    main()
