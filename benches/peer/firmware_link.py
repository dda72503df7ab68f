#!/usr/bin/env python3
"""A Python client of the PIL link (firmware/LINK.md): drive the firmware's controller from
a plant in any simulator.

`FirmwareLink(program)` starts `program serve` (a host-sim binary: the firmware's controller
behind the link on stdin/stdout, built for this machine), uploads the weights images, and
then answers each physics step's observation with the controller's torques: the control
tick (attack, victim, safety checks) on every 4th step, the PD servo on every step, exactly
as `host-sim run`, `pil` and the MCU run them. Stop-and-wait, one request in flight; a
`Nak` raises `LinkError` with its reason and detail.

    link = FirmwareLink("target/release/host-sim")
    link.load(victim_bytes, mask_bytes)
    link.begin(kp, kd, torque_limits, eps=0.025, unit="raw", seed=1, attack="fgsm")
    out = link.sensor(tick, obs)          # out.torques, out.action, out.perturbation, ...

`python3 firmware_link.py` checks the frame encoder against LINK.md's example;
`python3 firmware_link.py --smoke target/debug/host-sim` also runs a checked session (CI).
"""
import os
import select
import struct
import subprocess
import zlib
from dataclasses import dataclass

SYNC = b"\xa5\x5a"
VERSION = 3
LOAD_CHUNK = 1024
NAME_LEN = 16
HELLO, LOAD, COMMIT, BEGIN, RESET, SENSOR = 1, 2, 3, 4, 5, 6
ACK, COMMAND, NAK = 0x81, 0x82, 0x83
NAK_REASONS = {1: "crc", 2: "version", 3: "oversize", 4: "out of order", 5: "unknown type",
               6: "bad length", 7: "wrong state", 8: "bad content"}
REQUESTS = {HELLO: "Hello", LOAD: "Load", COMMIT: "Commit", BEGIN: "Begin", RESET: "Reset",
            SENSOR: "Sensor"}
# Begin's Nak details (firmware/LINK.md; firmware/src/link/node.rs `begin_error`).
BEGIN_DETAILS = {1: "malformed", 2: "bad gains or limits", 3: "STAR without a mask",
                 4: "mask rejected", 5: "unknown attack name", 6: "zero steps",
                 7: "more than 100 steps", 8: "unknown budget unit", 9: "timing mode with 0 cycles per step",
                 10: "the attack needs a network the link does not load",
                 11: "eps not a finite number in [0, 100]"}
# Flags of a Command.
FLAG_CONTROL, FLAG_SAFE = 1, 2


class LinkError(RuntimeError):
    """The controller refused a request, or the link broke."""


def frame(kind, seq, payload=b""):
    """One frame: sync, type, version, sequence number, length, payload, CRC-32."""
    body = struct.pack("<BBIH", kind, VERSION, seq, len(payload)) + payload
    return SYNC + body + struct.pack("<I", zlib.crc32(body))


@dataclass
class Command:
    """The controller's answer to one sensor frame (physics step)."""
    tick: int
    flags: int
    fault: int
    torques: tuple      # 12 joint torques (N m), clamped to the limits
    action: tuple       # 12 (zero unless a control tick ran)
    targets: tuple      # 12 joint targets (rad)
    perturbation: tuple  # 34, what the attack added to the observation

    @property
    def control(self):
        return bool(self.flags & FLAG_CONTROL)

    @property
    def safe(self):
        return bool(self.flags & FLAG_SAFE)


