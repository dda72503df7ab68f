//! The firmware on an emulated Cortex-M (QEMU `mps2-an386` Cortex-M4F by default; `mps2-an500`
//! M7, `mps2-an505` M33, `mps3-an547` M55 with `STAR_BOARD_MCU`), run with `-icount shift=0`.
//!
//! For every tick configuration (victim only, victim + each attack, the learned attacks
//! when their images are embedded, the 400 Hz servo tick)
//! it replays the firmware's deterministic observation sequence through the real control
//! loop, counts the instructions of each tick with SysTick (core clock; under
//! `-icount shift=0` one SysTick count is exactly 1000 / MHz instructions: 40 at 25 MHz), and prints one line per
//! configuration with the worst and median count and the digest of every output. At the
//! end it prints the stack high-water mark (the stack is painted by cortex-m-rt).
//!
//! Output lines (parsed by `host-sim wcet`):
//! `CONFIG name=<n> evaluations=<e> ticks=<k> worst=<instr> median=<instr> digest=<hex> safe=<0|1>`
//! `STACK peak=<bytes> size=<bytes>` and a final `DONE`.
#![no_std]
#![no_main]

use core::fmt::Write as _;
use core::ptr::addr_of_mut;

use board_qemu::{exit, instructions, stack_peak, start_systick, BOARD, SYSTICK_MHZ};
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use firmware::attack::critic::CriticBody;
use firmware::attack::optimal::AdversaryBody;
use firmware::attack::paad::DirectorBody;
use firmware::attack::star::{MaskBody, StarParams};
use firmware::attack::{AnyAttack, AttackNets, AttackSpec};
use firmware::controller::Mode;
use firmware::digest::Digest;
use firmware::image::{self, Aligned};
use firmware::imported::ImportedPolicy;
use firmware::obs::OBS_DIM;
use firmware::pod::F32Pod;
use firmware::policy::{victim_shape, Policy, VictimBody, VictimTrace};
use firmware::replay::{ImportedReplay, Replay};
use firmware::shaped::{ShapedMlp, Workspace};
use firmware::shaped_image;

use firmware::replay::{
    BOARD_BUDGET, BOARD_EPS as EPS, BOARD_PERIODS as PERIODS, BOARD_RAW_ATTACKS, BOARD_RAW_BUDGET,
    BOARD_SEED as SEED,
};

static VICTIM: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/victim.img")));
static MASK: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/mask.img")));
/// An imported policy's shaped image, or nothing (`host-sim wcet --policy` puts it there).
static IMPORTED: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/imported.img")));
/// The learned attacks' networks, or nothing each (the critic, optimal and PA-AD rows).
static CRITIC: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/critic.img")));
static ADVERSARY: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/optimal.img")));
static DIRECTOR: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/pa-ad.img")));

/// The run-time-shaped network's workspace (fixed by the shape bounds: 16 KiB).
static mut WORK: Workspace = Workspace::new();

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    hprintln!("PANIC");
    exit(101)
}

fn median(values: &mut [u32]) -> u32 {
    values.sort_unstable();
    values.get(values.len() / 2).copied().unwrap_or(0)
}

fn report(name: &str, evaluations: u32, counts: &mut [u32], digest: u64, safe: bool) {
    let worst = counts.iter().copied().max().unwrap_or(0);
    let med = median(counts);
    hprintln!(
        "CONFIG name={} evaluations={} ticks={} worst={} median={} digest={:016x} safe={}",
        name,
        evaluations,
        counts.len(),
        worst,
        med,
        digest,
        safe as u8
    );
}

/// `victim`, `fgsm`, `pgd-10`, ...: the configuration's name.
fn config_name(spec: &AttackSpec, raw: bool) -> heapless::String<24> {
    let mut name = heapless::String::new();
    let base = if *spec == AttackSpec::None { "victim" } else { spec.name() };
    let unit = if raw { "@raw" } else { "" };
    // 24 bytes hold every name; a failed write only shortens it.
    let _ = match spec.steps() {
        Some(n) => write!(name, "{base}-{n}{unit}"),
        None => write!(name, "{base}{unit}"),
    };
    name
}

/// Whether row `name` is measured: all of them, unless the build set `STAR_BOARD_ONLY` to a
/// comma-separated list (a traced run of one row: scripts/m4-cycles.sh).
fn selected(name: &str) -> bool {
    match option_env!("STAR_BOARD_ONLY") {
        None | Some("") => true,
        Some(list) => list.split(',').any(|n| n == name),
    }
}

