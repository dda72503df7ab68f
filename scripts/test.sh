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
# The binary the tests above built: the dev profile's, or the release one with --release.
hs=target/debug/host-sim
[[ " $* " == *" --release "* ]] && hs=target/release/host-sim
python3 benches/peer/firmware_link.py --smoke "$hs"
