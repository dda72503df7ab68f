#!/usr/bin/env python3
"""Ships a trained STAR mask: copies a train-star output folder into robots/<robot>/ as the
mask of its budget unit (raw: mask.img, training/star_{checkpoint.bin,curve.csv};
normalised: mask_normalised.img, training/star_normalised_{checkpoint.bin,curve.csv}) and
writes the manifest beside it: the trainer's own, plus where it lives and how it was run.
Usage: scripts/ship-mask.py ROBOT TRAIN_DIR "HOW IT WAS ACTUALLY RUN" [CODE_COMMIT]
CODE_COMMIT is the commit whose build trained it (default: HEAD). A candidate folder's own
`artifact`, `status` and `how_it_was_actually_run` are replaced by the shipped ones.
"""
import json
import pathlib
import shutil
import subprocess
import sys

robot, train_dir, how = sys.argv[1], pathlib.Path(sys.argv[2]), sys.argv[3]
root = pathlib.Path(__file__).resolve().parent.parent
dest = root / "robots" / robot
manifest = json.loads((train_dir / "manifest.json").read_text())
unit = manifest["eps_unit"]
stem, train_stem = ("mask", "star") if unit == "raw" else (f"mask_{unit}", f"star_{unit}")
shutil.copyfile(train_dir / "mask.img", dest / f"{stem}.img")
shutil.copyfile(train_dir / "checkpoint.bin", dest / "training" / f"{train_stem}_checkpoint.bin")
shutil.copyfile(train_dir / "curve.csv", dest / "training" / f"{train_stem}_curve.csv")
commit = sys.argv[4] if len(sys.argv) > 4 else subprocess.run(
    ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True, check=True).stdout.strip()
shipped = {
    "artifact": f"robots/{robot}/{stem}.img",
    "what": f"STAR mask network (34 -> 64 -> 64 -> 64 -> 34 logits), weights image kind 2, trained against "
            f"robots/{robot}/victim.img with eps in {unit} units",
    "how_it_was_actually_run": how,
    "code_commit": commit,
    "resume": f"robots/{robot}/training/{train_stem}_checkpoint.bin continues this run exactly (train-star --resume)",
}
shipped.update({k: v for k, v in manifest.items() if k not in shipped and k != "status"})
(dest / f"{stem}.manifest.json").write_text(json.dumps(shipped, indent=2) + "\n")
print(f"shipped {dest / (stem + '.img')} (victim digest {manifest.get('victim_digest')})")
