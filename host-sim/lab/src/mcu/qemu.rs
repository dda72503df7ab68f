//! The QEMU runner: runs a board ELF with exact instruction counting (`-icount shift=0`)
//! and semihosting, and parses what the board program prints.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use super::Mcu;

/// Runs an ELF in QEMU on `mcu`'s machine (`-icount shift=0`, semihosting) and returns its output; kills QEMU
/// after `timeout`.
pub fn run_qemu(elf: &Path, mcu: Mcu, timeout: Duration) -> Result<String> {
    let (machine, cpu) = mcu.qemu();
    let mut child = Command::new("qemu-system-arm")
        .args(["-cpu", cpu, "-machine", machine, "-display", "none", "-serial", "none"])
        .args(["-monitor", "none", "-semihosting-config", "enable=on,target=native", "-icount", "shift=0"])
        .arg("-kernel")
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting qemu-system-arm")?;
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait()? {
            break s;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            bail!("QEMU did not finish within {} s (killed)", timeout.as_secs());
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut out = String::new();
    if let Some(mut s) = child.stdout.take() {
        s.read_to_string(&mut out)?;
    }
    if !status.success() {
        let mut err = String::new();
        if let Some(mut s) = child.stderr.take() {
            s.read_to_string(&mut err)?;
        }
        bail!("board program failed ({status}):\n{out}{err}");
    }
    Ok(out)
}

/// A parsed `CONFIG` line.
#[derive(Clone, Debug, PartialEq)]
pub struct BoardRow {
    /// Configuration name.
    pub name: String,
    /// Gradient evaluations per tick.
    pub evaluations: u32,
    /// Ticks measured.
    pub ticks: u32,
    /// Worst instructions.
    pub worst: u64,
    /// Median instructions.
    pub median: u64,
    /// Output digest (hex).
    pub digest: String,
    /// Safe mode entered.
    pub safe: bool,
}

fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.split_whitespace().find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
}

/// Parses the board's output: its rows and the stack peak.
pub fn parse_board_output(out: &str) -> Result<(Vec<BoardRow>, u64)> {
    let mut rows = Vec::new();
    let mut stack = None;
    for line in out.lines() {
        if let Some(rest) = line.strip_prefix("CONFIG ") {
            let num = |k: &str| -> Result<u64> {
                field(rest, k).and_then(|v| v.parse().ok()).with_context(|| format!("bad `{k}` in `{line}`"))
            };
            rows.push(BoardRow {
                name: field(rest, "name").context("CONFIG without name")?.to_string(),
                evaluations: num("evaluations")? as u32,
                ticks: num("ticks")? as u32,
                worst: num("worst")?,
                median: num("median")?,
                digest: field(rest, "digest").context("CONFIG without digest")?.to_string(),
                safe: num("safe")? != 0,
            });
        } else if let Some(rest) = line.strip_prefix("STACK ") {
            stack = field(rest, "peak").and_then(|v| v.parse().ok());
        }
    }
    if !out.lines().any(|l| l == "DONE") {
        bail!("board output ended early:\n{out}");
    }
    Ok((rows, stack.context("no STACK line")?))
}

/// The SysTick clock (MHz) the board program was built for, from its `BOARD` line.
pub fn board_systick_mhz(out: &str) -> Option<f64> {
    out.lines().find_map(|l| l.strip_prefix("BOARD ")).and_then(|l| field(l, "systick_mhz")?.parse().ok())
}

/// What the deployable image prints: `DEPLOY ticks=<n> worst=<instr> digest=<hex>`.
#[derive(Clone, Debug, PartialEq)]
pub struct DeployRun {
    /// Control ticks replayed.
    pub ticks: u32,
    /// Worst instructions of a control tick.
    pub worst: u64,
    /// Digest of every output (hex), comparable with the measurement program's `star` row.
    pub digest: String,
}

/// Parses the deployable image's output.
pub fn parse_deploy_output(out: &str) -> Result<DeployRun> {
    let line = out
        .lines()
        .find_map(|l| l.strip_prefix("DEPLOY "))
        .with_context(|| format!("no DEPLOY line in the deployable image's output:\n{out}"))?;
    let num = |k: &str| -> Result<u64> {
        field(line, k).and_then(|v| v.parse().ok()).with_context(|| format!("bad `{k}` in `DEPLOY {line}`"))
    };
    Ok(DeployRun {
        ticks: num("ticks")? as u32,
        worst: num("worst")?,
        digest: field(line, "digest").context("DEPLOY without digest")?.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const OUT: &str = "BOARD cortex-m4\n\
        CONFIG name=victim evaluations=0 ticks=32 worst=66280 median=66240 digest=00ff safe=0\n\
        CONFIG name=pgd-10 evaluations=10 ticks=32 worst=1514880 median=1514840 digest=01 safe=0\n\
        STACK peak=11228 size=4194292\nDONE\n";

    #[test]
    fn board_output_is_parsed() {
        let (rows, stack) = parse_board_output(OUT).unwrap();
        assert_eq!(stack, 11228);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].name, "pgd-10");
        assert_eq!(rows[1].worst, 1_514_880);
        assert_eq!(rows[0].digest, "00ff");
    }

    #[test]
    fn the_board_line_gives_the_systick_clock() {
        let out = "BOARD cortex-m33 mps2-an505 systick_mhz=20 periods=32\nDONE\n";
        assert_eq!(board_systick_mhz(out), Some(20.0));
        assert_eq!(board_systick_mhz(OUT), None);
    }

    #[test]
    fn deploy_output_is_parsed() {
        let d = parse_deploy_output("DEPLOY ticks=32 worst=484840 digest=cca8e8e6d1322a65\n").unwrap();
        assert_eq!((d.ticks, d.worst, d.digest.as_str()), (32, 484_840, "cca8e8e6d1322a65"));
        assert!(parse_deploy_output("DEPLOY ticks=32\n").is_err());
        assert!(parse_deploy_output("").is_err());
    }

    #[test]
    fn truncated_board_output_is_an_error() {
        assert!(parse_board_output(
            "CONFIG name=victim evaluations=0 ticks=1 worst=1 median=1 digest=0 safe=0\n"
        )
        .is_err());
        assert!(parse_board_output("CONFIG name=victim ticks=1\nSTACK peak=1\nDONE\n").is_err());
    }
}
