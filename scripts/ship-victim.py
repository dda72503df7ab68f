#!/usr/bin/env python3
"""Ships a trained victim: copies a train-victim output folder into robots/<robot>/
(victim.img, training/checkpoint.bin, training/curve.csv) and writes victim.manifest.json
from the trainer's manifest plus the 20-episode evaluation and the plant report that this
script runs with the given host-sim binary. Usage:
    scripts/ship-victim.py ROBOT TRAIN_DIR HOST_SIM_BINARY "HOW IT WAS ACTUALLY RUN"
"""
import json
import pathlib
import shutil
import subprocess
import sys
import tempfile

robot, train_dir, binary, how = sys.argv[1], pathlib.Path(sys.argv[2]), sys.argv[3], sys.argv[4]
root = pathlib.Path(__file__).resolve().parent.parent
dest = root / "robots" / robot
trained = json.loads((train_dir / "manifest.json").read_text())
shutil.copyfile(train_dir / "victim.bin", dest / "victim.img")
shutil.copyfile(train_dir / "checkpoint.bin", dest / "training" / "checkpoint.bin")
shutil.copyfile(train_dir / "curve.csv", dest / "training" / "curve.csv")

with tempfile.TemporaryDirectory() as tmp:
    run_json = pathlib.Path(tmp) / "eval.json"
    subprocess.run([binary, "run", "--robot", robot, "--policy", f"robots/{robot}/victim.img",
                    "--episodes", "20", "--json", str(run_json), "--quiet"], cwd=root, check=True,
                   stdout=subprocess.DEVNULL)
    ev = json.loads(run_json.read_text())
    subprocess.run([binary, "plant", "--robot", robot, "--out", tmp, "--quiet"], cwd=root, check=True,
                   stdout=subprocess.DEVNULL)
    plant = json.loads((pathlib.Path(tmp) / "plant.json").read_text())

commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                        text=True, check=True).stdout.strip()
nominal = plant["variations"][0]
worst = max(nominal["joints"], key=lambda j: j["p999"] / j["limit"])
manifest = {
    "artifact": f"robots/{robot}/victim.img",
    "what": f"PPO victim for {robot} (34 -> 128 -> 128 -> 12), weights image kind 1, trained through "
            "the firmware Controller on the dc-motor plant",
    "command": f"cargo run --release -p host-sim -- train-victim --robot {robot} --iterations "
               f"{trained['iterations']} --seed {trained['seed']} --threads 1 --out target/retrain/victim-{robot}",
    "how_it_was_actually_run": how,
    "code_commit": commit,
    "plant": "dc-motor (robots/%s/robot.toml [actuator])" % robot,
    "seed": trained["seed"],
    "iterations": trained["iterations"],
    "env_steps": trained["env_steps"],
    "train_wall_s": trained["train_wall_s"],
    "threads": trained["threads"],
    "config": trained["config"],
    "last_training_iteration": trained["last_iteration"],
    "evaluation": {
        "command": f"cargo run -p host-sim -- run --robot {robot} --policy robots/{robot}/victim.img --episodes 20 --json eval.json",
        "protocol": "20 episodes x 400 control steps, mean action, no attack, episode k starts from "
                    f"host_sim::env::episode_start({robot}, seed 1, k)",
        "reward_per_step": [ev["reward_mean"], ev["reward_sd"]],
        "forward_velocity_mps": [ev["velocity_mean"], ev["velocity_sd"]],
        "fall_rate_pct": [ev["fall_rate_pct_mean"], ev["fall_rate_pct_sd"]],
        "safe_mode_entries": sum(e["safe_mode_entries"] for e in ev["per_episode"]),
        "trace_digest": ev["trace_digest"],
    },
    "plant_report": {
        "command": plant["command"],
        "mechanical_power_w": nominal["mechanical_power_w"],
        "torque_cost_per_step": nominal["torque_cost_per_step"],
        "worst_joint_p999_over_limit": [worst["joint"], worst["p999"] / worst["limit"]],
    },
    "resume": f"robots/{robot}/training/checkpoint.bin continues this run exactly (host-sim train-victim "
              f"--robot {robot} --iterations N --resume robots/{robot}/training/checkpoint.bin)",
}
(dest / "victim.manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
print(json.dumps(manifest["evaluation"], indent=2))
print(json.dumps(manifest["plant_report"], indent=2))
