//! Link-time proof that the firmware's tick and its PIL link have no reachable panic: this
//! program runs the full control and servo ticks under every attack on opaque inputs, and
//! the link's session (`run_session`: frame decoder, image loader, controller node) on
//! opaque bytes, the certified bounds (`firmware::certify`, every method) on opaque
//! observations and budgets, and the control tick with the sensor-consistency monitor on
//! (`firmware::monitor`, every action, opaque settings) under the attack that knows it
//! (`MonitorAware` around every attack); its
//! panic handler
//! calls a function that does not exist. If the optimiser cannot remove every panic path
//! (bounds checks, overflow, unwraps), the link fails with an undefined
//! `firmware_tick_reached_a_panic_path`. Built (not run) by `host-sim wcet` and the tests.
#![no_std]
#![no_main]
// `loop {}` after QEMU's exit call (or in the link-only no-panic program) never runs: there
// is nothing to wait for, so no `wfi`.
#![allow(clippy::empty_loop)]

use core::hint::black_box;

use cortex_m_rt::entry;
use firmware::attack::adaptive::MonitorAware;
use firmware::attack::star::{MaskBody, StarParams};
use firmware::attack::{AnyAttack, AttackSpec, Budget, BudgetUnit};
use firmware::certify::radius::certified_radius;
use firmware::certify::{certify, BoundMethod, VictimCertifyWork};
use firmware::controller::{Controller, ControllerConfig, Tick};
use firmware::image::{self, Aligned, ImageBody};
use firmware::link::node::NoTimer;
use firmware::link::server::{Server, Transport};
use firmware::link::session::run_session;
use firmware::monitor::{MonitorAction, MonitorConfig};
use firmware::obs::{Observation, OBS_DIM};
use firmware::policy::{Policy, VictimBody};
use firmware::replay::Replay;
use firmware::rng::FirmwareRng;

static VICTIM: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/victim.img")));
static MASK: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/mask.img")));

extern "C" {
    fn firmware_tick_reached_a_panic_path() -> !;
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    // SAFETY: never linked: this call only exists if a panic path survives optimisation.
    #[cfg(not(panic_probe))]
    unsafe {
        firmware_tick_reached_a_panic_path()
    }
    #[cfg(panic_probe)]
    loop {}
}

/// Bytes from nowhere the optimiser can see.
struct Opaque;

impl Transport for Opaque {
    fn read(&mut self, buf: &mut [u8]) -> usize {
        for b in buf.iter_mut() {
            *b = black_box(0);
        }
        black_box(buf.len())
    }
    fn write(&mut self, bytes: &[u8]) -> bool {
        black_box(bytes);
        black_box(true)
    }
}

static mut VICTIM_BUF: Aligned<[u8; VictimBody::IMAGE_LEN]> = Aligned([0; VictimBody::IMAGE_LEN]);
static mut MASK_BUF: Aligned<[u8; MaskBody::IMAGE_LEN]> = Aligned([0; MaskBody::IMAGE_LEN]);
static mut SERVER: Server = Server::new();

#[entry]
fn main() -> ! {
    if black_box(false) {
        link();
    }
    if black_box(false) {
        certify_path();
    }
    if black_box(false) {
        monitor_path();
    }
    let bytes: &[u8] = black_box(&VICTIM.0);
    let mask_bytes: &[u8] = black_box(&MASK.0);
    let (Ok(victim), Ok(mask)) = (image::parse::<VictimBody>(bytes), image::parse::<MaskBody>(mask_bytes))
    else {
        loop {}
    };
    let Ok(policy) = Policy::new(victim.body) else { loop {} };
    let spec = black_box(AttackSpec::TABLE[black_box(0usize) % AttackSpec::TABLE.len()]);
    let Ok(attack) = AnyAttack::new(spec, Some(mask.body), StarParams::default()) else { loop {} };
    let Ok(mut replay) = Replay::new(policy, attack, black_box(firmware::replay::BOARD_BUDGET), black_box(1))
    else {
        loop {}
    };
    let mut values = [0.0f32; OBS_DIM];
    loop {
        for v in values.iter_mut() {
            *v = black_box(0.0);
        }
        let obs = Observation::from_array(&values);
        let out = replay.control(black_box(&obs));
        black_box(&out);
        for k in 0..4 {
            black_box(replay.servo(&obs, k));
        }
        replay.end_period();
    }
}