class FirmwareLink:
    """`program serve` and its link; kills and reaps the process on close, on any failure to
    start, and when a request fails."""

    def __init__(self, program, timeout=10.0):
        try:
            self.proc = subprocess.Popen([str(program), "serve"], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE)
        except OSError as e:
            raise LinkError(f"starting `{program} serve`: {e}") from e
        self.timeout = timeout
        self.seq = 0
        try:
            ack = self._request(HELLO)
            if ack[0] != VERSION:
                raise LinkError(f"the controller speaks protocol version {ack[0]}, this client {VERSION}")
            # The largest policy image (a victim's, or an imported policy's) it holds.
            self.policy_capacity = ack[2]
        except BaseException:
            self._kill()
            raise

    def close(self):
        """Closes the link: the controller exits when its input ends (killed if it does not)."""
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(timeout=self.timeout)
            except (OSError, subprocess.TimeoutExpired):
                self._kill()

    def _kill(self):
        self.proc.kill()
        self.proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def load(self, victim, mask=None):
        """Uploads the policy's weights image (a victim image, or an imported policy's shaped
        image from `host-sim import`) and STAR's mask image, then commits them."""
        if len(victim) > self.policy_capacity:
            raise LinkError(f"the policy image is {len(victim)} bytes; the controller holds "
                            f"{self.policy_capacity}")
        for slot, image in ((1, victim), (2, mask)):
            for offset in range(0, len(image or b""), LOAD_CHUNK):
                chunk = image[offset:offset + LOAD_CHUNK]
                self._request(LOAD, struct.pack("<B3xI", slot, offset) + chunk)
        self._request(COMMIT)

    def begin(self, kp, kd, torque_limits, eps=0.0, unit="raw", seed=1, attack="none", steps=1):
        """Starts an episode: the PD gains and limits (12 each), the attack (a firmware name,
        its step count: 1 for single-step attacks) and its budget (`unit` raw or normalised),
        and the attack's RNG seed. Attacks with a network of their own other than STAR's mask
        (critic, optimal, pa-ad) are refused: the link loads only the victim and the mask."""
        name = attack.encode()
        if len(name) > NAME_LEN:
            raise LinkError(f"attack name {attack!r} is longer than {NAME_LEN} bytes")
        payload = struct.pack("<12f12f12ffQIBB2xIIIB", *kp, *kd, *torque_limits, eps, seed, steps,
                              0, {"normalised": 0, "raw": 1}[unit], 0, 0, 0, len(name))
        self._request(BEGIN, payload + name.ljust(NAME_LEN, b"\0"))

    def reset(self):
        """Restarts controller and attack (the episode's start, after a fall)."""
        self._request(RESET)

    def sensor(self, tick, obs):
        """One physics step: the 34 raw observation values at its start; the torques to apply."""
        p = self._request(SENSOR, struct.pack("<Q34f", tick, *obs))
        tick_, flags, fault, _, _, _ = struct.unpack_from("<QBBHII", p)
        if tick_ != tick:
            raise LinkError(f"the controller answered tick {tick_} to tick {tick}")
        floats = struct.unpack_from("<70f", p, 20)
        return Command(tick_, flags, fault, floats[0:12], floats[12:24], floats[24:36], floats[36:70])

    def _request(self, kind, payload=b""):
        """Sends one request; returns the payload of its Command, or its Ack's 4 u32. A Nak
        raises LinkError; the next request then carries the number the controller expects."""
        try:
            self.proc.stdin.write(frame(kind, self.seq, payload))
            self.proc.stdin.flush()
        except OSError as e:
            raise LinkError(f"writing {REQUESTS.get(kind, kind)}: {e} ({self._status()})") from e
        rkind, seq, reply = self._read_frame()
        if rkind == NAK:
            reason, detail, expected = reply[0], reply[1], struct.unpack_from("<I", reply, 4)[0]
            # A frame-level refusal (CRC, version, length) or an out-of-order one: the
            # controller did not take the frame and says which number it expects.
            self.seq = expected if reason in (1, 2, 3, 4) else (self.seq + 1) % 2**32
            why = BEGIN_DETAILS.get(detail, detail) if kind == BEGIN and reason == 8 else detail
            raise LinkError(f"the controller refused {REQUESTS.get(kind, kind)}: "
                            f"{NAK_REASONS.get(reason, reason)} ({why})")
        if seq != self.seq:
            raise LinkError(f"reply to frame {seq}, expected {self.seq}")
        self.seq = (self.seq + 1) % 2**32
        want = COMMAND if kind == SENSOR else ACK
        if rkind != want or (rkind == ACK and reply[0] != kind):
            raise LinkError(f"unexpected reply of type {rkind:#04x} to {REQUESTS.get(kind, kind)}")
        if rkind == ACK:
            return struct.unpack_from("<4I", reply, 4)
        return reply

    def _read_frame(self):
        head = self._read(10)
        if head[:2] != SYNC:
            raise LinkError(f"not a frame from the controller: {head.hex()}")
        kind, version, seq, n = struct.unpack_from("<BBIH", head, 2)
        payload = self._read(n)
        (crc,) = struct.unpack("<I", self._read(4))
        if version != VERSION or crc != zlib.crc32(head[2:] + payload):
            raise LinkError("corrupt frame from the controller")
        return kind, seq, payload

    def _read(self, n):
        """Exactly `n` bytes from the controller, each within the timeout."""
        data = b""
        fd = self.proc.stdout.fileno()
        while len(data) < n:
            ready, _, _ = select.select([fd], [], [], self.timeout)
            if not ready:
                self._kill()
                raise LinkError(f"link stall: no answer within {self.timeout} s (controller killed)")
            chunk = os.read(fd, n - len(data))
            if not chunk:
                raise LinkError(f"the controller exited ({self._status()})")
            data += chunk
        return data

    def _status(self):
        try:
            return f"status {self.proc.wait(timeout=1)}"
        except subprocess.TimeoutExpired:
            return "still running"


