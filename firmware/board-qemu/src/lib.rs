//! What the board's programs (the measurement program, `pil`, `deploy`) share: the emulated
//! board's constants, SysTick as an exact instruction counter under QEMU's
//! `-icount shift=0`, the stack high-water mark, and the exit to QEMU.
#![no_std]
// `loop {}` after QEMU's exit call never runs: there is nothing to wait for.
#![allow(clippy::empty_loop)]

use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_semihosting::debug;

// BOARD ("<core> <machine>") and SYSTICK_MHZ, written by build.rs for `STAR_BOARD_MCU`.
include!(concat!(env!("OUT_DIR"), "/mcu.rs"));

/// The shipped victim's weights image embedded by build.rs (`STAR_BOARD_IMAGES/victim.img`).
pub static VICTIM: &firmware::image::Aligned<[u8]> =
    &firmware::image::Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/victim.img")));

/// What a measurement program starts with: the core peripherals taken, SysTick counting
/// ([`start_systick`]) and the embedded [`VICTIM`] parsed into its policy. Exits 2 without
/// the peripherals, 3 if the image is rejected, 4 if its network is.
pub fn start_with_victim() -> firmware::policy::Policy<'static> {
    let Some(mut cp) = cortex_m::Peripherals::take() else { exit(2) };
    start_systick(&mut cp.SYST);
    let Ok(img) = firmware::image::parse::<firmware::policy::VictimBody>(&VICTIM.0) else { exit(3) };
    let Ok(policy) = firmware::policy::Policy::new(img.body) else { exit(4) };
    policy
}

/// Starts SysTick free-running on the core clock over its full 24 bits.
pub fn start_systick(syst: &mut SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
}

/// The instructions between two SysTick readings (it counts down, 24 bits): under
/// `-icount shift=0` an instruction takes 1 ns and SysTick counts at the machine's clock,
/// so one count is `1000 / SYSTICK_MHZ` instructions (40 at 25 MHz).
#[inline(always)]
pub fn instructions_between(from: u32, to: u32) -> u32 {
    let counts = from.wrapping_sub(to) & 0x00FF_FFFF;
    (u64::from(counts) * 1000 / u64::from(SYSTICK_MHZ)) as u32
}

/// Instructions spent in `f`.
#[inline(always)]
pub fn instructions<R>(f: impl FnOnce() -> R) -> (R, u32) {
    let start = SYST::get_current();
    let r = f();
    (r, instructions_between(start, SYST::get_current()))
}

/// Exits QEMU with `code` (SYS_EXIT_EXTENDED, then the plain exit).
pub fn exit(code: u32) -> ! {
    let block = [0x20026usize, code as usize];
    // SAFETY: semihosting call with a valid parameter block.
    unsafe { cortex_m_semihosting::syscall(0x20, &block) };
    debug::exit(if code == 0 { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {}
}

extern "C" {
    static _stack_start: u32;
    static _stack_end: u32;
}

/// The stack's high-water mark and its size (bytes): cortex-m-rt paints
/// `[_stack_end, _stack_start)` with `0xCCCCCCCC`, so the lowest word that is not the paint
/// marks the peak.
pub fn stack_peak() -> (usize, usize) {
    let (top, bottom) =
        (core::ptr::addr_of!(_stack_start) as usize, core::ptr::addr_of!(_stack_end) as usize);
    let mut p = bottom;
    // SAFETY: word-aligned reads of the stack region, below the live stack.
    while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == 0xCCCC_CCCC {
        p += 4;
    }
    (top - p, top - bottom)
}
