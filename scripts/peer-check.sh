#!/usr/bin/env bash
# The cross-engine gate (CI): installs MuJoCo, pinned, into a virtual environment under
# target/ (python3-venv from Debian if missing), then runs benches/peer/transfer_check.py:
# each shipped victim, driven by the firmware's controller (host-sim serve), must keep its
# gait in MuJoCo's model of the same robot.
# Usage: HS=target/debug/host-sim scripts/peer-check.sh
set -euo pipefail
cd "$(dirname "$0")/.."
HS=${HS:-target/debug/host-sim}
MUJOCO_VERSION=4.1.0
venv=target/peer-venv
if ! python3 -c "import ensurepip" 2>/dev/null; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends python3-venv
fi
# A venv left half-made (no pip) by an earlier failure is made again.
"$venv/bin/python" -m pip --version >/dev/null 2>&1 || { rm -rf "$venv"; python3 -m venv "$venv"; }
"$venv/bin/python" -m pip install -q --disable-pip-version-check "mujoco==$MUJOCO_VERSION"
"$venv/bin/python" benches/peer/transfer_check.py --host-sim "$HS"
