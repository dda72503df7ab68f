#!/usr/bin/env python3
"""Cross-check of the firmware's certified bounds (firmware/src/certify) against a
reference, on the same networks and input boxes (issue 33, item 4). Optional: not part of
the README's test command.

    STAR_CERTIFY_EXPORT=target/certify-export.json \\
        cargo test -p star-firmware --test certify reference_export
    python3 scripts/certify_lirpa_check.py target/certify-export.json

The export (tests/certify.rs, `reference_export`) holds, per case, the network (layers,
row-major weights, biases, activations), the network input box, and the firmware's IBP,
CROWN-IBP and CROWN output bounds (network output units).

Checks, each printed per case, the script exiting 1 if any fails:

1. numpy, float64 (always run): the exact interval bound of the same network and box is
   inside the firmware's IBP bound, and the firmware's is wider only by its rounding margin
   (at most 1e-3 of the width plus 1e-4);
2. numpy, float64 (always run): 20000 random points and corners of the box, through the
   float64 network, are inside every firmware bound;
3. auto_LiRPA (when `import auto_LiRPA` works, with torch): its IBP, in float64, is inside the
   firmware's IBP and agrees with it as in 1; its CROWN is reported beside the firmware's
   CROWN (width ratio), and the two intervals must meet (sound bounds of the same set
   always do). A network auto_LiRPA cannot convert (ELU) is reported as unsupported; an
   auto_LiRPA bound that a sampled output of check 2 lies outside is reported as refuted
   (auto_LiRPA's LeakyReLU relaxation assumes a negative slope below 1) and not compared. They need not be equal: the firmware intersects each intermediate CROWN
   bound with IBP, and uses parallel (DeepZ) lines for tanh and for ELU with alpha > 1
   across 0 where auto_LiRPA uses tangents through the endpoints.

auto_LiRPA 0.3 on PyPI needs torch < 1.13 (no wheel for Python 3.11). Run with auto_LiRPA
0.7.1 from its repository (github.com/Verified-Intelligence/auto_LiRPA, `pip install
--no-deps .`) and torch 2.8.0 (`pip install torch==2.8.0`; its setup.py wants
2.0 <= torch < 2.9, and torch 2.16 has no `torch.jit.script`).
"""

import json
import sys

import numpy as np


def act_fn(name, param):
    if name == "identity":
        return lambda z: z
    if name == "relu":
        return lambda z: np.maximum(z, 0.0)
    if name == "leaky_relu":
        return lambda z: np.where(z > 0.0, z, param * z)
    if name == "elu":
        return lambda z: np.where(z > 0.0, z, param * np.expm1(np.minimum(z, 0.0)))
    if name == "tanh":
        return np.tanh
    raise ValueError(f"unknown activation {name}")


def layers_of(case):
    out = []
    for layer in case["layers"]:
        w = np.array(layer["w"], dtype=np.float64)
        b = np.array(layer["b"], dtype=np.float64)
        out.append((w, b, layer["act"], float(layer["param"])))
    return out


def forward(layers, x):
    h = x
    for w, b, act, param in layers:
        h = act_fn(act, param)(h @ w.T + b)
    return h


def ibp(layers, lo, hi):
    for w, b, act, param in layers:
        c, r = (lo + hi) / 2.0, (hi - lo) / 2.0
        zc, zr = w @ c + b, np.abs(w) @ r
        f = act_fn(act, param)
        lo, hi = f(zc - zr), f(zc + zr)
    return lo, hi


def inside(lo, hi, v, tol=0.0):
    return bool(np.all(v >= lo - tol) and np.all(v <= hi + tol))


def lirpa_bounds(layers, lo, hi):
    """auto_LiRPA's IBP and CROWN bounds, float64; None when it cannot be imported."""
    try:
        import torch
        from auto_LiRPA import BoundedModule, BoundedTensor
        from auto_LiRPA.perturbations import PerturbationLpNorm
    except ImportError:
        return None
    mods = []
    for w, b, act, param in layers:
        lin = torch.nn.Linear(w.shape[1], w.shape[0])
        lin.weight.data = torch.tensor(w)
        lin.bias.data = torch.tensor(b)
        mods.append(lin)
        extra = {
            "identity": None,
            "relu": torch.nn.ReLU(),
            "leaky_relu": torch.nn.LeakyReLU(negative_slope=param),
            "elu": torch.nn.ELU(alpha=param),
            "tanh": torch.nn.Tanh(),
        }[act]
        if extra is not None:
            mods.append(extra)
    model = torch.nn.Sequential(*mods).double()
    x_lo = torch.tensor(lo).unsqueeze(0)
    x_hi = torch.tensor(hi).unsqueeze(0)
    center = (x_lo + x_hi) / 2.0
    try:
        bounded = BoundedModule(model, torch.zeros_like(center))
    except NotImplementedError as e:  # an operator auto_LiRPA does not convert (ELU)
        return {"IBP": f"unsupported: {e}", "CROWN": f"unsupported: {e}"}
    x = BoundedTensor(center, PerturbationLpNorm(norm=np.inf, x_L=x_lo, x_U=x_hi))
    out = {}
    for method in ["IBP", "CROWN"]:
        try:
            l, u = bounded.compute_bounds(x=(x,), method=method)
            out[method] = (l.detach().numpy()[0], u.detach().numpy()[0])
        except Exception as e:  # an operator this auto_LiRPA does not support
            out[method] = str(e)
    return out