static mut CERTIFY_WORK: VictimCertifyWork = VictimCertifyWork::new();

/// The certified bounds of the embedded victim, every method, on opaque observations and
/// budgets, forever.
fn certify_path() -> ! {
    let bytes: &[u8] = black_box(&VICTIM.0);
    let Ok(victim) = image::parse::<VictimBody>(bytes) else { loop {} };
    let Ok(policy) = Policy::new(victim.body) else { loop {} };
    // SAFETY: called once; the only reference to this static.
    let work = unsafe { &mut *core::ptr::addr_of_mut!(CERTIFY_WORK) };
    let mut budget = Budget::normalised(0.0);
    loop {
        let obs = Observation::from_array(&core::array::from_fn(|_| black_box(0.0)));
        budget.eps = core::array::from_fn(|_| black_box(0.0));
        let method = BoundMethod::ALL[black_box(0usize) % BoundMethod::ALL.len()];
        black_box(certify(&policy, &obs, &budget, method, work).ok());
        let unit = if black_box(true) { BudgetUnit::Raw } else { BudgetUnit::Normalised };
        black_box(certified_radius(&policy, &obs, unit, black_box(0.1), method, work, black_box(8)).ok());
    }
}

/// The control and servo ticks with the consistency monitor on (any action, opaque
/// settings) under the monitor-aware version of any attack, on opaque observations, ticks
/// and budgets, forever.
fn monitor_path() -> ! {
    let bytes: &[u8] = black_box(&VICTIM.0);
    let mask_bytes: &[u8] = black_box(&MASK.0);
    let (Ok(victim), Ok(mask)) = (image::parse::<VictimBody>(bytes), image::parse::<MaskBody>(mask_bytes))
    else {
        loop {}
    };
    let Ok(policy) = Policy::new(victim.body) else { loop {} };
    let spec = black_box(AttackSpec::TABLE[black_box(0usize) % AttackSpec::TABLE.len()]);
    let Ok(inner) = AnyAttack::new(spec, Some(mask.body), StarParams::default()) else { loop {} };
    let monitor = MonitorConfig {
        action: MonitorAction::ALL[black_box(0usize) % MonitorAction::ALL.len()],
        servo_period_s: black_box(0.0025),
        max_gap_ticks: black_box(8),
        joint_vel_tol: black_box(3.0),
        up_norm_tol: black_box(0.05),
        ang_vel_tol: black_box(1.0),
    };
    let mut attack = MonitorAware::new(inner, monitor, black_box(4)).with_margin(black_box(0.8));
    let config = ControllerConfig { monitor, ..ControllerConfig::paper(80.0) };
    let Ok(mut controller) = Controller::new(policy, config) else { loop {} };
    let mut rng = FirmwareRng::seed_from_u64(black_box(1));
    let mut budget = Budget::normalised(0.0);
    loop {
        let obs = Observation::from_array(&core::array::from_fn(|_| black_box(0.0)));
        budget.eps = core::array::from_fn(|_| black_box(0.0));
        black_box(controller.step(Tick(black_box(0)), &obs, &mut attack, &budget, &mut rng));
        if black_box(false) {
            controller.reset();
            firmware::attack::Attack::begin_episode(&mut attack);
        }
    }
}

/// The PIL link: load images from opaque bytes, then serve opaque frames forever.
fn link() -> ! {
    // SAFETY: called once; the only references to these statics.
    let (vb, mb, server) = unsafe {
        (
            &mut (*core::ptr::addr_of_mut!(VICTIM_BUF)).0,
            &mut (*core::ptr::addr_of_mut!(MASK_BUF)).0,
            &mut *core::ptr::addr_of_mut!(SERVER),
        )
    };
    // The session the `pil` program runs, on bytes the linker cannot see through.
    core::hint::black_box(run_session(server, &mut Opaque, vb, mb, NoTimer));
    loop {}
}