def smoke(program):
    """A session with `program serve` (CI): the shipped ANYmal images, a refused Begin, then
    8 physics steps each of no attack, STAR and PGD-10 from the standing observation, then an
    out-of-order frame. Checks the replies' ticks and control flags, finite torques within
    the limits, perturbations only under attack, the same bits from the same seed, and the
    recovery from the refused frame."""
    import math
    import pathlib
    import tomllib
    robot = pathlib.Path(__file__).resolve().parents[2] / "robots" / "anymal"
    cfg = tomllib.loads((robot / "robot.toml").read_text())
    ctrl, nominal = cfg["control"], cfg["nominal"]
    limits = ctrl["torque_limits"]
    obs = [nominal["trunk_height"], 0.0, 0.0, 1.0, *nominal["joint_angles"]] + [0.0] * 18
    gains = ([ctrl["kp"]] * 12, [ctrl["kd"]] * 12, limits)
    with FirmwareLink(program) as link:
        link.load((robot / "victim.img").read_bytes(), (robot / "mask.img").read_bytes())
        try:
            link.begin(*gains, attack="bogus")
            raise AssertionError("an unknown attack was accepted")
        except LinkError as e:
            assert "unknown attack name" in str(e), e
        runs = {}
        for attack in ["none", "star", "pgd", "pgd"]:
            link.begin(*gains, eps=0.1, unit="raw", seed=7, attack=attack, steps=10)
            replies = [link.sensor(tick, obs) for tick in range(8)]
            for tick, out in enumerate(replies):
                assert out.tick == tick and out.control == (tick % 4 == 0) and not out.safe, out
                assert all(math.isfinite(t) and abs(t) <= lim for t, lim in zip(out.torques, limits)), out
                hit = any(x != 0.0 for x in out.perturbation)
                assert hit == (attack != "none" and out.control), (attack, tick, out.perturbation)
            if attack in runs:
                assert runs[attack] == replies, f"{attack}: the same seed gave other bits"
            runs[attack] = replies
        link.reset()
        # An out-of-order frame is refused, and the next request carries the expected number.
        link.seq += 5
        try:
            link.reset()
            raise AssertionError("an out-of-order frame was accepted")
        except LinkError as e:
            assert "out of order" in str(e), e
        link.reset()
    print(f"link session with `{program} serve`: Begin refused with its reason; none, STAR and "
          "PGD-10 answered 8 steps each, in bounds, the same bits twice; an out-of-order frame "
          "refused and the link resynchronised")


if __name__ == "__main__":
    import sys
    example = bytes.fromhex("A55A0103070000000000" "D2F56585")
    assert frame(HELLO, 7) == example, frame(HELLO, 7).hex()
    print("frame encoder matches firmware/LINK.md's example")
    if len(sys.argv) == 3 and sys.argv[1] == "--smoke":
        smoke(sys.argv[2])
    elif len(sys.argv) > 1:
        sys.exit("usage: firmware_link.py [--smoke PATH-TO-host-sim]")
