//! The board program: the cross tools it needs, the stand-in weights images it embeds, its
//! build for the Cortex-M target, and the size of what it puts in flash and RAM.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use firmware::attack::critic::CriticBody;
use firmware::attack::optimal::AdversaryBody;
use firmware::attack::paad::DirectorBody;
use firmware::attack::star::MaskBody;
use firmware::demo::{random_mask, random_net, random_victim};
use firmware::image::{ImageBody, RobotId};
use firmware::policy::VictimBody;
use firmware::rng::FirmwareRng;

use super::Mcu;
use crate::image_io::encode;
use crate::params::Params;
use crate::workspace;

/// Seeds of the deterministic stand-in networks (the report needs no trained artifact; the
/// multiply-accumulate loops cost the same for any weights of these shapes).
pub const VICTIM_SEED: u64 = 3;
/// Seed of the stand-in mask network.
pub const MASK_SEED: u64 = 4;
/// Seeds of the stand-in critic, optimal adversary and PA-AD director (the learned rows).
pub const LEARNED_SEEDS: [u64; 3] = [5, 6, 7];

/// A stand-in network of any shape, from `seed` (std 0.5: unused by the mean the board runs).
fn stand_in<B: ImageBody>(seed: u64, fill: impl FnOnce(&mut B, &mut FirmwareRng)) -> Vec<u8> {
    let mut p = Params::<B>::zeroed();
    fill(p.get_mut(), &mut FirmwareRng::seed_from_u64(seed));
    encode(RobotId::Unspecified, p.get())
}

/// The stand-in images the board embeds: name and bytes (victim, mask, and the learned
/// attacks' critic, optimal adversary and PA-AD director).
pub fn stand_in_images() -> Vec<(&'static str, Vec<u8>)> {
    let [c, a, d] = LEARNED_SEEDS;
    vec![
        ("victim.img", stand_in::<VictimBody>(VICTIM_SEED, random_victim)),
        ("mask.img", stand_in::<MaskBody>(MASK_SEED, random_mask)),
        ("critic.img", stand_in::<CriticBody>(c, |b, r| random_net(b, 0.0, r))),
        ("optimal.img", stand_in::<AdversaryBody>(a, |b, r| random_net(&mut b.0, 0.5, r))),
        ("pa-ad.img", stand_in::<DirectorBody>(d, |b, r| random_net(b, 0.5, r))),
    ]
}

/// Where the stand-in images the board embeds are written: `board-qemu-images` in the
/// workspace's scratch folder.
pub fn images_dir() -> PathBuf {
    workspace::current().scratch("board-qemu-images")
}

/// Writes the stand-in images the board embeds ([`write_if_changed`]); returns their folder.
pub fn write_board_images(dir: &Path) -> Result<PathBuf> {
    fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (name, bytes) in stand_in_images() {
        write_if_changed(&dir.join(name), &bytes)?;
    }
    Ok(dir.to_path_buf())
}

/// Writes `bytes` to the board image `path` (atomically) unless it holds them already: an
/// unchanged image keeps its modification time, so the board's build script
/// (`rerun-if-changed`) and cargo leave the last build of the board program as it is
/// instead of building it again for the same bytes.
pub fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<()> {
    if fs::read(path).is_ok_and(|old| old == bytes) {
        return Ok(());
    }
    crate::image_io::write_atomic(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// The cross tools the board build and run need besides cargo and the board's compiler,
/// found on PATH, and the Debian packages that give them.
const TOOLS: [(&str, &str); 2] =
    [("arm-none-eabi-ld", "gcc-arm-none-eabi"), ("qemu-system-arm", "qemu-system-arm")];

/// The board crate's folder in the workspace.
fn board_crate() -> PathBuf {
    workspace::current().root().join("firmware/board-qemu")
}

/// The cargo that builds the board: `STAR_CROSS_CARGO` if set, else `cargo` on PATH.
pub fn cross_cargo() -> PathBuf {
    std::env::var_os("STAR_CROSS_CARGO").map_or_else(|| PathBuf::from("cargo"), PathBuf::from)
}

/// The compiler the board's `.cargo/config.toml` names (`build.rustc`: Debian's, whose
/// standard-library sources build `core` for the target), if the file names one.
pub fn board_rustc() -> Option<PathBuf> {
    let text = fs::read_to_string(board_crate().join(".cargo/config.toml")).ok()?;
    let config: toml::Table = toml::from_str(&text).ok()?;
    config.get("build")?.get("rustc")?.as_str().map(PathBuf::from)
}

/// The cross tools that are missing, by Debian package: `cargo` ([`cross_cargo`]; any, the
/// board's `.cargo/config.toml` names the compiler), that compiler ([`board_rustc`]), the
/// linker and QEMU.
pub fn missing_tools() -> Vec<&'static str> {
    let present = [
        (found(&cross_cargo()), "cargo-web"),
        (board_rustc().is_some_and(|rustc| found(&rustc)), "rustc-web"),
    ]
    .into_iter()
    .chain(TOOLS.map(|(bin, pkg)| (found(Path::new(bin)), pkg)));
    present.filter(|(ok, _)| !ok).map(|(_, pkg)| pkg).collect()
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

/// Whether `bin` exists: as given when it names a folder, else on PATH.
fn found(bin: &Path) -> bool {
    if bin.components().count() > 1 {
        return bin.exists();
    }
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(bin).exists()))
}

