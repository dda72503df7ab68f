//! Puts the emulated board's memory map (memory/<machine>.x, chosen by `STAR_BOARD_MCU`)
//! where the linker finds it as memory.x, writes the board's constants (mcu.rs), and copies
//! the weights images named by `STAR_BOARD_IMAGES` (a folder with victim.img and mask.img, and optionally an imported
//! policy's imported.img) into OUT_DIR for `include_bytes!`.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    // The emulated board (`host-sim wcet --mcu` sets it): its memory map and SysTick clock.
    println!("cargo:rerun-if-env-changed=STAR_BOARD_MCU");
    println!("cargo:rerun-if-env-changed=STAR_BOARD_ONLY");
    let mcu = env::var("STAR_BOARD_MCU").unwrap_or_else(|_| "m4f".into());
    let (machine, core, systick_mhz) = match mcu.as_str() {
        "m4f" => ("mps2-an386", "cortex-m4", 25),
        "m7" => ("mps2-an500", "cortex-m7", 25),
        "m33" => ("mps2-an505", "cortex-m33", 20),
        "m55" => ("mps3-an547", "cortex-m55", 32),
        other => panic!("STAR_BOARD_MCU={other}: one of m4f, m7, m33, m55"),
    };
    let memory = if machine == "mps2-an500" { "mps2-an386" } else { machine };
    let map = PathBuf::from("memory").join(format!("{memory}.x"));
    fs::copy(&map, out.join("memory.x")).unwrap_or_else(|e| panic!("{}: {e}", map.display()));
    println!("cargo:rerun-if-changed={}", map.display());
    println!("cargo:rustc-link-search={}", out.display());
    // Under `-icount shift=0` an instruction takes 1 ns and SysTick (core clock source)
    // counts at the machine's system clock: 1000 / MHz instructions per count.
    // The modelled part's SRAM (host-sim's cost model, `mcu::cost::model(..).sram_bytes`,
    // which the host's board build passes): the `pil` program sizes its policy buffer from
    // it (`firmware::link::session::policy_capacity`). Not given (a build by hand), 0: that
    // program then holds no policy, and says so in its `Hello`.
    println!("cargo:rerun-if-env-changed=STAR_BOARD_SRAM_BYTES");
    let sram = env::var("STAR_BOARD_SRAM_BYTES")
        .map_or(0, |v| v.parse::<u64>().unwrap_or_else(|e| panic!("STAR_BOARD_SRAM_BYTES={v}: {e}")));
    let consts = format!(
        "/// The emulated core and board.\npub const BOARD: &str = \"{core} {machine}\";\n\
         /// SysTick counts per microsecond (the machine's system clock, MHz).\npub const SYSTICK_MHZ: u32 = {systick_mhz};\n\
         /// The modelled part's SRAM (bytes; `STAR_BOARD_SRAM_BYTES`, 0 if not given).\npub const SRAM_BYTES: usize = {sram};\n"
    );
    fs::write(out.join("mcu.rs"), consts).expect("write mcu.rs");
    // no_panic.rs's `--cfg panic_probe` (a build that keeps the panic paths, to find them).
    println!("cargo::rustc-check-cfg=cfg(panic_probe)");
    println!("cargo:rerun-if-env-changed=STAR_BOARD_IMAGES");
    let dir = PathBuf::from(env::var("STAR_BOARD_IMAGES").unwrap_or_else(|_| {
        panic!("set STAR_BOARD_IMAGES to a folder with victim.img and mask.img (host-sim wcet does)")
    }));
    for name in ["victim.img", "mask.img"] {
        let src = dir.join(name);
        println!("cargo:rerun-if-changed={}", src.display());
        fs::copy(&src, out.join(name)).unwrap_or_else(|e| panic!("{}: {e}", src.display()));
    }
    // Optional images, empty if absent: an imported policy's shaped image (`host-sim wcet
    // --policy`) and the learned attacks' networks (critic, optimal adversary, PA-AD
    // director; `host-sim wcet` writes stand-ins).
    for name in ["imported.img", "critic.img", "optimal.img", "pa-ad.img"] {
        let src = dir.join(name);
        println!("cargo:rerun-if-changed={}", src.display());
        let bytes = fs::read(&src).unwrap_or_default();
        fs::write(out.join(name), bytes).unwrap_or_else(|e| panic!("write {name}: {e}"));
    }
}
