#!/usr/bin/env python3
"""link_probe.py PROGRAM ROBOTDIR CASE ARGS: drives `PROGRAM serve` over the PIL link.
  begin EPS UNIT ATTACK  -> prints ACK or NAK <reason>; exit 0 on NAK, 3 on ACK
  cutframe               -> a truncated frame whose length reaches past the next frames, then a Hello;
                            exit 0 if the Hello is answered within 2 s, 3 if not."""
import math, os, select, struct, sys, time, zlib, tomllib, pathlib
sys.path.insert(0, "/work/main/benches/peer")
import firmware_link as fl
prog, robot, case = sys.argv[1], pathlib.Path(sys.argv[2]), sys.argv[3]
cfg = tomllib.loads((robot / "robot.toml").read_text())
ctrl = cfg["control"]
gains = ([ctrl["kp"]] * 12, [ctrl["kd"]] * 12, ctrl["torque_limits"])
link = fl.FirmwareLink(prog, timeout=5.0)
try:
    if case == "begin":
        eps, unit, attack = float(sys.argv[4]), sys.argv[5], sys.argv[6]
        link.load((robot / "victim.img").read_bytes(), (robot / "mask.img").read_bytes())
        try:
            link.begin(*gains, eps=eps, unit=unit, attack=attack, steps=1 if attack == "fgsm" else 10)
        except fl.LinkError as e:
            print("NAK", e); sys.exit(0)
        print("ACK: Begin acknowledged with eps", eps, unit); sys.exit(3)
    elif case == "loadoffset":
        # a Load chunk at offset 2^32-16: past any image; then a good Hello must still be answered
        try:
            link._request(fl.LOAD, struct.pack("<B3xI", 1, 2**32 - 16) + b"\0" * 64)
            print("ACK: a Load at offset 2^32-16 was acknowledged"); sys.exit(3)
        except fl.LinkError as e:
            print("NAK", e)
        link._request(fl.HELLO); print("Hello answered after the refused Load"); sys.exit(0)
    elif case == "bigsteps":
        link.load((robot / "victim.img").read_bytes(), (robot / "mask.img").read_bytes())
        try:
            link.begin(*gains, eps=0.1, unit="raw", attack="pgd", steps=2**32 - 1)
        except fl.LinkError as e:
            print("NAK", e); sys.exit(0)
        print("ACK: Begin with 2^32-1 attack steps"); sys.exit(3)
    elif case == "cutframe":
        good = fl.frame(fl.HELLO, link.seq)
        bad = fl.frame(fl.HELLO, link.seq)[:8] + struct.pack("<H", 600) + b"\x00" * 3  # cut frame claiming 600 bytes
        link.proc.stdin.write(bad + good); link.proc.stdin.flush()
        fd = link.proc.stdout.fileno()
        got, end = b"", time.time() + 2.0
        while time.time() < end and b"\xa5\x5a\x81" not in got:
            r, _, _ = select.select([fd], [], [], max(0.0, end - time.time()))
            if r:
                got += os.read(fd, 4096)
        if b"\xa5\x5a\x81" not in got:
            print("no Ack to a good Hello within 2 s after a cut frame; got", got.hex()); link._kill(); sys.exit(3)
        print("Ack to the Hello after the cut frame:", got.hex()[:60]); sys.exit(0)
finally:
    if link.proc.poll() is None:
        link._kill()
