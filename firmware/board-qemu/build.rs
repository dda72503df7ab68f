//! Puts memory.x where the linker finds it and copies the weights images named by
//! `STAR_BOARD_IMAGES` (a folder with victim.img and mask.img, and optionally an imported
//! policy's imported.img) into OUT_DIR for `include_bytes!`.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::write(out.join("memory.x"), include_bytes!("memory.x")).expect("write memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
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
    // An imported policy's shaped image (optional: `host-sim wcet --policy`); empty if none.
    let imported = dir.join("imported.img");
    println!("cargo:rerun-if-changed={}", imported.display());
    let bytes = fs::read(&imported).unwrap_or_default();
    fs::write(out.join("imported.img"), bytes).expect("write imported.img");
}
