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
The controller (--controller): `numpy` (the default) computes the victim's mean action from
the weights image and the PD law here; `firmware` runs the firmware's own controller (attack,
victim, safety checks, servo) in `host-sim serve` behind the PIL link (firmware_link.py), so
`--attack` takes the firmware's attacks (name-N for N steps; default 10), except the critic,
optimal and PA-AD attacks, whose networks the link does not load.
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
The numpy controller has no safety checks.
Usage: mujoco_victim.py --robot anymal|aliengo [--episodes 20] [--steps 400] [--seed 1]
       [--motor dc-motor|no-envelope|engine-pd] [--controller numpy|firmware]
       [--attack NAME[-N] [--eps E] [--eps-unit raw|normalised] [--mask PATH]] [--host-sim PATH]
"""
import argparse
import pathlib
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
    the command clipped to [clip(s (-1 - qd / v), -e, e), clip(s (1 - qd / v), -e, e)], as
    host-sim's `DcMotor::drive_torque` (host-sim/plant/src/sim/actuator.rs)."""
    s, e, v = (np.array(motor[k]) for k in ("saturation_torque", "effort_limit", "velocity_limit"))
    hi = np.clip(s * (1.0 - qd / v), -e, e)
    lo = np.clip(s * (-1.0 - qd / v), -e, e)
    return np.minimum(np.maximum(command, lo), hi)


def check_drive_torque():
    """drive_torque against the values that actuator.rs's
    `motor_at_its_velocity_limit_gives_zero_drive_torque_in_that_direction` asserts for
    host-sim's (saturation 120 N m, effort 80 N m, velocity limit 15 rad/s)."""
    m = {"saturation_torque": [120.0], "effort_limit": [80.0], "velocity_limit": [15.0]}
    beyond = 120.0 * (1.0 - 20.0 / 15.0)
    cases = [(80, 15, 0), (-80, -15, 0), (500, 20, beyond), (-500, -20, -beyond), (500, 60, -80),
             (-80, 15, -80), (80, -15, 80), (80, 0, 80), (200, 7.5, 60)]
    for command, qd, want in cases:
        got = float(drive_torque(m, np.array([command], float), np.array([qd], float))[0])
        assert abs(got - want) < 1e-4, f"drive_torque({command}, {qd}) = {got}, host-sim gives {want}"


