#!/usr/bin/env bash
# The whole test suite: installs the cross toolchain and QEMU if missing (Debian packages),
# then runs every test, then the Cortex-M tests (MCU parity and cost, processor-in-the-loop),
# which are #[ignore]d in a plain `cargo test` ("needs the Cortex-M toolchain") and run here
# with --ignored, where a missing tool fails them instead of skipping; last, the PIL link's
# Python client (benches/peer/firmware_link.py) in a checked session with `host-sim serve`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-cross.sh
cargo test --workspace --locked "$@"
cargo test -p integration-tests --locked --test mcu_parity --test pil -- --ignored
# host-sim itself, in the dev profile (the tests above built it, unless they were filtered).
cargo build --locked -q -p host-sim
python3 benches/peer/firmware_link.py --smoke "${CARGO_TARGET_DIR:-target}/debug/host-sim"
