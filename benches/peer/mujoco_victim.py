#!/usr/bin/env python3
"""The shipped victim in MuJoCo: an independent-engine check of the gait.

Builds the robot as mujoco_peer.py does, reads robots/<robot>/victim.img (the weights image
format of firmware/src/image.rs: 56-byte header, then obs_mean, obs_var, out_offset,
out_scale, out_std and each layer's row-major weights and biases), and runs the paper's loop:
- the policy at 100 Hz on the 34-value observation (base height, up axis in the body frame,
  joint angles, body linear and angular velocity, joint velocities), normalised by the
  image's statistics, LeakyReLU 0.01, mean action;
- targets = nominal + 0.3 * action, held by the PD actuators at 400 Hz;
- the reward -4e-5 sum(tau^2) + 0.3 min(v_x, 4), and a fall = any non-foot body touching
  the ground (then the episode restarts, as host-sim's evaluation does).
Starts: the nominal pose with host-sim's start ranges (joints +-0.05 rad, height 0..2 cm,
roll and pitch +-0.03 rad), drawn by numpy: the same distribution, not the same draws.
The motors (--motor):
- `dc-motor` (the default): the PD law `kp (q* - q) - kd qd`, clamped to the torque limits,
  computed here on every 2.5 ms step from the state at its start (as the firmware's servo
  does), then the robot.toml [actuator.dc_motor] torque-speed line at that speed (host-sim's
  `DcMotor::drive_torque`), applied as a joint force; the joint friction and armature are in
  the model.
- `no-envelope`: the same PD, computed here, without the torque-speed line (the torque
  limits alone bound it).
- `engine-pd`: the PD as force-limited position actuators inside MuJoCo, with no
  torque-speed envelope (stronger motors than host-sim's at speed).
Not modelled here: the firmware's safety checks.
Usage: mujoco_victim.py --robot anymal|aliengo [--episodes 20] [--steps 400] [--seed 1]
       [--motor dc-motor|no-envelope|engine-pd]
"""
import argparse
import struct
import sys

import numpy as np

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from mujoco_peer import ROOT, build, mujoco  # noqa: E402  (mujoco_peer exits if absent)


def read_victim(path):
    raw = path.read_bytes()
    n = struct.unpack_from("<H", raw, 14)[0]
    widths = struct.unpack_from("<8I", raw, 16)[:n]
    count = struct.unpack_from("<I", raw, 48)[0]
    body = np.frombuffer(raw, dtype="<f4", count=count, offset=56).astype(np.float64)
    i, o = widths[0], widths[-1]
    parts, at = {}, 0
    for name, size in [("mean", i), ("var", i), ("offset", o), ("scale", o), ("std", o)]:
        parts[name] = body[at:at + size]
        at += size
    layers = []
    for a, b in zip(widths[:-1], widths[1:]):
        w = body[at:at + a * b].reshape(b, a)
        at += a * b
        layers.append((w, body[at:at + b]))
        at += b
    return parts, layers


def act(parts, layers, obs):
    h = (obs - parts["mean"]) / np.sqrt(parts["var"] + 1e-8)
    for k, (w, b) in enumerate(layers):
        h = w @ h + b
        if k + 1 < len(layers):
            h = np.where(h > 0, h, 0.01 * h)
    return h


