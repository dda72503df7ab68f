#!/usr/bin/env bash
# The whole test suite: installs the cross toolchain and QEMU if missing (Debian packages),
# then runs every test, then the Cortex-M tests (MCU parity and cost, processor-in-the-loop),
# which are #[ignore]d in a plain `cargo test` ("needs the Cortex-M toolchain") and run here
# with --ignored, where a missing tool fails them instead of skipping.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-cross.sh
cargo test --workspace --locked "$@"
cargo test -p integration-tests --locked --test mcu_parity --test pil -- --ignored
