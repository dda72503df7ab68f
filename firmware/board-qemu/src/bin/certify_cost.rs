//! The instruction cost of one certified bound (`firmware::certify::certify`) on the
//! emulated board, per method, for the embedded victim (issue 33, item 1: "its cost per
//! call on the M4F"). Not a tick configuration: a bound need not fit the tick, so it is not
//! among the measurement program's rows (and its golden counts).
//!
//! For `CALLS` observations of the firmware's demo sequence (seeded), at the board's raw
//! and normalised budgets (`firmware::replay::BOARD_RAW_BUDGET`, `BOARD_BUDGET`), it counts
//! each call's instructions with SysTick (under `-icount shift=0`, 1000 / MHz instructions
//! per count) and prints, per method and unit,
//! `CERTIFY method=<ibp|crown-ibp|crown> unit=<raw|normalised> calls=<n> worst=<instr>
//! median=<instr> width_milli=<sum of action widths x 1000>`, then `STACK peak=<bytes>`
//! and `DONE`. Exit 4: the victim was rejected; 5: a bound failed.
//!
//! Run (from firmware/board-qemu, with the Debian cross toolchain of scripts/install-cross.sh):
//! `RUSTC_BOOTSTRAP=1 STAR_BOARD_IMAGES=../../robots/anymal cargo build --release
//! --bin certify_cost`, then `qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic
//! -monitor none -semihosting-config enable=on,target=native -icount shift=0 -kernel
//! target/thumbv7em-none-eabihf/release/certify_cost`.
#![no_std]
#![no_main]

use core::ptr::addr_of_mut;

use board_qemu::{exit, instructions, stack_peak, start_with_victim, BOARD, SYSTICK_MHZ};
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use firmware::certify::{budget, certify, BoundMethod, VictimCertifyWork};
use firmware::demo::random_observation;
use firmware::replay::{BOARD_BUDGET, BOARD_RAW_BUDGET, BOARD_SEED};
use firmware::rng::FirmwareRng;

/// The victim's certifier scratch (12.5 KiB), static as on a deployed part.
static mut WORK: VictimCertifyWork = VictimCertifyWork::new();

/// Observations measured per method and unit.
const CALLS: usize = 8;

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    hprintln!("PANIC");
    exit(101)
}

#[entry]
fn main() -> ! {
    let policy = start_with_victim();
    // SAFETY: the only reference to WORK, in this single-threaded program.
    let work = unsafe { &mut *addr_of_mut!(WORK) };
    hprintln!("BOARD {} systick_mhz={} calls={}", BOARD, SYSTICK_MHZ, CALLS);
    for spec in [BOARD_RAW_BUDGET, BOARD_BUDGET] {
        let Ok(b) = budget(spec, &policy) else { exit(5) };
        for method in BoundMethod::ALL {
            let mut rng = FirmwareRng::seed_from_u64(BOARD_SEED);
            let mut counts = [0u32; CALLS];
            let mut width = 0.0f32;
            for c in counts.iter_mut() {
                let obs = random_observation(&mut rng);
                let (r, n) = instructions(|| certify(&policy, &obs, &b, method, work));
                let Ok(bounds) = r else { exit(5) };
                width += bounds.action_width();
                *c = n;
            }
            counts.sort_unstable();
            hprintln!(
                "CERTIFY method={} unit={} calls={} worst={} median={} width_milli={}",
                method.name(),
                spec.unit.name(),
                CALLS,
                counts[CALLS - 1],
                counts[CALLS / 2],
                (width / CALLS as f32 * 1000.0) as u32
            );
        }
    }
    let (peak, size) = stack_peak();
    hprintln!("STACK peak={} size={}", peak, size);
    hprintln!("DONE");
    exit(0)
}