def drive_torque(motor, command, qd):
    """The DC motor's torque-speed line at full supply in both directions, per joint (N m):
    the command clipped to [clip(s (-1 - qd / v), -e, e), clip(s (1 - qd / v), -e, e)]."""
    s, e, v = (np.array(motor[k]) for k in ("saturation_torque", "effort_limit", "velocity_limit"))
    hi = np.clip(s * (1.0 - qd / v), -e, e)
    lo = np.clip(s * (-1.0 - qd / v), -e, e)
    return np.minimum(np.maximum(command, lo), hi)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--robot", default="anymal")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--motor", choices=["dc-motor", "no-envelope", "engine-pd"], default="dc-motor")
    a = p.parse_args()
    import tomllib
    cfg = tomllib.loads((ROOT / "robots" / a.robot / "robot.toml").read_text())
    parts, layers = read_victim(ROOT / "robots" / a.robot / "victim.img")
    in_engine = a.motor == "engine-pd"
    model, _ = build(a.robot, pd_actuators=in_engine)
    ctrl = cfg["control"]
    kp, kd, limits = ctrl["kp"], ctrl["kd"], np.array(ctrl["torque_limits"])
    enveloped = a.motor == "dc-motor" and cfg["actuator"]["model"] == "dc-motor"
    motor = cfg["actuator"]["dc_motor"] if enveloped else None
    joints = cfg["joints"]
    qadr = [model.joint(j).qposadr[0] for j in joints]
    vadr = [model.joint(j).dofadr[0] for j in joints]
    nominal = np.array(cfg["nominal"]["joint_angles"])
    feet = {model.body(f).id for f in cfg["foot_links"]}
    ground = model.geom("ground").id
    rng = np.random.default_rng(a.seed)

    def reset(data):
        mujoco.mj_resetData(model, data)
        data.qpos[2] = cfg["nominal"]["trunk_height"] + 0.02 * rng.random()
        roll, pitch = 0.03 * (2 * rng.random(2) - 1)
        q = np.zeros(4)
        mujoco.mju_euler2Quat(q, [roll, pitch, 0.0], "xyz")
        data.qpos[3:7] = q
        data.qpos[qadr] = nominal + 0.05 * (2 * rng.random(12) - 1)
        if in_engine:
            data.ctrl[:] = data.qpos[qadr]
        mujoco.mj_forward(model, data)

    def observe(data):
        rot = data.xmat[model.body(cfg["base_link"]).id].reshape(3, 3)
        up = rot.T @ np.array([0.0, 0.0, 1.0])
        lin = rot.T @ data.qvel[0:3]
        ang = data.qvel[3:6]  # a free joint's angular velocity is in the body frame
        return np.concatenate([[data.qpos[2]], up, data.qpos[qadr], lin, ang, data.qvel[vadr]]), lin[0]

    def fallen(data):
        for c in data.contact[: data.ncon]:
            other = c.geom2 if c.geom1 == ground else c.geom1 if c.geom2 == ground else None
            if other is not None and model.geom_bodyid[other] not in feet:
                return True
        return False

    rewards, velocities, falls = [], [], 0
    data = mujoco.MjData(model)
    for _ in range(a.episodes):
        reset(data)
        total_r, total_v, ep_falls = 0.0, 0.0, 0
        for _ in range(a.steps):
            obs, _ = observe(data)
            target = parts["offset"] + parts["scale"] * act(parts, layers, obs)
            if in_engine:
                data.ctrl[:] = target
            fell = False
            for _ in range(4):
                if not in_engine:
                    q, qd = data.qpos[qadr], data.qvel[vadr]
                    tau = np.clip(kp * (target - q) - kd * qd, -limits, limits)
                    data.qfrc_applied[vadr] = drive_torque(motor, tau, qd) if motor else tau
                mujoco.mj_step(model, data)
                fell |= fallen(data)
            _, vx = observe(data)
            if in_engine:
                tau = data.actuator_force
            total_r += -4e-5 * float(tau @ tau) + 0.3 * min(vx, 4.0)
            total_v += vx
            if fell:
                ep_falls += 1
                reset(data)
        rewards.append(total_r / a.steps)
        velocities.append(total_v / a.steps)
        falls += ep_falls
    r = np.array(rewards)
    print(f"mujoco {a.robot} victim ({a.motor}): reward/step {r.mean():.3f} +- {r.std(ddof=1):.3f}, velocity "
          f"{np.mean(velocities):.2f} m/s, fall rate {100 * falls / (a.episodes * a.steps):.2f}% "
          f"({falls} falls in {a.episodes} episodes x {a.steps} steps)")


if __name__ == "__main__":
    main()
