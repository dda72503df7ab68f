#!/usr/bin/env python3
"""Ships a STAR adversarial-training run (host-sim defend) into robots/<robot>/: the defended
victim as defended.img (+ defended.manifest.json) with training/defended_{checkpoint.bin,
curve.csv}, or, with --control, the clean fine-tuning control (warm-up = iterations) into
training/defense-control/{defended.img,curve.csv,manifest.json}, or, with --sa-ppo, an SA-PPO
run into training/defense-sa-ppo/{defended.img,checkpoint.bin,curve.csv,manifest.json}, where
`reproduce` reads them. The manifest is the trainer's own plus where it lives and how it was
actually run (a key the shipped part sets is not taken from the trainer's).
Usage: scripts/ship-defense.py [--control|--sa-ppo] ROBOT TRAIN_DIR "HOW IT WAS ACTUALLY RUN" [CODE_COMMIT]
CODE_COMMIT: the commit the trainer was built from (default: this checkout's HEAD).
"""
import json
import pathlib
import shutil
import subprocess
import sys

args = sys.argv[1:]
control = args[:1] == ["--control"]
sappo = args[:1] == ["--sa-ppo"]
rest = args[1:] if control or sappo else args
if len(rest) not in (3, 4):
    sys.exit(__doc__)
robot, train_dir, how = rest[:3]
train_dir = pathlib.Path(train_dir)
root = pathlib.Path(__file__).resolve().parent.parent
dest = root / "robots" / robot
manifest = json.loads((train_dir / "manifest.json").read_text())
commit = rest[3] if len(rest) == 4 else subprocess.run(
    ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True, check=True
).stdout.strip()
if control:
    out = dest / "training" / "defense-control"
    out.mkdir(parents=True, exist_ok=True)
    image, manifest_path = out / "defended.img", out / "manifest.json"
    shutil.copyfile(train_dir / "curve.csv", out / "curve.csv")
    what = (f"clean fine-tuning control of the defense: the same PPO iterations from robots/{robot}/"
            f"training/checkpoint.bin with STAR never switched on (warm-up = iterations)")
elif sappo:
    out = dest / "training" / "defense-sa-ppo"
    out.mkdir(parents=True, exist_ok=True)
    image, manifest_path = out / "defended.img", out / "manifest.json"
    shutil.copyfile(train_dir / "checkpoint.bin", out / "checkpoint.bin")
    shutil.copyfile(train_dir / "curve.csv", out / "curve.csv")
    what = (f"victim after SA-PPO (PPO + kappa x max over the eps-ball of KL(pi(s) || pi(s')), TPGD once "
            f"per iteration) from robots/{robot}/training/checkpoint.bin, {manifest['defense_iterations']} "
            f"iterations with {manifest['warmup_iterations']} clean warm-up iterations")
else:
    image, manifest_path = dest / "defended.img", dest / "defended.manifest.json"
    shutil.copyfile(train_dir / "checkpoint.bin", dest / "training" / "defended_checkpoint.bin")
    shutil.copyfile(train_dir / "curve.csv", dest / "training" / "defended_curve.csv")
    what = (f"victim after STAR adversarial training (the paper's defense) from robots/{robot}/"
            f"training/checkpoint.bin, against robots/{robot}/mask.img")
shutil.copyfile(train_dir / "defended.img", image)
shipped = {
    "artifact": str(image.relative_to(root)),
    "what": what,
    "how_it_was_actually_run": how,
    "code_commit": commit,
}
if not control:
    ckpt = "training/defense-sa-ppo/checkpoint.bin" if sappo else "training/defended_checkpoint.bin"
    shipped["resume"] = f"robots/{robot}/{ckpt} continues this run exactly (defend --resume)"
shipped.update({k: v for k, v in manifest.items() if k not in shipped})
manifest_path.write_text(json.dumps(shipped, indent=2) + "\n")
print(f"shipped {image} (victim digest {manifest.get('victim_digest')})")
