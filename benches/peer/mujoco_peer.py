#!/usr/bin/env python3
"""MuJoCo peer of host-sim's physics bench (`cargo bench -p host-sim --bench physics`).

Loads the same URDF through MuJoCo's URDF compiler and rebuilds what host-sim simulates:
a free-floating base, flat ground, Coulomb friction from robot.toml (ground.friction), the
motor table's armature and joint friction, the
2.5 ms step, the PD law `tau = kp (q* - q) - kd qd` clamped to the torque limits (position
actuators with kp and kv, force-limited), robot geoms colliding with the ground only (no
self-collision, as host-sim), and the nominal pose from robot.toml. It settles 400 steps
standing, then times `mj_step` over --steps steps (engine only: the PD runs inside MuJoCo,
no Python per step) and prints one line: `mujoco <robot> <steps/s>`.

Optional: needs `pip install mujoco`; without it, it says so and exits 0 (the driver then
skips the ratio). Usage: mujoco_peer.py --robot anymal|aliengo [--steps N]
"""
import argparse
import pathlib
import sys
import time
import tomllib

try:
    import mujoco
except ImportError:
    print("mujoco not installed (pip install mujoco): peer skipped")
    sys.exit(0)

ROOT = pathlib.Path(__file__).resolve().parents[2]


def build(robot: str, pd_actuators: bool = True):
    """The MuJoCo model and data of `robot`, standing in the nominal pose. With
    `pd_actuators` the PD law runs inside the engine (force-limited position actuators);
    without, the model has no actuators and the caller applies joint torques itself."""
    d = ROOT / "robots" / robot
    cfg = tomllib.loads((d / "robot.toml").read_text())
    spec = mujoco.MjSpec.from_file(str(d / cfg["urdf"]))
    spec.option.timestep = 0.0025
    spec.option.gravity = [0.0, 0.0, -9.81]
    friction = cfg["ground"]["friction"]
    base = spec.body(cfg["base_link"])
    base.add_freejoint()
    base.pos = [0.0, 0.0, cfg["nominal"]["trunk_height"]]
    # Robot geoms collide with the ground only (contype 1 meets conaffinity 2 and back).
    for g in spec.geoms:
        g.contype, g.conaffinity = 1, 2
        g.friction = [friction, 0.005, 0.0001]
    ground = spec.worldbody.add_geom()
    ground.name = "ground"
    ground.type = mujoco.mjtGeom.mjGEOM_PLANE
    ground.size = [0.0, 0.0, 1.0]
    ground.contype, ground.conaffinity = 2, 1
    ground.friction = [friction, 0.005, 0.0001]
    # The dc-motor table's armature and joint friction (robot.toml [actuator.dc_motor]). Its
    # torque-speed envelope has no MuJoCo actuator: the speed bench leaves it out, and
    # mujoco_victim.py applies it to the torques it computes (pd_actuators=False).
    motor = cfg.get("actuator", {}).get("dc_motor")
    if motor and cfg["actuator"].get("model") == "dc-motor":
        for k, name in enumerate(cfg["joints"]):
            j = spec.joint(name)
            j.armature = motor["armature"][k]
            j.frictionloss = motor["coulomb_friction"][k]
            j.damping = [motor["viscous_friction"][k], 0.0, 0.0]
    ctrl = cfg["control"]
    for name, limit in zip(cfg["joints"], ctrl["torque_limits"] if pd_actuators else []):
        act = spec.add_actuator()
        act.name, act.target = f"pd_{name}", name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=ctrl["kp"], kv=ctrl["kd"])
        act.forcelimited = True
        act.forcerange = [-limit, limit]
    model = spec.compile()
    data = mujoco.MjData(model)
    nominal = cfg["nominal"]["joint_angles"]
    for k, name in enumerate(cfg["joints"]):
        data.qpos[model.joint(name).qposadr[0]] = nominal[k]
    if pd_actuators:
        data.ctrl[:] = nominal
    return model, data


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--robot", default="anymal")
    p.add_argument("--steps", type=int, default=20000)
    a = p.parse_args()
    model, data = build(a.robot)
    mujoco.mj_step(model, data, nstep=400)
    height = data.qpos[2]
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=a.steps)
    dt = time.perf_counter() - t0
    print(f"mujoco {a.robot} {a.steps / dt:.0f} steps/s (base height {height:.3f} m after settling, "
          f"{data.ncon} contacts)")


if __name__ == "__main__":
    main()
