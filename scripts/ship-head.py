#!/usr/bin/env python3
"""Ships a trained learned-attack head (train-adversary --kind optimal|pa-ad): copies the
output folder into robots/<robot>/ as <kind>.img with training/<kind>_{checkpoint.bin,
curve.csv}, and writes <kind>.manifest.json: the trainer's own, plus where it lives and how it
was actually run (a key the shipped part sets is not taken from the trainer's). The robot's
candidate folder for the kind (candidates/<kind>-wip/), which this run continued, is removed.
Usage: scripts/ship-head.py ROBOT TRAIN_DIR "HOW IT WAS ACTUALLY RUN" [CODE_COMMIT]
CODE_COMMIT is the commit whose build trained it (default: HEAD).
"""
import json
import pathlib
import shutil
import subprocess
import sys

if len(sys.argv) not in (4, 5):
    sys.exit(__doc__)
robot, train_dir, how = sys.argv[1], pathlib.Path(sys.argv[2]), sys.argv[3]
root = pathlib.Path(__file__).resolve().parent.parent
dest = root / "robots" / robot
manifest = json.loads((train_dir / "manifest.json").read_text())
kind = manifest["kind"]
what = {
    "optimal": "optimal-attack adversary (ATLA): head 34 -> 64 -> 64 -> 64 -> 34, eta = eps tanh(head(s)), "
               "weights image kind 4",
    "pa-ad": "PA-AD director: head 34 -> 64 -> 64 -> 64 -> 12 (a direction in action space), realised by "
             f"{manifest['config']['realiser_steps']} sign steps on d . mu(s'), weights image kind 5",
}[kind]
shutil.copyfile(train_dir / f"{kind}.img", dest / f"{kind}.img")
shutil.copyfile(train_dir / "checkpoint.bin", dest / "training" / f"{kind}_checkpoint.bin")
shutil.copyfile(train_dir / "curve.csv", dest / "training" / f"{kind}_curve.csv")
commit = sys.argv[4] if len(sys.argv) > 4 else subprocess.run(
    ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True, check=True).stdout.strip()
shipped = {
    "artifact": f"robots/{robot}/{kind}.img",
    "what": f"{what}, trained against robots/{robot}/victim.img with eps in {manifest['eps_unit']} units",
    "how_it_was_actually_run": how,
    "code_commit": commit,
    "resume": f"robots/{robot}/training/{kind}_checkpoint.bin continues this run exactly (train-adversary --resume)",
}
shipped.update({k: v for k, v in manifest.items() if k not in shipped and k != "status"})
(dest / f"{kind}.manifest.json").write_text(json.dumps(shipped, indent=2) + "\n")
shutil.rmtree(dest / "candidates" / f"{kind}-wip", ignore_errors=True)
print(f"shipped {dest / (kind + '.img')} ({manifest['iterations']} iterations, victim {manifest.get('victim_digest')})")
