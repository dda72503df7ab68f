#!/usr/bin/env bash
# Installs the Cortex-M4F cross toolchain and QEMU from Debian's packages (CI starts from a
# bare machine): Debian's rustc-web/cargo-web 1.96 with the standard-library sources
# (rust-web-src) build `core` for thumbv7em-none-eabihf; arm-none-eabi-ld links; QEMU runs.
# Also python3, for the check of the PIL link's Python client (scripts/test.sh).
set -euo pipefail
pkgs=(rustc-web cargo-web rust-web-src gcc-arm-none-eabi qemu-system-arm python3)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "cross toolchain already installed"
  exit 0
fi
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO=sudo
$SUDO apt-get update -q
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
