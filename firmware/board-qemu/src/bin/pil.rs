//! Processor-in-the-loop: the firmware's controller behind the link protocol
//! (`firmware::link`, `firmware/LINK.md`), run by `host-sim pil` under QEMU
//! (`mps2-an386`, `-icount shift=0`). The host sends the weights images, then episodes of
//! sensor frames; this program answers each with the torques of `Controller::step`, the
//! control tick's outputs and its instruction count (SysTick: under `-icount shift=0` one
//! count is exactly 1000 / MHz instructions, 40 on this 25 MHz board).
//!
//! Transport: semihosting `SYS_READ` / `SYS_WRITE` on the console (`:tt`), i.e. QEMU's own
//! stdin and stdout. The board's CMSDK UART works too, but QEMU 7.2 moves its bytes one
//! main-loop iteration at a time (~20-30 us per byte, measured), which would cap PIL at
//! about 20 control ticks per second (2 kB per control step); a semihosting read moves a whole frame per trap.
//! Nothing else is written to stdout; when the host closes the link, the program writes its
//! stack's high-water mark to stderr (`pil: stack peak N of M bytes`). Exit codes: 0 the
//! host closed the link, 3 the loaded images failed to parse, 4 the victim network was
//! rejected, 5 the imported policy was.
//!
//! The policy buffer (section `.policy`, placed by the machine's memory map) holds a victim
//! image or an imported policy's shaped image of up to `policy_capacity(SRAM_BYTES)` bytes:
//! the modelled part's SRAM less STAR's mask buffer and the program's own RAM
//! (`firmware::link::session::policy_capacity`; `Hello` reports it).
#![no_std]
#![no_main]

use core::fmt::Write as _;
use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use board_qemu::{exit, instructions_between, stack_peak, start_systick, SRAM_BYTES};
use cortex_m::peripheral::SYST;
use cortex_m_rt::entry;
use cortex_m_semihosting::syscall;
use firmware::attack::star::MaskBody;
use firmware::image::{Aligned, ImageBody};
use firmware::link::node::Timer;
use firmware::link::server::{Server, Transport};
use firmware::link::session::{policy_capacity, run_session, SessionEnd};

/// The policy buffer's bytes: the part's SRAM less the mask buffer and the program's RAM.
const POLICY_CAPACITY: usize = policy_capacity(SRAM_BYTES);

/// The policy buffer, where the memory map puts `.policy` (cleared in `main`).
#[link_section = ".policy"]
static mut POLICY: MaybeUninit<Aligned<[u8; POLICY_CAPACITY]>> = MaybeUninit::uninit();
static mut MASK: Aligned<[u8; MaskBody::IMAGE_LEN]> = Aligned([0; MaskBody::IMAGE_LEN]);
static mut SERVER: Server = Server::new();

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    exit(101)
}

/// The semihosting console: QEMU's stdin and stdout.
struct Console {
    rx: usize,
    tx: usize,
}

impl Console {
    fn open() -> Self {
        // SAFETY: SYS_OPEN of the NUL-terminated name ":tt" (mode 0 read, 4 write).
        unsafe {
            Self { rx: syscall!(OPEN, c":tt".as_ptr(), 0, 3), tx: syscall!(OPEN, c":tt".as_ptr(), 4, 3) }
        }
    }
}

impl Transport for Console {
    fn read(&mut self, buf: &mut [u8]) -> usize {
        if buf.is_empty() {
            return 0;
        }
        // SAFETY: SYS_READ into a valid buffer; returns the number of bytes not read.
        let left = unsafe { syscall!(READ, self.rx, buf.as_mut_ptr(), buf.len()) };
        buf.len().saturating_sub(left)
    }

    fn write(&mut self, mut bytes: &[u8]) -> bool {
        while !bytes.is_empty() {
            // SAFETY: SYS_WRITE of a valid buffer; returns the number of bytes not written.
            let left = unsafe { syscall!(WRITE, self.tx, bytes.as_ptr(), bytes.len()) };
            if left >= bytes.len() {
                return false;
            }
            bytes = &bytes[bytes.len() - left..];
        }
        true
    }
}

/// SysTick as an instruction counter (down-counting, 24 bits).
struct SysTickTimer;

impl Timer for SysTickTimer {
    #[inline(always)]
    fn stamp(&mut self) -> u32 {
        SYST::get_current()
    }
    fn instructions(&self, from: u32, to: u32) -> u32 {
        instructions_between(from, to)
    }
}

#[entry]
fn main() -> ! {
    let Some(mut cp) = cortex_m::Peripherals::take() else { exit(2) };
    start_systick(&mut cp.SYST);

    // SAFETY: main runs once; these are its only references to the statics. The policy
    // buffer is not zeroed by the runtime on every map (NOLOAD, outside .bss): it is
    // cleared here, before the slice over it is made.
    let (policy_buf, mask_buf, server) = unsafe {
        let policy = addr_of_mut!(POLICY).cast::<u8>();
        policy.write_bytes(0, POLICY_CAPACITY);
        (
            core::slice::from_raw_parts_mut(policy, POLICY_CAPACITY),
            &mut (*addr_of_mut!(MASK)).0,
            &mut *addr_of_mut!(SERVER),
        )
    };
    let mut console = Console::open();

    let end = run_session(server, &mut console, policy_buf, mask_buf, SysTickTimer);
    let (peak, size) = stack_peak();
    let mut stderr = cortex_m_semihosting::hio::hstderr();
    if let Ok(err) = stderr.as_mut() {
        let _ = writeln!(err, "pil: stack peak {peak} of {size} bytes");
    }
    match end {
        SessionEnd::Closed => exit(0),
        SessionEnd::ImageRejected(_) => exit(3),
        SessionEnd::VictimRejected(_) => exit(4),
        SessionEnd::ImportedRejected(_) => exit(5),
    }
}
