#!/usr/bin/env bash
# The whole test suite: installs the cross toolchain and QEMU if missing (Debian packages),
# then runs every test, the Cortex-M parity and budget tests included (never skipped here).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-cross.sh
export STAR_REQUIRE_CROSS=1
cargo test --workspace --locked "$@"
