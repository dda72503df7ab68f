//! `host-sim wcet`: builds the board program for an MCU class (`--mcu`, the Cortex-M4F by
//! default), runs it in QEMU with `-icount shift=0`, and turns its per-tick instruction
//! counts into a timing report against the 10 ms budget of a 100 Hz control tick (and a
//! 2.5 ms one), under the class's cost model ([`crate::mcu::cost`]); then the same for the
//! deployable image (victim + STAR only).
//!
use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use firmware::attack::star::MaskBody;
use firmware::image::ImageBody;
use firmware::policy::VictimBody;
use serde::Serialize;

use crate::mcu::board::{build_board, build_deploy, elf_sizes, write_board_images, write_if_changed};
use crate::mcu::cost::{macs_of, CostModel, BUDGET_US, FAST_PERIOD_US};
use crate::mcu::qemu::{board_systick_mhz, parse_board_output, parse_deploy_output, run_qemu, BoardRow};
use crate::mcu::Mcu;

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
    /// Whether it fits the 10 ms period (100 Hz).
    pub fits: bool,
    /// Whether it fits a 2.5 ms period (400 Hz, the servo rate).
    pub fits_2_5_ms: bool,
    /// Digest of every output (perturbations, actions, targets, torques).
    pub digest: String,
    /// Whether the controller entered safe mode (it must not).
    pub safe_mode: bool,
}

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// The MCU class.
    pub mcu: Mcu,
    /// The MCU, its QEMU machine and the part it is timed for.
    pub target: String,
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
    /// The deployable image: victim and STAR only, built for size.
    pub deploy: Deploy,
}

/// The deployable image (`firmware/board-qemu/src/bin/deploy.rs`): the victim and STAR in
/// the control tick, no baselines, no reporting code, built for size, its weights copied
/// into SRAM at boot.
#[derive(Clone, Debug, Serialize)]
pub struct Deploy {
    /// Flash bytes: code + read-only data + initialised data (the weights' boot copy).
    pub flash_bytes: u64,
    /// Of which the victim and mask images.
    pub weights_bytes: u64,
    /// Static RAM bytes (.data, the weights among them, + .bss).
    pub static_ram_bytes: u64,
    /// RAM the image needs: static RAM plus the measurement program's stack peak (a bound:
    /// that program runs the same STAR tick and more; this image's stack is not measured).
    pub ram_bytes: u64,
    /// Whether `ram_bytes` fit the part's zero-wait SRAM ([`CostModel::sram_bytes`]), so that
    /// the tick is costed with no flash penalty; if not, with the part's flash penalty.
    pub weights_in_sram: bool,
    /// Its STAR tick under the cost model (the `star` row's MACs; the image prints its worst
    /// tick only, so the median given is the worst too).
    pub star: Row,
    /// Whether its digest equals the measurement program's `star` row: the same bits.
    pub same_bits_as_star_row: bool,
}

/// Turns board rows into report rows under the cost model (`imported`: an imported policy's
/// forward MACs, 0 for none).
pub fn report_rows(rows: &[BoardRow], imported: u64, cost: &CostModel) -> Vec<Row> {
    rows.iter().map(|r| row(r, macs_of(&r.name, imported), cost)).collect()
}

/// One board row under `cost`, with `macs` multiply-accumulates per tick.
fn row(r: &BoardRow, macs: u64, cost: &CostModel) -> Row {
    let cycles = cost.cycles(r.worst, macs);
    let us = cost.micros(r.worst, macs);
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
        fits_2_5_ms: us <= FAST_PERIOD_US,
        digest: r.digest.clone(),
        safe_mode: r.safe,
    }
}

/// Bytes of the weights images the measurement program embeds without `--policy`: the
/// victim, the mask and the learned attacks' networks (critic, optimal adversary, PA-AD
/// director).
const BOARD_WEIGHTS_BYTES: u64 = (VictimBody::IMAGE_LEN
    + MaskBody::IMAGE_LEN
    + <firmware::attack::critic::CriticBody as firmware::image::ImageBody>::IMAGE_LEN
    + <firmware::attack::optimal::AdversaryBody as firmware::image::ImageBody>::IMAGE_LEN
    + <firmware::attack::paad::DirectorBody as firmware::image::ImageBody>::IMAGE_LEN)
    as u64;

/// What `--policy` put on the board.
struct OnBoard {
    /// Forward MACs of an imported (shaped) policy; 0 for none.
    imported_macs: u64,
    /// Bytes of the weights images the board embeds.
    weights_bytes: u64,
}