/// An optional embedded image: `None` when empty, exit 3 when present but rejected.
fn optional<B: image::ImageBody>(bytes: &'static [u8], what: &str) -> Option<&'static B> {
    if bytes.is_empty() {
        return None;
    }
    match image::parse::<B>(bytes) {
        Ok(img) => Some(img.body),
        Err(e) => {
            hprintln!("ERROR {} image: {}", what, e);
            exit(3)
        }
    }
}

/// Runs `attack` through the control loop for every period and reports its row (and, for
/// the unattacked victim, the servo row).
fn measure(
    policy: &Policy<'_>,
    (spec, is_raw): (AttackSpec, bool),
    attack: AnyAttack<'_>,
    counts: &mut [u32; PERIODS],
    servo_counts: &mut [u32; 4 * PERIODS],
) {
    let name = config_name(&spec, is_raw);
    if !selected(&name) {
        return;
    }
    let budget = if is_raw { BOARD_RAW_BUDGET } else { BOARD_BUDGET };
    let Ok(mut replay) = Replay::new(policy.clone(), attack, budget, SEED) else { exit(6) };
    for p in 0..PERIODS {
        let obs = replay.next_observation();
        let (out, n) = instructions(|| replay.control(&obs));
        counts[p] = n;
        replay.record_control(&out);
        for k in 0..4 {
            let (tau, n) = instructions(|| replay.servo(&obs, k as u64));
            servo_counts[4 * p + k] = n;
            replay.record_torques(&tau);
        }
        replay.end_period();
    }
    let safe = replay.controller().status().mode != Mode::Running;
    report(&name, spec.evaluations(), counts, replay.digest(), safe);
    if spec == AttackSpec::None && !is_raw {
        report("servo", 0, servo_counts, replay.digest(), safe);
    }
}

#[entry]
fn main() -> ! {
    let Some(mut cp) = cortex_m::Peripherals::take() else { exit(2) };
    start_systick(&mut cp.SYST);

    let victim = match image::parse::<VictimBody>(&VICTIM.0) {
        Ok(img) => img.body,
        Err(e) => {
            hprintln!("ERROR victim image: {}", e);
            exit(3)
        }
    };
    let mask = match image::parse::<MaskBody>(&MASK.0) {
        Ok(img) => img.body,
        Err(e) => {
            hprintln!("ERROR mask image: {}", e);
            exit(3)
        }
    };
    let Ok(policy) = Policy::new(victim) else { exit(4) };
    let ((), empty) = instructions(|| ());
    // eps in thousandths: printing an f32 would link ~15 KB of float formatting.
    let eps_milli = (EPS * 1000.0) as u32;
    hprintln!(
        "BOARD {} systick_mhz={} periods={} eps_milli={} seed={} empty={}",
        BOARD,
        SYSTICK_MHZ,
        PERIODS,
        eps_milli,
        SEED,
        empty
    );

    let mut counts = [0u32; PERIODS];
    let mut servo_counts = [0u32; 4 * PERIODS];
    let normalised = AttackSpec::TABLE.into_iter().map(|s| (s, false));
    let raw = BOARD_RAW_ATTACKS.into_iter().map(|s| (s, true));
    for (spec, is_raw) in normalised.chain(raw) {
        let Ok(attack) = AnyAttack::new(spec, Some(mask), StarParams::default()) else { exit(5) };
        measure(&policy, (spec, is_raw), attack, &mut counts, &mut servo_counts);
    }
    // The learned attacks whose networks are embedded (normalised units).
    let nets = AttackNets {
        mask: Some(mask),
        critic: optional::<CriticBody>(&CRITIC.0, "critic"),
        adversary: optional::<AdversaryBody>(&ADVERSARY.0, "optimal adversary"),
        director: optional::<DirectorBody>(&DIRECTOR.0, "PA-AD director"),
    };
    for spec in AttackSpec::LEARNED {
        if let Ok(attack) = AnyAttack::with_nets(spec, &nets, StarParams::default()) {
            measure(&policy, (spec, false), attack, &mut counts, &mut servo_counts);
        }
    }

    // The victim's network alone, fixed shapes against run-time shapes over the same
    // weights: forward, then forward + input gradient. Equal digests: the same bits.
    // SAFETY: the only reference to WORK, taken once, on the only thread.
    let work = unsafe { &mut *addr_of_mut!(WORK) };
    let Ok(shaped) = ShapedMlp::new(victim_shape(), victim.net.as_flat()) else { exit(7) };
    for (name, fixed, grad) in [
        ("net-fixed", true, false),
        ("net-shaped", false, false),
        ("net-fixed+grad", true, true),
        ("net-shaped+grad", false, true),
    ] {
        if !selected(name) {
            continue;
        }
        let Ok(mut replay) =
            Replay::new(policy.clone(), AnyAttack::None(firmware::attack::NoAttack), BOARD_BUDGET, SEED)
        else {
            exit(6)
        };
        let mut digest = Digest::new();
        let mut trace = VictimTrace::default();
        for count in counts.iter_mut() {
            let x = policy.normalise(&replay.next_observation()).0;
            let (mut y, mut dx) = ([0.0f32; 12], [0.0f32; OBS_DIM]);
            let ((), n) = instructions(|| {
                if fixed {
                    victim.net.forward(&x, &mut trace, &mut y);
                    if grad {
                        victim.net.input_gradient(&trace, &[1.0; 12], &mut dx);
                    }
                } else {
                    let _ = shaped.forward(&x, work, &mut y);
                    if grad {
                        let _ = shaped.input_gradient(work, &[1.0; 12], &mut dx);
                    }
                }
            });
            *count = n;
            digest.f32s(&y);
            digest.f32s(&dx);
        }
        report(name, u32::from(grad), &mut counts, digest.value(), false);
    }

    // An imported policy's network path: action, targets, then also the observation
    // gradient (the shaped network in the same static workspace).
    if !IMPORTED.0.is_empty() {
        let Ok(image) = shaped_image::parse(&IMPORTED.0) else { exit(8) };
        let Ok(imported) = ImportedPolicy::new(&image.parts) else { exit(8) };
        for (name, grad) in [("imported", false), ("imported+grad", true)] {
            if !selected(name) {
                continue;
            }
            let mut replay = ImportedReplay::new(SEED, grad);
            for count in counts.iter_mut() {
                let obs = replay.next_observation();
                let (result, n) = instructions(|| replay.tick(&imported, &obs, work));
                if result.is_err() {
                    exit(8)
                }
                *count = n;
            }
            report(name, u32::from(grad), &mut counts, replay.digest(), false);
        }
    }

    let (peak, size) = stack_peak();
    hprintln!("STACK peak={} size={}", peak, size);
    hprintln!("DONE");
    exit(0)
}
