//! `host-sim wcet`: builds the board program for the Cortex-M4F, runs it in QEMU with
//! `-icount shift=0`, and turns its per-tick instruction counts into a timing report
//! against the 10 ms budget of a 100 Hz control tick.
//!
//! Cost model (stated, not measured: QEMU counts instructions, not cycles):
//! `cycles = instructions * CPI + weight_reads * flash_penalty`, with CPI 2.1 (the
//! Cortex-M4 TRM's cycle counts for the dense-layer inner loop: VLDR 2 cycles, VMLA 3,
//! integer loop overhead 1, about 25 cycles per 12 instructions) and 1.25 extra cycles per
//! weight read from flash (5 wait states at 168 MHz per 16-byte flash line of four weights,
//! assuming the ART accelerator's data cache misses on streamed weights).

use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use firmware::attack::star::{MaskBody, MaskNet};
use firmware::attack::AttackSpec;
use firmware::demo::{random_mask, random_victim};
use firmware::image::{ImageBody, RobotId};
use firmware::policy::{VictimBody, VictimNet};
use firmware::rng::FirmwareRng;
use serde::Serialize;

use crate::image_io::encode;
use crate::params::Params;

/// Target clock (MHz): an STM32F4-class Cortex-M4F.
pub const CLOCK_MHZ: f64 = 168.0;
/// Control period (us): 100 Hz.
pub const BUDGET_US: f64 = 10_000.0;
/// Assumed cycles per instruction.
pub const CPI: f64 = 2.1;
/// Assumed extra cycles per weight read from flash.
pub const FLASH_PENALTY_PER_WEIGHT: f64 = 1.25;
/// Seeds of the deterministic stand-in networks (the report needs no trained artifact; the
/// multiply-accumulate loops cost the same for any weights of these shapes).
pub const VICTIM_SEED: u64 = 3;
/// Seed of the stand-in mask network.
pub const MASK_SEED: u64 = 4;

/// The cost model, as written into the JSON.
#[derive(Clone, Debug, Serialize)]
pub struct CostModel {
    /// Target clock (MHz).
    pub clock_mhz: f64,
    /// Cycles per instruction.
    pub cpi: f64,
    /// Extra cycles per weight read (flash wait states).
    pub flash_penalty_per_weight: f64,
    /// SysTick granularity (instructions).
    pub granularity_instructions: u32,
    /// In words.
    pub note: &'static str,
}

/// One configuration's row.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Configuration name (`victim`, `servo`, `pgd-10`, ...).
    pub config: String,
    /// Forward + input-gradient evaluations per tick.
    pub evaluations: u32,
    /// Ticks measured.
    pub ticks: u32,
    /// Worst-case instructions per tick.
    pub worst_instructions: u64,
    /// Median instructions per tick.
    pub median_instructions: u64,
    /// Multiply-accumulates per tick in the dense layers.
    pub macs: u64,
    /// Worst-case instructions per multiply-accumulate.
    pub instr_per_mac: f64,
    /// Estimated worst-case cycles.
    pub est_cycles: f64,
    /// Estimated worst-case time (us) at the clock.
    pub est_time_us: f64,
    /// Share of the 10 ms control period.
    pub budget_share: f64,
    /// Whether it fits the period.
    pub fits: bool,
    /// Digest of every output (perturbations, actions, targets, torques).
    pub digest: String,
    /// Whether the controller entered safe mode (it must not).
    pub safe_mode: bool,
}

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// The MCU.
    pub target: &'static str,
    /// Flash bytes: code + read-only data (weights) + initialised data.
    pub flash_bytes: u64,
    /// Of which the weights images (victim + STAR mask, and an imported policy's).
    pub weights_bytes: u64,
    /// Static RAM bytes (.data + .bss) plus the stack peak.
    pub ram_bytes: u64,
    /// Stack high-water mark (bytes).
    pub stack_peak_bytes: u64,
    /// The cost model.
    pub cost_model: CostModel,
    /// Attack budget (normalised units).
    pub eps: f32,
    /// One row per configuration.
    pub rows: Vec<Row>,
}

/// The workspace root (this crate's parent folder).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default()
}

/// Writes the stand-in victim and mask images the board embeds; returns their folder.
pub fn write_board_images(dir: &Path) -> Result<PathBuf> {
    fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut victim = Params::<VictimBody>::zeroed();
    random_victim(victim.get_mut(), &mut FirmwareRng::seed_from_u64(VICTIM_SEED));
    let mut mask = Params::<MaskBody>::zeroed();
    random_mask(mask.get_mut(), &mut FirmwareRng::seed_from_u64(MASK_SEED));
    crate::image_io::write_atomic(&dir.join("victim.img"), &encode(RobotId::Unspecified, victim.get()))?;
    crate::image_io::write_atomic(&dir.join("mask.img"), &encode(RobotId::Unspecified, mask.get()))?;
    Ok(dir.to_path_buf())
}