def versions():
    """The versions the report was made with."""
    try:
        import auto_LiRPA
        import torch

        lirpa = f"auto_LiRPA {auto_LiRPA.__version__}, torch {torch.__version__}"
    except ImportError:
        lirpa = "auto_LiRPA not importable"
    return f"numpy {np.__version__}; {lirpa}"


def main(path):
    cases = json.load(open(path))
    print(f"# {len(cases)} cases of {path} ({versions()})")
    rng = np.random.default_rng(33)
    failed = 0
    have_lirpa = None
    unsound_reference = []
    for case in cases:
        layers = layers_of(case)
        lo = np.array(case["box_lo"], dtype=np.float64)
        hi = np.array(case["box_hi"], dtype=np.float64)
        fw = {k: (np.array(v["lo"]), np.array(v["hi"])) for k, v in case["bounds"].items()}
        problems = []
        # 1. exact IBP inside the firmware's, wider only by its margin.
        e_lo, e_hi = ibp(layers, lo, hi)
        f_lo, f_hi = fw["ibp"]
        width = e_hi - e_lo
        slack = np.maximum(e_lo - f_lo, f_hi - e_hi)
        if not (np.all(f_lo <= e_lo) and np.all(f_hi >= e_hi)):
            problems.append("exact IBP outside the firmware's IBP")
        if np.any(slack > 1e-3 * width + 1e-4):
            problems.append(f"firmware IBP looser than exact IBP by {slack.max():.3g}")
        # 2. sampled points and corners inside every bound.
        n = lo.size
        u = rng.random((20000, n))
        u[::2] = np.round(u[::2])
        pts = lo + u * (hi - lo)
        ys = forward(layers, pts)
        y_lo, y_hi = ys.min(axis=0), ys.max(axis=0)
        for name, (b_lo, b_hi) in fw.items():
            if not (inside(b_lo, b_hi, y_lo) and inside(b_lo, b_hi, y_hi)):
                problems.append(f"a sampled output outside the firmware's {name}")
        reached = np.maximum(y_hi - y_lo, 1e-12)
        line = (
            f"{case['name']:<36} width/reached: IBP {np.mean((f_hi - f_lo) / reached):7.2f}"
            f"  CROWN-IBP {np.mean((fw['crown-ibp'][1] - fw['crown-ibp'][0]) / reached):7.2f}"
            f"  CROWN {np.mean((fw['crown'][1] - fw['crown'][0]) / reached):6.2f}"
        )
        # 3. auto_LiRPA.
        ref = lirpa_bounds(layers, lo, hi)
        have_lirpa = ref is not None
        if ref is not None:
            r_ibp, r_crown = ref["IBP"], ref["CROWN"]
            if isinstance(r_ibp, str):
                line += f"  auto_LiRPA IBP: unsupported ({r_ibp[:40]})"
            else:
                gap = np.maximum(r_ibp[0] - f_lo, f_hi - r_ibp[1])
                if not (np.all(f_lo <= r_ibp[0] + 1e-9) and np.all(f_hi >= r_ibp[1] - 1e-9)):
                    problems.append("auto_LiRPA's IBP outside the firmware's IBP")
                if np.any(gap > 1e-3 * (r_ibp[1] - r_ibp[0]) + 1e-4):
                    problems.append(f"firmware IBP looser than auto_LiRPA's by {gap.max():.3g}")
            if isinstance(r_crown, str):
                line += f"  auto_LiRPA CROWN: unsupported ({r_crown[:40]})"
            elif not (inside(r_crown[0], r_crown[1], y_lo, 1e-9) and inside(r_crown[0], r_crown[1], y_hi, 1e-9)):
                # A sampled output outside auto_LiRPA's bound refutes that bound, not the
                # firmware's (check 2 holds the firmware's to the same samples).
                line += "  auto_LiRPA CROWN: refuted by a sampled output (unsound here)"
                unsound_reference.append(case["name"])
            else:
                c_lo, c_hi = fw["crown"]
                if np.any(np.maximum(c_lo, r_crown[0]) > np.minimum(c_hi, r_crown[1])):
                    problems.append("the firmware's CROWN and auto_LiRPA's do not meet")
                ratio = np.mean((c_hi - c_lo) / np.maximum(r_crown[1] - r_crown[0], 1e-12))
                line += f"  firmware/auto_LiRPA CROWN width {ratio:5.3f}"
        print(line)
        for p in problems:
            print(f"  FAIL: {p}")
        failed += bool(problems)
    if not have_lirpa:
        print("auto_LiRPA not importable: checks 1 and 2 only (numpy float64)")
    if unsound_reference:
        print(f"auto_LiRPA's CROWN refuted by sampled outputs (not compared): {', '.join(unsound_reference)}")
    print(f"{len(cases) - failed} of {len(cases)} cases pass")
    return 1 if failed else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
