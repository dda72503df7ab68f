#!/usr/bin/env python3
"""Writes the ONNX fixtures of `host-sim import --onnx` (issue 35) and onnxruntime's actions
for them, so that the Rust test (host-sim/tests/import_onnx.rs) needs no Python.

    pip install torch onnx onnxruntime onnxscript numpy rsl-rl-lib==6.1.0
    python3 scripts/make_onnx_fixture.py [OUT_DIR]      # default tests/fixtures/onnx

Three models, 48 inputs (legged_gym's / Isaac Lab's velocity-task actor input) and 12 outputs:

- isaac_lab_anymal.onnx: an rsl_rl actor as Isaac Lab's ANYmal-C flat task trains it (48 ->
  128 -> 128 -> 128 -> 12, ELU) behind rsl_rl's empirical normaliser, exported the way Isaac
  Lab's `export_policy_as_onnx` does (isaaclab_rl/rsl_rl/exporter.py, `_OnnxPolicyExporter`:
  `actor(normalizer(x))`, a [1, 48] zero input, `torch.onnx.export(..., export_params=True,
  opset_version=11, input_names=["obs"], output_names=["actions"], dynamic_axes={})`). With
  torch 2.9 and later that call runs the torch.export-based exporter, which writes opset 18
  (it cannot convert down to 11, and says so with a traceback it then ignores): Sub, Div,
  Gemm, Elu, the weights in isaac_lab_anymal.onnx.data beside it (that exporter's default).
- isaac_lab_anymal_opset11.onnx: the same module through the same call with `dynamo=False`,
  the TorchScript exporter that call ran before torch 2.9 (opset 11; what deployed Isaac Lab
  policies of that time hold).
- rsl_rl_6.1.0.onnx: an actor of the rsl_rl release `pip install rsl-rl-lib` gives (6.1.0:
  `MLPModel`, 48 -> 64 -> 32 -> 12 ELU, empirical normaliser fed some data, Gaussian
  distribution) exported by rsl_rl's own `OnPolicyRunner.export_policy_to_onnx` code path
  (`model.as_onnx()`, then `torch.onnx.export(..., opset_version=18, input_names,
  output_names)`), the weights in rsl_rl_6.1.0.onnx.data.
- ops.onnx: the other supported forms, made with the `onnx` package's helper API (torch does
  not write them from an nn.Module this small): a dynamic batch dimension, a Mul-and-Sub
  normaliser, a Constant node, MatMul + Add, Relu, LeakyRelu (alpha 0.2), Tanh, Identity.

reference.json holds, per model, observations (float32, as the training framework feeds the
network: layout order, before the normaliser) and onnxruntime's outputs for them (CPU
execution provider), with the versions that made them. The torch.export exporter's files embed
the Python stack of each node (file and line), so they change with this script's lines; their
weights and onnxruntime's actions do not. Weights are random (fixed seeds): the
fixtures are for the numerical path; a random network cannot walk.
"""
import json
import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch
from onnx import TensorProto, helper, numpy_helper

IN, OUT = 48, 12
CASES = 8


class EmpiricalNormalization(torch.nn.Module):
    """rsl_rl's EmpiricalNormalization in eval mode: `(x - _mean) / (_std + eps)`."""

    def __init__(self, shape, eps=1e-2, seed=1):
        super().__init__()
        g = torch.Generator().manual_seed(seed)
        self.eps = eps
        self.register_buffer("_mean", (torch.rand(1, shape, generator=g) - 0.5))
        self.register_buffer("_var", 0.05 + 3.95 * torch.rand(1, shape, generator=g))
        self.register_buffer("_std", torch.sqrt(self._var))
        self.register_buffer("count", torch.tensor(4096, dtype=torch.long))

    def forward(self, x):
        return (x - self._mean) / (self._std + self.eps)


class OnnxPolicyExporter(torch.nn.Module):
    """Isaac Lab's `_OnnxPolicyExporter` for a feed-forward actor."""

    def __init__(self, actor, normalizer):
        super().__init__()
        self.actor = actor
        self.normalizer = normalizer

    def forward(self, x):
        return self.actor(self.normalizer(x))

    def export(self, path, dynamo=None):
        self.to("cpu")
        obs = torch.zeros(1, self.actor[0].in_features)
        kwargs = {} if dynamo is None else {"dynamo": dynamo}
        torch.onnx.export(self, obs, str(path), export_params=True, opset_version=11, verbose=False,
                          input_names=["obs"], output_names=["actions"], dynamic_axes={}, **kwargs)


def isaac_lab_actor():
    torch.manual_seed(35)
    dims = [IN, 128, 128, 128, OUT]
    layers = []
    for k, (i, o) in enumerate(zip(dims, dims[1:])):
        layers.append(torch.nn.Linear(i, o))
        if k < len(dims) - 2:
            layers.append(torch.nn.ELU())
    return OnnxPolicyExporter(torch.nn.Sequential(*layers), EmpiricalNormalization(IN)).eval()


