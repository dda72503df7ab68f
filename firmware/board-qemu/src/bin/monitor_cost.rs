//! The instruction cost of the sensor-consistency monitor (`firmware::monitor`, issue 33,
//! item 3: "the monitor's instruction cost on the M4F") on the emulated board, for the
//! embedded victim. A program of its own, like `certify_cost`: the measurement program's
//! rows (and their golden counts) run the shipped configuration, monitor off.
//!
//! Counted with SysTick (under `-icount shift=0`, 1000 / MHz instructions per count; 40 at
//! 25 MHz, the granularity of every figure), `CALLS` calls each, it prints:
//!
//! - `MONITOR path=consistent ...`: `MonitorState::observe` on a consistent sequence (every
//!   joint at a constant velocity, the body still): every check, no alarm;
//! - `MONITOR path=flagged ...`: the same on the firmware's demo observations, independent
//!   draws, so nearly every check fails and the estimates are computed (`alarms=` says how
//!   many calls were flagged);
//! - `TICK monitor=<off|flag|substitute> readings=<consistent|demo> ...`: the whole control
//!   tick (`Controller::control_tick`, no attack) on either sequence, monitor off, flagging,
//!   substituting: the monitor's share of a tick is the difference;
//!
//! each as `calls=<n> worst=<instr> median=<instr>`, then `STACK peak=<bytes>` and `DONE`.
//! Exit 3/4: the victim image or body was rejected; 5: a tick did not run.
//!
//! Run (from firmware/board-qemu, with the Debian cross toolchain of scripts/install-cross.sh):
//! `RUSTC_BOOTSTRAP=1 STAR_BOARD_IMAGES=../../robots/anymal cargo build --release
//! --bin monitor_cost`, then `qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic
//! -monitor none -semihosting-config enable=on,target=native -icount shift=0 -kernel
//! target/thumbv7em-none-eabihf/release/monitor_cost`.
#![no_std]
#![no_main]

use core::hint::black_box;

use board_qemu::{exit, instructions, stack_peak, start_with_victim, BOARD, SYSTICK_MHZ};
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use firmware::attack::{Budget, NoAttack};
use firmware::controller::{Controller, ControllerConfig, Tick};
use firmware::demo::random_observation;
use firmware::monitor::{MonitorAction, MonitorConfig, MonitorState};
use firmware::obs::Observation;
use firmware::replay::BOARD_SEED;
use firmware::rng::FirmwareRng;

/// Calls measured per row.
const CALLS: usize = 32;

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    hprintln!("PANIC");
    exit(101)
}

fn report(what: &str, counts: &mut [u32; CALLS], extra: u64) {
    counts.sort_unstable();
    hprintln!(
        "{} calls={} worst={} median={} alarms={}",
        what,
        CALLS,
        counts[CALLS - 1],
        counts[CALLS / 2],
        extra
    );
}

/// The control period's readings: the demo's independent draws (`consistent = false`) or
/// a consistent sequence (joints at constant velocity, body still).
fn readings(consistent: bool) -> [Observation; CALLS] {
    let mut rng = FirmwareRng::seed_from_u64(BOARD_SEED);
    let first = random_observation(&mut rng);
    let mut out = [first; CALLS];
    for (k, o) in out.iter_mut().enumerate() {
        if consistent {
            *o = Observation { ang_vel: [0.0; 3], up_in_body: [0.0, 0.0, 1.0], ..first };
            for (q, v) in o.joint_pos.iter_mut().zip(&first.joint_vel) {
                *q += 0.01 * k as f32 * *v;
            }
        } else {
            *o = random_observation(&mut rng);
        }
    }
    out
}

#[entry]
fn main() -> ! {
    let policy = start_with_victim();
    hprintln!("BOARD {} systick_mhz={} calls={}", BOARD, SYSTICK_MHZ, CALLS);
    let flag = MonitorConfig::with_action(MonitorAction::Flag);
    for (what, consistent) in [("MONITOR path=consistent", true), ("MONITOR path=flagged", false)] {
        let obs = readings(consistent);
        let mut m = MonitorState::new();
        // The first call has no history: not counted.
        black_box(m.observe(&flag, Tick(0), &obs[0]));
        let mut counts = [0u32; CALLS];
        for (k, c) in counts.iter_mut().enumerate().skip(1) {
            let r = black_box(&obs[k]);
            let (v, n) = instructions(|| m.observe(&flag, Tick(4 * k as u64), r));
            black_box(v);
            *c = n;
        }
        counts[0] = counts[1];
        report(what, &mut counts, m.alarms);
    }
    let budget = Budget::normalised(0.0);
    let rows = [
        ("TICK monitor=off readings=consistent", MonitorAction::Off, true),
        ("TICK monitor=flag readings=consistent", MonitorAction::Flag, true),
        ("TICK monitor=off readings=demo", MonitorAction::Off, false),
        ("TICK monitor=flag readings=demo", MonitorAction::Flag, false),
        ("TICK monitor=substitute readings=demo", MonitorAction::Substitute, false),
    ];
    for (what, action, consistent) in rows {
        let obs = readings(consistent);
        let config =
            ControllerConfig { monitor: MonitorConfig::with_action(action), ..ControllerConfig::paper(80.0) };
        let Ok(mut c) = Controller::new(policy.clone(), config) else { exit(5) };
        let mut rng = FirmwareRng::seed_from_u64(BOARD_SEED);
        let mut counts = [0u32; CALLS];
        for (k, n) in counts.iter_mut().enumerate() {
            let r = black_box(&obs[k]);
            let (out, i) =
                instructions(|| c.control_tick(Tick(4 * k as u64), r, &mut NoAttack, &budget, &mut rng));
            if out.is_none() {
                exit(5)
            }
            black_box(out);
            *n = i;
        }
        report(what, &mut counts, c.monitor().alarms);
    }
    let (peak, size) = stack_peak();
    hprintln!("STACK peak={} size={}", peak, size);
    hprintln!("DONE");
    exit(0)
}