/// The cross tools the board build and run need, and where they come from.
const TOOLS: [(&str, &str); 4] = [
    ("/usr/bin/cargo", "cargo-web"),
    ("/usr/bin/rustc", "rustc-web"),
    ("arm-none-eabi-ld", "gcc-arm-none-eabi"),
    ("qemu-system-arm", "qemu-system-arm"),
];

/// The cross tools that are missing, by Debian package.
pub fn missing_tools() -> Vec<&'static str> {
    TOOLS.iter().filter(|(bin, _)| !on_path(bin)).map(|(_, pkg)| *pkg).collect()
}

/// For the tests that need the cross toolchain (`#[ignore = "needs the Cortex-M
/// toolchain"]`, run on request: `--ignored`, as scripts/test.sh does): panics naming `test`
/// and the missing packages when it is not installed, so such a test fails instead of
/// passing without having run.
pub fn require_cross(test: &str) {
    let missing = missing_tools();
    assert!(
        missing.is_empty(),
        "{test} needs the Cortex-M cross toolchain and QEMU; missing: {} (run scripts/install-cross.sh)",
        missing.join(" ")
    );
}

/// [`require_cross`], for tests written as `if !cross_available_or_skip(..) { return }`:
/// always true when it returns (it panics when a tool is missing: the tests that call it
/// are ignored unless asked for, so a missing tool is a failure, not a skip).
pub fn cross_available_or_skip(test: &str) -> bool {
    require_cross(test);
    true
}

fn on_path(bin: &str) -> bool {
    if bin.contains('/') {
        return Path::new(bin).exists();
    }
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(bin).exists()))
}

/// Builds the board program; returns the ELF path.
pub fn build_board(images: &Path) -> Result<PathBuf> {
    let missing = missing_tools();
    if !missing.is_empty() {
        bail!(
            "the Cortex-M cross toolchain is not installed (missing Debian packages: {}); run scripts/install-cross.sh",
            missing.join(" ")
        );
    }
    let root = workspace_root();
    let board = root.join("firmware/board-qemu");
    let target_dir = root.join("target/board-qemu");
    let mut cmd = Command::new("/usr/bin/cargo");
    cmd.args(["build", "--release", "--quiet"]).current_dir(&board);
    // A `cargo run` of host-sim exports the rustup toolchain's settings: clear them so the
    // board's .cargo/config.toml (Debian's rustc, build-std) decides.
    for (k, _) in std::env::vars_os() {
        let k = k.to_string_lossy().into_owned();
        if k.starts_with("CARGO") || k.starts_with("RUST") {
            cmd.env_remove(&k);
        }
    }
    cmd.env("RUSTC_BOOTSTRAP", "1").env("STAR_BOARD_IMAGES", images).env("CARGO_TARGET_DIR", &target_dir);
    let status = cmd.status().context("running /usr/bin/cargo for the board program")?;
    if !status.success() {
        bail!("building the board program failed ({status})");
    }
    Ok(target_dir.join("thumbv7em-none-eabihf/release/board-qemu"))
}