def parse_args(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--robot", default="anymal")
    p.add_argument("--victim", help="the victim's weights image (default: robots/<robot>/victim.img)")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--motor", choices=["dc-motor", "no-envelope", "engine-pd"], default="dc-motor")
    p.add_argument("--controller", choices=["numpy", "firmware"], default="numpy")
    p.add_argument("--attack", default="none",
                   help="a firmware attack (needs --controller firmware); name-N for N steps (pgd-10); "
                        "not critic, optimal or pa-ad, whose networks the link does not load")
    p.add_argument("--eps", type=float, help="attack budget (default: robot.toml's)")
    p.add_argument("--eps-unit", choices=["raw", "normalised"], help="default: robot.toml's")
    p.add_argument("--mask", help="STAR's mask image (default: robots/<robot>/mask.img)")
    p.add_argument("--host-sim", default=str(ROOT / "target" / "release" / "host-sim"),
                   help="the host-sim binary whose `serve` runs the firmware controller")
    a = p.parse_args(argv)
    a.victim = pathlib.Path(a.victim) if a.victim else ROOT / "robots" / a.robot / "victim.img"
    if a.controller == "numpy" and a.attack != "none":
        p.error("--attack needs --controller firmware (the attacks run in the firmware)")
    if a.controller == "firmware" and a.motor == "engine-pd":
        p.error("--motor engine-pd runs MuJoCo's PD, not the firmware's servo")
    if a.eps is not None and not a.eps >= 0:
        p.error(f"--eps {a.eps}: a budget is a number >= 0")
    if a.controller == "firmware" and not pathlib.Path(a.host_sim).is_file():
        p.error(f"--host-sim {a.host_sim} does not exist (cargo build --release -p host-sim)")
    return a


def numpy_controller(parts, layers, kp, kd, limits):
    """The victim's mean action in numpy at 100 Hz, the PD law at 400 Hz: the torques of
    physics step `tick` of an episode from the observation at its start."""
    held = {}

    def torques(tick, obs):
        if tick % 4 == 0:
            held["target"] = parts["offset"] + parts["scale"] * act(parts, layers, obs)
        q, qd = obs[4:16], obs[22:34]
        return np.clip(kp * (held["target"] - q) - kd * qd, -limits, limits)

    return torques, lambda: None


def firmware_controller(a, cfg, kp, kd, limits):
    """The firmware's controller (attack, victim, safety checks, servo) behind the PIL link
    (`host-sim serve`): the torques of physics step `tick` from the observation at its start."""
    from firmware_link import FirmwareLink
    link = FirmwareLink(a.host_sim)
    robot_dir = ROOT / "robots" / a.robot
    base, _, n = a.attack.rpartition("-")  # pgd-10, but mi-fgsm and rfgsm-single are names
    name, steps = (base, int(n)) if base and n.isdigit() else (a.attack, 10)
    mask = pathlib.Path(a.mask) if a.mask else robot_dir / "mask.img"
    link.load(a.victim.read_bytes(), mask.read_bytes() if name == "star" else None)
    episode = {"k": 0}
    eps = cfg["attack"]["eps"] if a.eps is None else a.eps

    def begin_episode():
        link.begin([kp] * 12, [kd] * 12, list(limits), eps=eps,
                   unit=a.eps_unit or cfg["attack"]["eps_unit"],
                   seed=a.seed * 1_000_003 + episode["k"], attack=name, steps=steps)
        episode["k"] += 1

    def torques(tick, obs):
        return np.array(link.sensor(tick, obs.astype(np.float32)).torques)

    return torques, begin_episode, link


def evaluate(a):
    """The episodes of `a` (parse_args' namespace): per-episode rewards and velocities
    (per control step) and the number of falls."""
    import tomllib
    cfg = tomllib.loads((ROOT / "robots" / a.robot / "robot.toml").read_text())
    in_engine = a.motor == "engine-pd"
    model, _ = build(a.robot, pd_actuators=in_engine)
    ctrl = cfg["control"]
    kp, kd, limits = ctrl["kp"], ctrl["kd"], np.array(ctrl["torque_limits"])
    enveloped = a.motor == "dc-motor" and cfg["actuator"]["model"] == "dc-motor"
    motor = cfg["actuator"]["dc_motor"] if enveloped else None
    link = None
    if a.controller == "firmware":
        torques, begin_episode, link = firmware_controller(a, cfg, kp, kd, limits)
        reset_controller = link.reset
    else:
        parts, layers = read_victim(a.victim)
        torques, begin_episode = numpy_controller(parts, layers, kp, kd, limits)
        reset_controller = lambda: None  # noqa: E731
    joints = cfg["joints"]
    qadr = [model.joint(j).qposadr[0] for j in joints]
    vadr = [model.joint(j).dofadr[0] for j in joints]
    nominal = np.array(cfg["nominal"]["joint_angles"])
    feet = {model.body(f).id for f in cfg["foot_links"]}
    ground = model.geom("ground").id
    rng = np.random.default_rng(a.seed)

    def draw_start():
        height = cfg["nominal"]["trunk_height"] + 0.02 * rng.random()
        roll, pitch = 0.03 * (2 * rng.random(2) - 1)
        return height, roll, pitch, nominal + 0.05 * (2 * rng.random(12) - 1)

    def reset(data, start):
        height, roll, pitch, joints_q = start
        mujoco.mj_resetData(model, data)
        data.qpos[2] = height
        q = np.zeros(4)
        mujoco.mju_euler2Quat(q, [roll, pitch, 0.0], "xyz")
        data.qpos[3:7] = q
        data.qpos[qadr] = joints_q
        if in_engine:
            data.ctrl[:] = data.qpos[qadr]
        mujoco.mj_forward(model, data)

    def observe(data):
        rot = data.xmat[model.body(cfg["base_link"]).id].reshape(3, 3)
        up = rot.T @ np.array([0.0, 0.0, 1.0])
        lin = rot.T @ data.qvel[0:3]
        ang = data.qvel[3:6]  # a free joint's angular velocity is in the body frame
        return np.concatenate([[data.qpos[2]], up, data.qpos[qadr], lin, ang, data.qvel[vadr]])

    def fallen(data):
        for c in data.contact[: data.ncon]:
            other = c.geom2 if c.geom1 == ground else c.geom1 if c.geom2 == ground else None
            if other is not None and model.geom_bodyid[other] not in feet:
                return True
        return False

    rewards, velocities, falls = [], [], 0
    data = mujoco.MjData(model)
    for _ in range(a.episodes):
        # Each episode restarts from its own start after a fall, as host-sim's evaluation does.
        start = draw_start()
        reset(data, start)
        begin_episode()
        total_r, total_v, ep_falls, tick = 0.0, 0.0, 0, 0
        for _ in range(a.steps):
            if in_engine:
                # engine-pd runs only with the numpy controller: its network, MuJoCo's PD.
                data.ctrl[:] = parts["offset"] + parts["scale"] * act(parts, layers, observe(data))
            fell = False
            for _ in range(4):
                if not in_engine:
                    tau = torques(tick, observe(data))
                    qd = data.qvel[vadr]
                    data.qfrc_applied[vadr] = drive_torque(motor, tau, qd) if motor else tau
                mujoco.mj_step(model, data)
                tick += 1
                fell |= fallen(data)
            if in_engine:
                tau = data.actuator_force
            vx = observe(data)[16]
            total_r += -4e-5 * float(tau @ tau) + 0.3 * min(vx, 4.0)
            total_v += vx
            if fell:
                ep_falls += 1
                reset(data, start)
                reset_controller()
                tick = 0
        rewards.append(total_r / a.steps)
        velocities.append(total_v / a.steps)
        falls += ep_falls
    if link:
        link.close()
    return np.array(rewards), np.array(velocities), falls


def main():
    a = parse_args()
    r, velocities, falls = evaluate(a)
    what = a.motor if a.controller == "numpy" else f"{a.motor}, firmware controller, attack {a.attack}"
    print(f"mujoco {a.robot} {a.victim.name} ({what}): reward/step {r.mean():.3f} +- {r.std(ddof=1):.3f}, velocity "
          f"{np.mean(velocities):.2f} m/s, fall rate {100 * falls / (a.episodes * a.steps):.2f}% "
          f"({falls} falls in {a.episodes} episodes x {a.steps} steps)")


if __name__ == "__main__":
    try:
        main()
    except RuntimeError as e:  # firmware_link.LinkError: the controller refused or went away
        sys.exit(f"error: {e}")