def rsl_rl_model(path):
    """rsl_rl 6.1.0's MLPModel, exported as OnPolicyRunner.export_policy_to_onnx does."""
    import rsl_rl
    from importlib.metadata import version
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    assert version("rsl-rl-lib") == "6.1.0", f"rsl-rl-lib {version('rsl-rl-lib')}: the fixture is of 6.1.0"
    torch.manual_seed(61)
    obs = TensorDict({"policy": torch.zeros(4, IN)}, batch_size=[4])
    model = MLPModel(obs, {"actor": ["policy"]}, "actor", OUT, hidden_dims=[64, 32], activation="elu",
                     obs_normalization=True,
                     distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.8})
    model.train()
    g = torch.Generator().manual_seed(62)
    for _ in range(5):
        model.obs_normalizer.update(torch.randn(256, IN, generator=g) * torch.linspace(0.2, 3.0, IN)
                                    + torch.linspace(-1.0, 1.0, IN))
    model.eval()
    onnx_model = model.as_onnx()
    onnx_model.to("cpu")
    onnx_model.eval()
    torch.onnx.export(onnx_model, onnx_model.get_dummy_inputs(), str(path), export_params=True, opset_version=18,
                      verbose=False, input_names=onnx_model.input_names, output_names=onnx_model.output_names)
    return onnx_model


def ops_model(path):
    rng = np.random.default_rng(35)
    f32 = lambda a: np.asarray(a, dtype=np.float32)
    init = lambda name, a: numpy_helper.from_array(f32(a), name)
    w = [f32(rng.uniform(-0.3, 0.3, (i, o))) for i, o in [(IN, 64), (64, 32), (32, OUT)]]
    b = [f32(rng.uniform(-0.1, 0.1, o)) for o in (64, 32, OUT)]
    scale = f32(rng.uniform(0.5, 2.0, (1, IN)))
    shift = f32(rng.uniform(-0.3, 0.3, IN))
    nodes = [
        helper.make_node("Mul", ["obs", "scale"], ["scaled"], name="norm_mul"),
        helper.make_node("Constant", [], ["shift"], name="shift_const", value=numpy_helper.from_array(shift)),
        helper.make_node("Sub", ["scaled", "shift"], ["normed"], name="norm_sub"),
        helper.make_node("MatMul", ["normed", "w0"], ["mm0"], name="mm0"),
        helper.make_node("Add", ["mm0", "b0"], ["lin0"], name="add0"),
        helper.make_node("Tanh", ["lin0"], ["h0"], name="tanh0"),
        helper.make_node("Gemm", ["h0", "w1", "b1"], ["lin1"], name="gemm1"),
        helper.make_node("Relu", ["lin1"], ["h1"], name="relu1"),
        helper.make_node("Identity", ["h1"], ["h1_id"], name="identity"),
        helper.make_node("MatMul", ["h1_id", "w2"], ["mm2"], name="mm2"),
        helper.make_node("Add", ["b2", "mm2"], ["lin2"], name="add2"),
        helper.make_node("LeakyRelu", ["lin2"], ["actions"], name="leaky2", alpha=0.2),
    ]
    graph = helper.make_graph(
        nodes, "ops",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", IN])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["batch", OUT])],
        [init("scale", scale), init("w0", w[0]), init("b0", b[0]), init("w1", w[1]), init("b1", b[1]),
         init("w2", w[2]), init("b2", b[2])],
    )
    model = helper.make_model(graph, producer_name="make_onnx_fixture.py",
                              opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))


def observations(seed):
    """Observations as legged_gym scales them: velocities, gravity, command, joints, action."""
    rng = np.random.default_rng(seed)
    spread = np.concatenate([[1.0] * 9, [1.0, 0.5, 0.5], [0.4] * 12, [1.5] * 12, [1.0] * 12])
    return (rng.normal(0.0, 1.0, (CASES, IN)) * spread).astype(np.float32)


def ort_actions(path, obs, batched):
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    name = sess.get_inputs()[0].name
    if batched:
        return sess.run(None, {name: obs})[0]
    return np.concatenate([sess.run(None, {name: obs[k:k + 1]})[0] for k in range(len(obs))])


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("tests/fixtures/onnx")
    out.mkdir(parents=True, exist_ok=True)
    policy = isaac_lab_actor()
    policy.export(out / "isaac_lab_anymal.onnx")
    policy.export(out / "isaac_lab_anymal_opset11.onnx", dynamo=False)
    rsl = rsl_rl_model(out / "rsl_rl_6.1.0.onnx")
    ops_model(out / "ops.onnx")
    doc = {
        "made_by": "scripts/make_onnx_fixture.py",
        "versions": {"torch": torch.__version__, "onnx": onnx.__version__, "onnxruntime": ort.__version__,
                     "rsl-rl-lib": __import__("importlib.metadata").metadata.version("rsl-rl-lib")},
        "note": "obs: float32 network inputs (layout order, before the normaliser); "
                "actions: onnxruntime's outputs (CPUExecutionProvider), float32",
        "models": {},
    }
    models = [("isaac_lab_anymal.onnx", False), ("isaac_lab_anymal_opset11.onnx", False), ("ops.onnx", True),
              ("rsl_rl_6.1.0.onnx", False)]
    for k, (name, batched) in enumerate(models):
        obs = observations(100 + k)
        actions = ort_actions(out / name, obs, batched)
        if name != "ops.onnx":
            with torch.no_grad():
                torch_actions = (rsl if name.startswith("rsl_rl") else policy)(torch.from_numpy(obs)).numpy()
            print(f"{name}: onnxruntime against torch, largest difference {np.abs(actions - torch_actions).max():.2e}")
        m = onnx.load(str(out / name))
        doc["models"][name] = {
            "opset": [o.version for o in m.opset_import if o.domain in ("", "ai.onnx")][0],
            "ops": [n.op_type for n in m.graph.node],
            "obs": [[float(v) for v in row] for row in obs],
            "actions": [[float(v) for v in row] for row in actions.astype(np.float32)],
        }
    (out / "reference.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}/: " + ", ".join(name for name, _ in models) + " and reference.json")


if __name__ == "__main__":
    main()