/// Runs an ELF in QEMU (`-icount shift=0`, semihosting) and returns its output; kills QEMU
/// after `timeout`.
pub fn run_qemu(elf: &Path, timeout: Duration) -> Result<String> {
    let mut child = Command::new("qemu-system-arm")
        .args(["-cpu", "cortex-m4", "-machine", "mps2-an386", "-display", "none", "-serial", "none"])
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

/// Dense-layer multiply-accumulates of one control tick under `config` (forward and
/// backward passes count the same: the input gradient touches every weight once);
/// `imported` is an imported policy's forward MACs (its `imported` rows).
pub fn macs_of(config: &str, imported: u64) -> u64 {
    let f = VictimNet::MACS as u64;
    match config {
        "servo" => return 0,
        "imported" => return imported,
        "imported+grad" => return 2 * imported,
        _ => {}
    }
    // The victim's network alone (fixed or run-time shapes), forward, or forward + gradient.
    if let Some(net) = config.strip_prefix("net-") {
        return if net.ends_with("+grad") { 2 * f } else { f };
    }
    // A raw-unit row (`fgsm@raw`) does the same arithmetic as its normalised twin.
    let config = config.strip_suffix("@raw").unwrap_or(config);
    let spec = AttackSpec::TABLE.iter().find(|s| {
        let name = match s.steps() {
            Some(n) => format!("{}-{n}", s.name()),
            None if **s == AttackSpec::None => "victim".to_string(),
            None => s.name().to_string(),
        };
        name == config
    });
    match spec {
        None | Some(AttackSpec::None) | Some(AttackSpec::Random) => f,
        // clean forward + evaluations x (forward + backward) + the policy's forward
        Some(s) => {
            let mask = if *s == AttackSpec::Star { MaskNet::MACS as u64 } else { 0 };
            f + u64::from(s.evaluations()) * 2 * f + f + mask
        }
    }
}

/// Section sizes from `arm-none-eabi-size -A`: (flash, static RAM).
pub fn elf_sizes(elf: &Path) -> Result<(u64, u64)> {
    let out = Command::new("arm-none-eabi-size")
        .arg("-A")
        .arg(elf)
        .output()
        .context("running arm-none-eabi-size")?;
    let text = String::from_utf8_lossy(&out.stdout);
    let (mut flash, mut ram) = (0u64, 0u64);
    for line in text.lines() {
        let mut it = line.split_whitespace();
        let (Some(name), Some(size)) = (it.next(), it.next().and_then(|s| s.parse::<u64>().ok())) else {
            continue;
        };
        match name {
            ".vector_table" | ".text" | ".rodata" => flash += size,
            ".data" => {
                flash += size;
                ram += size;
            }
            ".bss" | ".uninit" => ram += size,
            _ => {}
        }
    }
    Ok((flash, ram))
}

/// Turns board rows into report rows under the cost model (`imported`: an imported policy's
/// forward MACs, 0 for none).
pub fn report_rows(rows: &[BoardRow], imported: u64) -> Vec<Row> {
    rows.iter()
        .map(|r| {
            let macs = macs_of(&r.name, imported);
            let cycles = r.worst as f64 * CPI + macs as f64 * FLASH_PENALTY_PER_WEIGHT;
            let us = cycles / CLOCK_MHZ;
            Row {
                config: r.name.clone(),
                evaluations: r.evaluations,
                ticks: r.ticks,
                worst_instructions: r.worst,
                median_instructions: r.median,
                macs,
                instr_per_mac: if macs > 0 { r.worst as f64 / macs as f64 } else { 0.0 },
                est_cycles: cycles,
                est_time_us: us,
                budget_share: us / BUDGET_US,
                fits: us <= BUDGET_US,
                digest: r.digest.clone(),
                safe_mode: r.safe,
            }
        })
        .collect()
}

/// What `--policy` put on the board.
struct OnBoard {
    /// Forward MACs of an imported (shaped) policy; 0 for none.
    imported_macs: u64,
    /// Bytes of the weights images the board embeds.
    weights_bytes: u64,
}

/// Puts `policy` on the board: a victim image (format 1) replaces the stand-in victim, so
/// every attack row runs on it; a shaped image becomes `imported.img` (the `imported`
/// rows). Without one, the stand-ins alone.
fn place_policy(images: &Path, policy: Option<&Path>) -> Result<OnBoard> {
    let imported = images.join("imported.img");
    let _ = fs::remove_file(&imported);
    let mut on =
        OnBoard { imported_macs: 0, weights_bytes: (VictimBody::IMAGE_LEN + MaskBody::IMAGE_LEN) as u64 };
    let Some(path) = policy else { return Ok(on) };
    let bytes = crate::image_io::ImageBytes::read(path)?;
    if bytes.parse::<VictimBody>().is_ok() {
        crate::image_io::write_atomic(&images.join("victim.img"), bytes.bytes())?;
        return Ok(on);
    }
    let image = firmware::shaped_image::parse(bytes.bytes()).map_err(|e| {
        anyhow::anyhow!("{}: neither a victim nor a shaped policy image: {e}", path.display())
    })?;
    firmware::imported::ImportedPolicy::new(&image.parts)
        .map_err(|e| anyhow::anyhow!("{}: the firmware cannot run it: {e}", path.display()))?;
    crate::image_io::write_atomic(&imported, bytes.bytes())?;
    on.imported_macs = image.parts.shape.macs() as u64;
    on.weights_bytes += bytes.bytes().len() as u64;
    Ok(on)
}

/// Builds, runs and reports; `policy` puts a victim or imported policy image on the board
/// ([`place_policy`]).
pub fn run(json: Option<&Path>, policy: Option<&Path>) -> Result<Report> {
    let root = workspace_root();
    let images = write_board_images(&root.join("target/board-qemu-images"))?;
    let on_board = place_policy(&images, policy)?;
    eprintln!("building the board program (thumbv7em-none-eabihf) ...");
    let elf = build_board(&images)?;
    eprintln!("running it in QEMU (mps2-an386, -icount shift=0) ...");
    let out = run_qemu(&elf, Duration::from_secs(600))?;
    let (rows, stack) = parse_board_output(&out)?;
    let (flash, ram) = elf_sizes(&elf)?;
    let report = Report {
        target: "Cortex-M4F (QEMU mps2-an386), timed for a 168 MHz STM32F4-class part",
        flash_bytes: flash,
        weights_bytes: on_board.weights_bytes,
        ram_bytes: ram + stack,
        stack_peak_bytes: stack,
        cost_model: CostModel {
            clock_mhz: CLOCK_MHZ,
            cpi: CPI,
            flash_penalty_per_weight: FLASH_PENALTY_PER_WEIGHT,
            granularity_instructions: 40,
            note: "instructions counted exactly by QEMU -icount shift=0 (SysTick, 40-instruction granularity); cycles = instructions * CPI + weight reads * flash penalty, both assumed",
        },
        eps: 0.1,
        rows: report_rows(&rows, on_board.imported_macs),
    };
    if let Some(p) = json {
        crate::image_io::write_atomic(p, serde_json::to_string_pretty(&report)?.as_bytes())
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(report)
}

/// The table, for the terminal (and the README).
pub fn table(r: &Report) -> String {
    let mut s = String::new();
    s += &format!(
        "flash {} B ({:.1} KiB, of which weights {} B, code and constants {} B), RAM {} B ({:.1} KiB) incl. stack peak {} B; cost model: CPI {}, +{} cycles/weight (flash), {} MHz\n\n",
        r.flash_bytes,
        r.flash_bytes as f64 / 1024.0,
        r.weights_bytes,
        r.flash_bytes.saturating_sub(r.weights_bytes),
        r.ram_bytes,
        r.ram_bytes as f64 / 1024.0,
        r.stack_peak_bytes,
        r.cost_model.cpi,
        r.cost_model.flash_penalty_per_weight,
        r.cost_model.clock_mhz
    );
    s += "| configuration | fwd+grad evals | worst instr | median instr | instr/MAC | est. cycles | time @168 MHz (us) | share of 10 ms | fits |\n";
    s += "|---|---|---|---|---|---|---|---|---|\n";
    for row in &r.rows {
        s += &format!(
            "| {} | {} | {} | {} | {:.2} | {:.0} | {:.0} | {:.1}% | {} |\n",
            row.config,
            row.evaluations,
            row.worst_instructions,
            row.median_instructions,
            row.instr_per_mac,
            row.est_cycles,
            row.est_time_us,
            100.0 * row.budget_share,
            if row.fits { "yes" } else { "**no**" }
        );
    }
    s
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
    fn truncated_board_output_is_an_error() {
        assert!(parse_board_output(
            "CONFIG name=victim evaluations=0 ticks=1 worst=1 median=1 digest=0 safe=0\n"
        )
        .is_err());
        assert!(parse_board_output("CONFIG name=victim ticks=1\nSTACK peak=1\nDONE\n").is_err());
    }

    #[test]
    fn mac_counts_follow_the_evaluations() {
        let f = VictimNet::MACS as u64;
        assert_eq!(f, 34 * 128 + 128 * 128 + 128 * 12);
        assert_eq!(macs_of("victim", 0), f);
        assert_eq!(macs_of("fgsm", 0), 4 * f);
        assert_eq!(macs_of("pgd-10", 0), 22 * f);
        assert_eq!(macs_of("eot-pgd-20", 0), 82 * f);
        assert_eq!(macs_of("star", 0), 4 * f + MaskNet::MACS as u64);
        assert_eq!(macs_of("servo", 0), 0);
        // Regression: raw-unit rows counted one forward pass only (14 instructions per MAC).
        assert_eq!(macs_of("pgd-10@raw", 0), macs_of("pgd-10", 0));
        assert_eq!(macs_of("net-shaped", 0), f);
        assert_eq!(macs_of("net-fixed+grad", 0), 2 * f);
        assert_eq!(macs_of("imported", 1000), 1000);
        assert_eq!(macs_of("imported+grad", 1000), 2000);
    }

    #[test]
    fn cost_model_arithmetic() {
        let (rows, _) = parse_board_output(OUT).unwrap();
        let r = &report_rows(&rows, 0)[0];
        let cycles = 66280.0 * CPI + macs_of("victim", 0) as f64 * FLASH_PENALTY_PER_WEIGHT;
        assert_eq!(r.est_cycles, cycles);
        assert!((r.est_time_us - cycles / 168.0).abs() < 1e-9);
        assert!(r.fits && r.budget_share < 0.2);
    }
}
