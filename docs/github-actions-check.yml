# Example GitHub Actions workflow: the host-sim gate on every pull request, with the JUnit
# report published and the markdown summary posted on the job page. Copy it to
# .github/workflows/ in a repository that vendors this project (not run here).
name: controller gate
on: [pull_request]
jobs:
  check:
    runs-on: ubuntu-24.04
    # scripts/install-cross.sh uses Debian 13 packages (rustc-web, gcc-arm-none-eabi, QEMU).
    container: debian:trixie
    steps:
      - uses: actions/checkout@v4
      - run: apt-get update -q && apt-get install -y -q git ca-certificates
      # The timing and parity assertions run the firmware in QEMU: the cross toolchain and
      # qemu-system-arm (Debian/Ubuntu packages).
      - run: bash scripts/install-cross.sh   # also gives cargo (cargo-web)
      - name: host-sim check
        run: |
          mkdir -p gate
          cargo run --release --locked -p host-sim -- check checks/anymal.toml \
            --junit gate/anymal.xml --markdown gate/anymal.md --json gate/anymal.json
      - name: summary
        if: always()
        run: cat gate/anymal.md >> "$GITHUB_STEP_SUMMARY"
      - name: publish the JUnit report
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: gate/*.xml
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: gate
          path: gate/