/// Puts `policy` on the board: a victim image (format 1) replaces the stand-in victim, so
/// every attack row runs on it; a shaped image becomes `imported.img` (the `imported`
/// rows). Without one, the stand-ins alone, and an empty `imported.img` (no imported policy
/// to the board's build script, as a missing one; an empty file rather than none, so that
/// the next build for the same images finds nothing changed).
fn place_policy(images: &Path, policy: Option<&Path>) -> Result<OnBoard> {
    let imported = images.join("imported.img");
    let mut on = OnBoard { imported_macs: 0, weights_bytes: BOARD_WEIGHTS_BYTES };
    let Some(path) = policy else {
        write_if_changed(&imported, &[])?;
        return Ok(on);
    };
    let bytes = crate::image_io::ImageBytes::read(path)?;
    // One rule for "victim or shaped" (the header's format), so a corrupt image names its
    // cause (CRC, NaN, kind) rather than "neither".
    let image = match bytes.parse_policy()? {
        crate::image_io::PolicyImage::Victim(_) => {
            write_if_changed(&imported, &[])?;
            write_if_changed(&images.join("victim.img"), bytes.bytes())?;
            return Ok(on);
        }
        crate::image_io::PolicyImage::Shaped(image) => image,
    };
    firmware::imported::ImportedPolicy::new(&image.parts)
        .map_err(|e| anyhow::anyhow!("{}: the firmware cannot run it: {e}", path.display()))?;
    write_if_changed(&imported, bytes.bytes())?;
    on.imported_macs = image.parts.shape.macs() as u64;
    on.weights_bytes += bytes.bytes().len() as u64;
    Ok(on)
}