/// Where the board's programs are built for `mcu` (the Cortex-M4F's, which `pil` runs, in
/// target/board-qemu; the others beside it).
pub fn target_dir_for(mcu: Mcu) -> PathBuf {
    match mcu {
        Mcu::M4f => workspace::current().scratch("board-qemu"),
        other => workspace::current().scratch(&format!("board-qemu-{}", other.name())),
    }
}

/// The ELF of the board's program `bin` (`board-qemu`, `pil`) for the Cortex-M4F build.
pub fn elf(bin: &str) -> PathBuf {
    elf_for(Mcu::M4f, "release", bin)
}

/// The ELF of the board's program `bin` built for `mcu` (release profile).
pub fn elf_of(mcu: Mcu, bin: &str) -> PathBuf {
    elf_for(mcu, "release", bin)
}

fn elf_for(mcu: Mcu, profile: &str, bin: &str) -> PathBuf {
    target_dir_for(mcu).join(mcu.target()).join(profile).join(bin)
}

/// Builds the board's measurement program for `mcu` (and, for the Cortex-M4F, `pil` and
/// `no_panic` too); returns the measurement program's ELF.
pub fn build_board(images: &Path, mcu: Mcu) -> Result<PathBuf> {
    let only = if mcu == Mcu::M4f { &[][..] } else { &["--bin", "board-qemu"][..] };
    cargo_board(images, mcu, &[&["--release"][..], only].concat(), "the board program")?;
    Ok(elf_for(mcu, "release", "board-qemu"))
}

/// Builds the board's `pil` program for `mcu` (its policy buffer sized from the class's
/// part, `firmware::link::session::policy_capacity`); returns its ELF. For the Cortex-M4F,
/// [`build_board`] builds it with the other programs.
pub fn build_pil(images: &Path, mcu: Mcu) -> Result<PathBuf> {
    if mcu == Mcu::M4f {
        build_board(images, mcu)?;
    } else {
        cargo_board(images, mcu, &["--release", "--bin", "pil"], "the PIL program")?;
    }
    Ok(elf_for(mcu, "release", "pil"))
}

/// Builds the deployable image for `mcu` (`--features deploy --bin deploy`, profile
/// `deploy`: built for size); returns its ELF.
pub fn build_deploy(images: &Path, mcu: Mcu) -> Result<PathBuf> {
    let args = ["--profile", "deploy", "--features", "deploy", "--bin", "deploy"];
    cargo_board(images, mcu, &args, "the deployable image")?;
    Ok(elf_for(mcu, "deploy", "deploy"))
}

/// `cargo build ARGS` in the board crate for `mcu`, embedding the weights images in
/// `images`.
fn cargo_board(images: &Path, mcu: Mcu, args: &[&str], what: &str) -> Result<()> {
    let missing = missing_tools();
    if !missing.is_empty() {
        bail!(
            "the Cortex-M cross toolchain is not installed (missing Debian packages: {}); run scripts/install-cross.sh",
            missing.join(" ")
        );
    }
    let cargo = cross_cargo();
    let mut cmd = Command::new(&cargo);
    cmd.arg("build").args(args).arg("--quiet").current_dir(board_crate());
    cmd.args(["--target", mcu.target()]);
    if mcu.has_double_fpu() {
        cmd.args(["--features", "hw-f64"]);
    }
    if let Some(cpu) = mcu.target_cpu() {
        // Appended to the board's .cargo/config.toml rustflags for the target.
        cmd.arg("--config").arg(format!("target.{}.rustflags=[\"-C\", \"target-cpu={cpu}\"]", mcu.target()));
    }
    // A `cargo run` of host-sim exports the rustup toolchain's settings: clear them so the
    // board's .cargo/config.toml (Debian's rustc, build-std) decides.
    for (k, _) in std::env::vars_os() {
        let k = k.to_string_lossy().into_owned();
        if k.starts_with("CARGO") || k.starts_with("RUST") {
            cmd.env_remove(&k);
        }
    }
    // Every row is measured (`STAR_BOARD_ONLY` is for scripts/m4-cycles.sh's traced runs).
    cmd.env_remove("STAR_BOARD_ONLY");
    cmd.env("RUSTC_BOOTSTRAP", "1")
        .env("STAR_BOARD_IMAGES", images)
        .env("STAR_BOARD_MCU", mcu.name())
        .env("STAR_BOARD_SRAM_BYTES", mcu.cost().sram_bytes.to_string())
        .env("CARGO_TARGET_DIR", target_dir_for(mcu));
    let status = cmd.status().with_context(|| format!("running {} for {what}", cargo.display()))?;
    if !status.success() {
        bail!("building {what} for the {} failed ({status})", mcu.core());
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The board is built by whichever cargo is found; the compiler is the one its
    /// `.cargo/config.toml` names (Debian's, with the standard-library sources).
    #[test]
    fn the_board_compiler_is_the_one_its_cargo_config_names() {
        assert_eq!(board_rustc(), Some(PathBuf::from("/usr/bin/rustc")));
        assert!(found(Path::new("sh")), "a tool on PATH is found by name");
        assert!(!found(Path::new("no-such-tool-anywhere")));
        assert!(!found(Path::new("/no/such/dir/cargo")));
    }
}
