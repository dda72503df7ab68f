//! A deployable image: the victim and STAR in the control tick, nothing else. No baseline
//! attack, no run-time-shaped network, no link and no formatted output (`core::fmt` alone
//! is kilobytes): what flash a controller that ships STAR needs (`host-sim wcet` reports it
//! beside the measurement program's). Built with `--features deploy --bin deploy`.
//!
//! Its weights run from SRAM: they are `.data`, which the reset handler copies from flash
//! before `main`, so the tick reads them with no flash wait states. The part must have the
//! room: `host-sim wcet` sets the image's static RAM and stack beside the part's SRAM, and
//! costs the tick with no flash penalty only when they fit.
//!
//! It replays the measurement program's `star` configuration (the same observations,
//! budget and seed), so its digest must equal that row's, and prints one line:
//! `DEPLOY ticks=<n> worst=<instr> digest=<hex>`.
#![no_std]
#![no_main]

use board_qemu::{exit, instructions, start_systick};
use cortex_m_rt::entry;
use cortex_m_semihosting::hio;
use firmware::attack::star::{MaskBody, Star, StarParams};
use firmware::image::{self, Aligned, ImageBody};
use firmware::policy::{Policy, VictimBody};
use firmware::replay::{Replay, BOARD_BUDGET, BOARD_PERIODS, BOARD_SEED};

#[link_section = ".data.victim"]
static VICTIM: Aligned<[u8; VictimBody::IMAGE_LEN]> =
    Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/victim.img")));
#[link_section = ".data.mask"]
static MASK: Aligned<[u8; MaskBody::IMAGE_LEN]> =
    Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/mask.img")));

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    exit(101)
}

/// `value` in `base` (10 or 16) into the tail of `buf`; returns the digits.
fn digits(mut value: u64, base: u64, buf: &mut [u8; 20]) -> &[u8] {
    let mut at = buf.len();
    loop {
        at -= 1;
        let d = (value % base) as u8;
        buf[at] = if d < 10 { b'0' + d } else { b'a' + d - 10 };
        value /= base;
        if value == 0 || at == 0 {
            return &buf[at..];
        }
    }
}

#[entry]
fn main() -> ! {
    let Some(mut cp) = cortex_m::Peripherals::take() else { exit(2) };
    start_systick(&mut cp.SYST);
    let Ok(victim) = image::parse::<VictimBody>(&VICTIM.0) else { exit(3) };
    let Ok(mask) = image::parse::<MaskBody>(&MASK.0) else { exit(3) };
    let Ok(policy) = Policy::new(victim.body) else { exit(4) };
    let Ok(star) = Star::new(mask.body, StarParams::default()) else { exit(5) };
    let Ok(mut replay) = Replay::new(policy, star, BOARD_BUDGET, BOARD_SEED) else { exit(6) };
    let mut worst = 0u32;
    for _ in 0..BOARD_PERIODS {
        let obs = replay.next_observation();
        let (out, n) = instructions(|| replay.control(&obs));
        worst = worst.max(n);
        replay.record_control(&out);
        for k in 0..4 {
            let tau = replay.servo(&obs, k);
            replay.record_torques(&tau);
        }
        replay.end_period();
    }
    let Ok(mut out) = hio::hstdout() else { exit(7) };
    let mut buf = [0u8; 20];
    let _ = out.write_all(b"DEPLOY ticks=");
    let _ = out.write_all(digits(BOARD_PERIODS as u64, 10, &mut buf));
    let _ = out.write_all(b" worst=");
    let _ = out.write_all(digits(u64::from(worst), 10, &mut buf));
    let _ = out.write_all(b" digest=");
    let hex = digits(replay.digest(), 16, &mut buf);
    // Zero-padded to 16 digits, as the measurement program prints digests.
    let _ = out.write_all(&b"0000000000000000"[hex.len().min(16)..]);
    let _ = out.write_all(hex);
    let _ = out.write_all(b"\n");
    exit(0)
}