/// Builds, runs and reports; `policy` puts a victim or imported policy image on the board
/// ([`place_policy`]).
pub fn run(json: Option<&Path>, policy: Option<&Path>, mcu: Mcu) -> Result<Report> {
    let images = write_board_images(&crate::mcu::board::images_dir())?;
    let on_board = place_policy(&images, policy)?;
    if mcu == Mcu::M55 && on_board.imported_macs > 0 {
        anyhow::bail!(
            "an imported policy does not fit the M55 board's code memory (the mps3-an547 ITCM, 512 KiB, holds the program and every image): time it with --mcu m4f, m7 or m33"
        );
    }
    let (machine, _) = mcu.qemu();
    eprintln!("building the board program for the {} ({}) ...", mcu.core(), mcu.target());
    let elf = build_board(&images, mcu)?;
    eprintln!("running it in QEMU ({machine}, -icount shift=0) ...");
    let out = run_qemu(&elf, mcu, Duration::from_secs(600))?;
    let (rows, stack) = parse_board_output(&out)?;
    // The board converts SysTick counts with its own clock table (build.rs): it must be
    // this class's, or every count is off by the ratio.
    if board_systick_mhz(&out) != Some(mcu.systick_mhz()) {
        anyhow::bail!(
            "the board program was built for a SysTick of {:?} MHz, the {} runs at {} MHz (firmware/board-qemu/build.rs and host_sim::mcu disagree)",
            board_systick_mhz(&out),
            mcu.core(),
            mcu.systick_mhz()
        );
    }
    let (flash, ram) = elf_sizes(&elf)?;
    let cost = mcu.cost();
    let deploy = deploy(&images, &rows, mcu, &cost, stack)?;
    let report = Report {
        mcu,
        target: format!("{} (QEMU {machine}), timed for {}", mcu.core(), cost.part),
        flash_bytes: flash,
        weights_bytes: on_board.weights_bytes,
        ram_bytes: ram + stack,
        stack_peak_bytes: stack,
        eps: 0.1,
        rows: report_rows(&rows, on_board.imported_macs, &cost),
        cost_model: cost,
        deploy,
    };
    if let Some(p) = json {
        crate::image_io::write_atomic(p, serde_json::to_string_pretty(&report)?.as_bytes())
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(report)
}

/// Builds and runs the deployable image on the board's victim and mask images, and sets
/// its STAR tick beside the measurement program's `star` row (`stack`: that program's stack
/// peak, bytes).
fn deploy(images: &Path, rows: &[BoardRow], mcu: Mcu, cost: &CostModel, stack: u64) -> Result<Deploy> {
    eprintln!("building the deployable image (victim + STAR, built for size) ...");
    let elf = build_deploy(images, mcu)?;
    let run = parse_deploy_output(&run_qemu(&elf, mcu, Duration::from_secs(120))?)?;
    let (flash_bytes, static_ram_bytes) = elf_sizes(&elf)?;
    let star = BoardRow {
        name: "star (deployable image)".into(),
        evaluations: firmware::attack::AttackSpec::Star.evaluations(),
        ticks: run.ticks,
        worst: run.worst,
        median: run.worst,
        digest: run.digest.clone(),
        safe: false,
    };
    let ram_bytes = static_ram_bytes + stack;
    let in_sram = cost.weights_in_sram(ram_bytes);
    let star = row(&star, macs_of("star", 0), in_sram.as_ref().unwrap_or(cost));
    let same = rows.iter().any(|r| r.name == "star" && r.digest == run.digest);
    let weights_bytes = (VictimBody::IMAGE_LEN + MaskBody::IMAGE_LEN) as u64;
    Ok(Deploy {
        flash_bytes,
        weights_bytes,
        static_ram_bytes,
        ram_bytes,
        weights_in_sram: in_sram.is_some(),
        star,
        same_bits_as_star_row: same,
    })
}

/// The table, for the terminal (and the README).
pub fn table(r: &Report) -> String {
    let c = &r.cost_model;
    let yes = |b: bool| if b { "yes" } else { "**no**" };
    let mut s = format!(
        "{}\nflash {} B ({:.1} KiB, of which weights {} B, code and constants {} B), RAM {} B ({:.1} KiB) incl. stack peak {} B; cost model: CPI {}, +{} cycles/weight (flash), {} MHz ({})\n\n",
        r.target,
        r.flash_bytes,
        r.flash_bytes as f64 / 1024.0,
        r.weights_bytes,
        r.flash_bytes.saturating_sub(r.weights_bytes),
        r.ram_bytes,
        r.ram_bytes as f64 / 1024.0,
        r.stack_peak_bytes,
        c.cpi,
        c.flash_penalty_per_weight,
        c.clock_mhz,
        c.note
    );
    let d = &r.deploy;
    s += &format!(
        "deployable image (victim + STAR, built for size): flash {} B ({:.1} KiB, of which weights {} B), RAM {} B ({:.1} KiB: static {} B + stack bound) of the part's {} KiB SRAM, weights {}; STAR tick {} instructions worst, {:.0} us, {:.1}% of 10 ms; same bits as the star row: {}\n\n",
        d.flash_bytes,
        d.flash_bytes as f64 / 1024.0,
        d.weights_bytes,
        d.ram_bytes,
        d.ram_bytes as f64 / 1024.0,
        d.static_ram_bytes,
        c.sram_bytes / 1024,
        if d.weights_in_sram { "copied into SRAM at boot (no flash penalty)" } else { "read from flash (they do not fit the SRAM)" },
        d.star.worst_instructions,
        d.star.est_time_us,
        100.0 * d.star.budget_share,
        yes(d.same_bits_as_star_row)
    );
    s += &format!(
        "| configuration | fwd+grad evals | worst instr | median instr | instr/MAC | est. cycles | time @{} MHz (us) | share of 10 ms | fits 10 ms | fits 2.5 ms |\n",
        c.clock_mhz
    );
    s += "|---|---|---|---|---|---|---|---|---|---|\n";
    for row in &r.rows {
        s += &format!(
            "| {} | {} | {} | {} | {:.2} | {:.0} | {:.0} | {:.1}% | {} | {} |\n",
            row.config,
            row.evaluations,
            row.worst_instructions,
            row.median_instructions,
            row.instr_per_mac,
            row.est_cycles,
            row.est_time_us,
            100.0 * row.budget_share,
            yes(row.fits),
            yes(row.fits_2_5_ms)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_corrupt_policy_names_its_cause_and_places_nothing() {
        let dir = std::env::temp_dir().join(format!("wcet-place-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut bytes =
            std::fs::read(crate::workspace::current().robots().join("anymal/victim.img")).unwrap();
        let mid = bytes.len() / 2;
        bytes[mid] ^= 0x40;
        let bad = dir.join("bad.img");
        std::fs::write(&bad, &bytes).unwrap();
        let images = dir.join("images");
        std::fs::create_dir_all(&images).unwrap();
        let e = match place_policy(&images, Some(&bad)) {
            Ok(_) => panic!("a corrupt image was placed"),
            Err(e) => format!("{e:#}"),
        };
        assert!(e.to_lowercase().contains("crc"), "{e}");
        assert!(!images.join("victim.img").exists(), "a refused image is not placed");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn cost_model_arithmetic() {
        let out = "CONFIG name=victim evaluations=0 ticks=32 worst=66280 median=66240 digest=00ff safe=0\n\
            STACK peak=11228 size=4194292\nDONE\n";
        let (rows, _) = parse_board_output(out).unwrap();
        let r = &report_rows(&rows, 0, &Mcu::M4f.cost())[0];
        let cycles = 66280.0 * 1.65 + macs_of("victim", 0) as f64 * 1.25;
        assert_eq!(r.est_cycles, cycles);
        assert!((r.est_time_us - cycles / 168.0).abs() < 1e-9);
        assert!(r.fits && r.budget_share < 0.2);
        // 817 us: inside 2.5 ms too; the same tick at 4x the instructions is not.
        assert!(r.fits_2_5_ms);
        let slow = BoardRow { worst: 4 * 66280, ..rows[0].clone() };
        let r = &report_rows(&[slow], 0, &Mcu::M4f.cost())[0];
        assert!(r.fits && !r.fits_2_5_ms, "{} us", r.est_time_us);
    }
}
