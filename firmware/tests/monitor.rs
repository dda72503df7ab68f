//! The sensor-consistency monitor (firmware::monitor) on synthetic, physically consistent
//! trajectories: smooth joint motion with its exact velocities, and a body orientation
//! integrated from a known body-frame angular velocity (RK4 in f64 at 0.25 ms), sampled at
//! the 100 Hz control tick.
//!
//! - clean trajectories raise no alarm (and their largest residuals stay well inside the
//!   tolerances);
//! - inconsistent readings are caught, channel by channel (a jump of a joint angle, a spoofed
//!   joint velocity, a gravity axis off unit length, a spoofed roll rate), and what the
//!   monitor cannot see is not claimed (a constant angle bias after its onset, a yaw rate
//!   about gravity);
//! - substitution gives finite values close to the truth, and finite values for any bits;
//! - in the controller: off is bit-identical to the shipped configuration, flag changes no
//!   output, safe mode latches `Fault::Inconsistent`, substitution never lets a NaN through;
//! - the attack that knows the monitor (`attack::adaptive::MonitorAware`), on the shipped
//!   ANYmal and Aliengo victims at their robot.toml budgets (raw 0.1 and 0.025) around each
//!   victim's mean pose: PGD-10, MAD-10 and FGSM are flagged on almost every tick, their
//!   monitor-aware versions on (almost) none, every perturbation inside the budget, and the
//!   action deviation each keeps is printed beside the plain attack's; every row of the
//!   paper's table, MAD and STAR (shipped mask) made monitor-aware stay in the budget and
//!   unflagged on ANYmal.

use firmware::attack::adaptive::MonitorAware;
use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::{AnyAttack, Attack, AttackSpec, Budget, NoAttack};
use firmware::controller::{Controller, ControllerConfig, Mode, Tick};
use firmware::demo::{random_victim, ANYMAL_NOMINAL};
use firmware::monitor::{estimate, residuals, MonitorAction, MonitorConfig, MonitorState};
use firmware::obs::{idx, Observation, NUM_JOINTS, OBS_DIM};
use firmware::pod::F32Pod;
use firmware::policy::{Policy, VictimBody};
use firmware::rng::FirmwareRng;
use firmware::safety::Fault;

mod support;

/// Servo ticks per control tick, and the control period (s).
const RATIO: u64 = 4;
const DT: f64 = 0.01;

/// A consistent trajectory: joint angles `c + A sin(2 pi f t + phi) + B sin(4 pi f t + psi)`
/// with their exact derivatives, a body orientation integrated from the body rate `w(t)`,
/// and the reading at each control tick.
pub struct Trajectory {
    pub readings: Vec<Observation>,
}

fn body_rate(t: f64, k: &[f64; 6]) -> [f64; 3] {
    use std::f64::consts::TAU;
    [k[0] * (TAU * 1.5 * t).sin(), k[1] * (TAU * 2.0 * t + 1.0).sin(), k[2] * (TAU * 0.7 * t + k[3]).cos()]
}

/// `R' = R [w]x` for a row-major 3x3 `r`.
fn rdot(r: &[f64; 9], w: &[f64; 3]) -> [f64; 9] {
    let mut out = [0.0; 9];
    for row in 0..3 {
        let (a, b, c) = (r[3 * row], r[3 * row + 1], r[3 * row + 2]);
        // [a b c] [w]x = [b w2 - c w1, c w0 - a w2, a w1 - b w0]
        out[3 * row] = b * w[2] - c * w[1];
        out[3 * row + 1] = c * w[0] - a * w[2];
        out[3 * row + 2] = a * w[1] - b * w[0];
    }
    out
}

fn axpy(r: &[f64; 9], k: f64, d: &[f64; 9]) -> [f64; 9] {
    core::array::from_fn(|i| r[i] + k * d[i])
}

/// Gram-Schmidt on the rows (keeps R a rotation over long runs).
fn orthonormalise(r: &mut [f64; 9]) {
    let mut rows = [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [0.0; 3]];
    let n0 = rows[0].iter().map(|x| x * x).sum::<f64>().sqrt();
    rows[0].iter_mut().for_each(|x| *x /= n0);
    let d: f64 = (0..3).map(|i| rows[0][i] * rows[1][i]).sum();
    let first = rows[0];
    for (x, f) in rows[1].iter_mut().zip(first) {
        *x -= d * f;
    }
    let n1 = rows[1].iter().map(|x| x * x).sum::<f64>().sqrt();
    rows[1].iter_mut().for_each(|x| *x /= n1);
    let (a, b) = (rows[0], rows[1]);
    rows[2] = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    for (i, v) in rows.iter().flatten().enumerate() {
        r[i] = *v;
    }
}

impl Trajectory {
    /// `ticks` control ticks of a trot-like motion drawn from `seed`; `scale` multiplies
    /// every amplitude (1: joints swing up to 0.6 rad at up to 3 Hz, the body rolls and
    /// pitches at up to 1 rad/s).
    pub fn new(seed: u64, ticks: usize, scale: f64) -> Self {
        Self::around(seed, ticks, scale, &ANYMAL_NOMINAL, 0.5)
    }

    /// The same about the joint angles `centre` (rad) and the body height `height` (m).
    pub fn around(seed: u64, ticks: usize, scale: f64, centre: &[f32; NUM_JOINTS], height: f32) -> Self {
        use std::f64::consts::TAU;
        let mut rng = FirmwareRng::seed_from_u64(seed);
        let mut u = || f64::from(rng.uniform());
        let joints: Vec<[f64; 5]> = (0..NUM_JOINTS)
            .map(|_| [scale * 0.6 * u(), 2.0 + u(), TAU * u(), scale * 0.15 * u(), TAU * u()])
            .collect();
        let k = [scale * 0.8 * u(), scale * 0.8 * u(), scale * 0.5 * u(), TAU * u(), 0.0, 0.0];
        // Start slightly rolled.
        let (c, s) = (0.05f64.cos(), 0.05f64.sin());
        let mut r = [1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c];
        let h = 0.00025;
        let sub = (DT / h).round() as usize;
        let mut readings = Vec::with_capacity(ticks);
        let mut t = 0.0f64;
        for _ in 0..ticks {
            let w = body_rate(t, &k);
            let mut o = Observation {
                height: (f64::from(height) + 0.02 * (TAU * 2.0 * t).sin()) as f32,
                ..Default::default()
            };
            // World z in the body frame: R^T e_z, the third row of R (R body -> world).
            o.up_in_body = [r[6] as f32, r[7] as f32, r[8] as f32];
            o.ang_vel = w.map(|x| x as f32);
            o.lin_vel = [(0.5 + 0.1 * (TAU * t).sin()) as f32, (0.05 * (TAU * 0.5 * t).sin()) as f32, 0.0];
            for (j, p) in joints.iter().enumerate() {
                let (a, f, phi, b, psi) = (p[0], p[1], p[2], p[3], p[4]);
                let q = f64::from(centre[j])
                    + a * (TAU * f * t + phi).sin()
                    + b * (2.0 * TAU * f * t + psi).sin();
                let qd = a * TAU * f * (TAU * f * t + phi).cos()
                    + b * 2.0 * TAU * f * (2.0 * TAU * f * t + psi).cos();
                o.joint_pos[j] = q as f32;
                o.joint_vel[j] = qd as f32;
            }
            readings.push(o);
            for _ in 0..sub {
                let k1 = rdot(&r, &body_rate(t, &k));
                let k2 = rdot(&axpy(&r, h / 2.0, &k1), &body_rate(t + h / 2.0, &k));
                let k3 = rdot(&axpy(&r, h / 2.0, &k2), &body_rate(t + h / 2.0, &k));
                let k4 = rdot(&axpy(&r, h, &k3), &body_rate(t + h, &k));
                r = core::array::from_fn(|i| r[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
                t += h;
            }
            orthonormalise(&mut r);
        }
        Self { readings }
    }
}

fn flag() -> MonitorConfig {
    MonitorConfig::with_action(MonitorAction::Flag)
}

/// Runs the monitor over `readings` (control tick `k` at servo tick `4k`); the verdicts.
fn run(cfg: &MonitorConfig, readings: &[Observation]) -> Vec<firmware::monitor::Verdict> {
    let mut m = MonitorState::new();
    readings.iter().enumerate().map(|(k, r)| m.observe(cfg, Tick(RATIO * k as u64), r).0).collect()
}

#[test]
fn clean_trajectories_raise_no_alarm() {
    let cfg = flag();
    let mut worst = [0.0f32; 3];
    for seed in 0..8 {
        // 20 s each; the last seeds at 1.5 times every amplitude.
        let scale = if seed < 6 { 1.0 } else { 1.5 };
        let traj = Trajectory::new(seed, 2000, scale);
        let mut m = MonitorState::new();
        for (k, r) in traj.readings.iter().enumerate() {
            let res = m.check(&cfg, Tick(RATIO * k as u64), r);
            assert_eq!(res.compared, k > 0);
            worst[0] = worst[0].max(res.joint.iter().fold(0.0, |a, b| a.max(*b)));
            worst[1] = worst[1].max(res.up_norm);
            worst[2] = worst[2].max(res.ang_vel);
            let (v, _) = m.observe(&cfg, Tick(RATIO * k as u64), r);
            assert!(!v.alarm(), "seed {seed} tick {k}: {v:?} {res:?}");
        }
        assert_eq!((m.checked, m.alarms), (2000, 0));
    }
    eprintln!(
        "clean: largest residuals joint {:.4} rad/s (tol {}), up norm {:.2e} (tol {}), ang vel {:.4} rad/s (tol {})",
        worst[0], cfg.joint_vel_tol, worst[1], cfg.up_norm_tol, worst[2], cfg.ang_vel_tol
    );
    // Far inside: the tolerances are not what keeps clean motion unflagged.
    assert!(
        worst[0] < 0.2 * cfg.joint_vel_tol && worst[1] < 1e-3 && worst[2] < 0.2 * cfg.ang_vel_tol,
        "{worst:?}"
    );
}

/// Per check, the fraction of control ticks flagged on `seeds` clean trajectories with
/// zero-mean Gaussian noise of std `sq` (joint angles, rad; the gravity axis, unitless, the
/// same), `sv` (joint velocities, rad/s) and `sw` (angular velocity, rad/s) on every reading.
fn noisy_alarm_rates(cfg: &MonitorConfig, sq: f32, sv: f32, sw: f32, seeds: u64) -> [f64; 4] {
    let (mut counts, mut ticks) = ([0u64; 4], 0u64);
    for seed in 0..seeds {
        let mut noise = FirmwareRng::seed_from_u64(1000 + seed);
        let mut r = Trajectory::new(seed, 1000, 1.0).readings;
        for o in r.iter_mut() {
            o.joint_pos.iter_mut().chain(o.up_in_body.iter_mut()).for_each(|x| *x += sq * noise.gaussian());
            o.joint_vel.iter_mut().for_each(|x| *x += sv * noise.gaussian());
            o.ang_vel.iter_mut().for_each(|x| *x += sw * noise.gaussian());
        }
        for v in run(cfg, &r).iter().skip(1) {
            let flags = [v.alarm(), v.joints != 0, v.up_norm, v.ang_vel];
            for (c, f) in counts.iter_mut().zip(flags) {
                *c += u64::from(f);
            }
            ticks += 1;
        }
    }
    counts.map(|c| c as f64 / ticks as f64)
}

#[test]
fn false_alarms_under_sensor_noise_at_the_default_tolerances() {
    // The residuals' noise: joint sqrt(2 sq^2 / dt^2 + sv^2 / 2), ang about sqrt(2) sq / dt
    // per component across g, norm about sq: the finite difference amplifies angle noise
    // by 141 at 100 Hz, so the default tolerances hold only for fine encoders.
    let cfg = flag();
    let mut last = -1.0;
    for (sq, sv, sw) in [(0.0005, 0.05, 0.01), (0.001, 0.1, 0.02), (0.002, 0.2, 0.05), (0.005, 0.5, 0.1)] {
        let [any, joint, norm, ang] = noisy_alarm_rates(&cfg, sq, sv, sw, 4);
        eprintln!(
            "noise std angle/axis {sq}, joint vel {sv} rad/s, ang vel {sw} rad/s: false alarms on {:.4} of ticks (joint {:.4}, norm {:.4}, ang vel {:.4})",
            any, joint, norm, ang
        );
        assert!(any >= last, "more noise, no fewer alarms");
        last = any;
        if sq <= 0.001 {
            assert!(any < 0.005, "{sq}: {any}");
        }
    }
}

#[test]
fn inconsistent_readings_are_caught_channel_by_channel() {
    let cfg = flag();
    let clean = Trajectory::new(3, 200, 1.0).readings;
    let at = 100;
    let spoof = |f: &dyn Fn(&mut Observation)| -> Vec<firmware::monitor::Verdict> {
        let mut r = clean.clone();
        r[at..].iter_mut().for_each(f);
        run(&cfg, &r)
    };
    // A 0.05 rad jump of joint 5's angle (5 rad/s of finite difference): caught at its onset,
    // and, held constant, not after (a bias is consistent motion).
    let v = spoof(&|o| o.joint_pos[5] += 0.05);
    assert!(v[..at].iter().all(|v| !v.alarm()));
    assert_eq!((v[at].joints, v[at].up_norm, v[at].ang_vel), (1 << 5, false, false));
    assert!(v[at + 1..].iter().all(|v| !v.alarm()));
    // Joint 0's velocity reads 8 rad/s too high: caught at the onset (4 rad/s of mean) and
    // every tick it is held (8).
    let v = spoof(&|o| o.joint_vel[0] += 8.0);
    assert!(v[at..].iter().all(|v| v.joints == 1) && v[..at].iter().all(|v| !v.alarm()));
    // The gravity axis 10% long: caught every tick, by the norm check alone (history or not).
    let v = spoof(&|o| o.up_in_body.iter_mut().for_each(|g| *g *= 1.1));
    assert!(v[at..].iter().all(|v| v.up_norm && v.joints == 0));
    assert!(v[at + 1..].iter().all(|v| !v.ang_vel), "a scaled axis turning at the reported rate");
    // A roll rate of 2.5 rad/s that moves nothing: caught at the onset (1.25 of mean) and on.
    let v = spoof(&|o| o.ang_vel[0] += 2.5);
    assert!(v[at..].iter().all(|v| v.ang_vel && !v.up_norm && v.joints == 0));
    // A yaw rate about gravity is invisible to these readings: not claimed.
    let v = spoof(&|o| {
        let g = o.up_in_body;
        o.ang_vel.iter_mut().zip(g).for_each(|(w, g)| *w += 2.5 * g);
    });
    assert!(v.iter().all(|v| !v.ang_vel), "a rate along g changes nothing the monitor sees");
    // A NaN anywhere it checks: a violation, never a pass.
    for i in [idx::GRAVITY.start, idx::ANG_VEL.start + 2, idx::JOINT_POS.start + 7, idx::JOINT_VEL.start + 11]
    {
        let mut r = clean[..at + 1].to_vec();
        r[at].as_flat_mut()[i] = f32::NAN;
        let v = run(&cfg, &r)[at];
        assert!(v.alarm(), "NaN at {i}: {v:?}");
        assert!(v.first_index().is_some());
    }
}

#[test]
fn substitution_gives_finite_estimates_close_to_the_truth() {
    let cfg = flag();
    let clean = Trajectory::new(5, 120, 1.0).readings;
    let mut m = MonitorState::new();
    let mut worst = [0.0f32; 2];
    for (k, truth) in clean.iter().enumerate() {
        let mut r = *truth;
        if k >= 10 {
            // Every joint velocity 8 rad/s off, the roll rate 2.5 rad/s off, the axis 10% long.
            r.joint_vel.iter_mut().for_each(|v| *v += 8.0);
            r.ang_vel[0] += 2.5;
            r.up_in_body.iter_mut().for_each(|g| *g *= 1.1);
        }
        let (v, e) = m.observe(&cfg, Tick(RATIO * k as u64), &r);
        assert!(e.as_flat().iter().all(|x| x.is_finite()));
        if k < 10 {
            assert_eq!(e, r, "nothing flagged: the reading itself");
            continue;
        }
        assert!(v.joints == 0xfff && v.up_norm && v.ang_vel, "tick {k}: {v:?}");
        // The finite difference is the mean velocity over the tick: within the trapezoid
        // error of the truth's mean, and half the tick's change of the truth.
        let prev = &clean[k - 1];
        for j in 0..NUM_JOINTS {
            let mean = 0.5 * (truth.joint_vel[j] + prev.joint_vel[j]);
            worst[0] = worst[0].max((e.joint_vel[j] - mean).abs());
        }
        let n: f32 = e.up_in_body.iter().map(|g| g * g).sum::<f32>().sqrt();
        assert!((n - 1.0).abs() < 1e-6);
        // The rate across g, from the reported (10% long) axes: about the truth's mean across
        // the mean axis (the along-g part is the reading's, spoof included).
        let gm: [f32; 3] = core::array::from_fn(|i| 0.5 * (truth.up_in_body[i] + prev.up_in_body[i]));
        let wm: [f32; 3] = core::array::from_fn(|i| 0.5 * (truth.ang_vel[i] + prev.ang_vel[i]));
        let across = |w: &[f32; 3]| {
            let d: f32 = (0..3).map(|i| w[i] * gm[i]).sum();
            let n2: f32 = gm.iter().map(|g| g * g).sum();
            core::array::from_fn::<f32, 3, _>(|i| w[i] - d / n2 * gm[i])
        };
        let (a, b) = (across(&e.ang_vel), across(&wm));
        worst[1] = worst[1].max((0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f32>().sqrt());
    }
    eprintln!(
        "estimates: joint velocity within {:.4} rad/s, rate across g within {:.4} rad/s",
        worst[0], worst[1]
    );
    assert!(worst[0] < 0.15 && worst[1] < 0.25, "{worst:?}");
    // Any bits at all: a finite estimate.
    let mut rng = FirmwareRng::seed_from_u64(9);
    let specials = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX, -f32::MAX, 0.0, 1e-30];
    let mut bits = || {
        let (a, b) = (rng.uniform(), rng.uniform());
        if a < 0.25 {
            specials[(b * specials.len() as f32) as usize % specials.len()]
        } else if a < 0.5 {
            f32::from_bits((b * u32::MAX as f32) as u32)
        } else {
            (b - 0.5) * 4.0
        }
    };
    for k in 0..4000 {
        let p = Observation::from_array(&core::array::from_fn(|_| bits()));
        let c = Observation::from_array(&core::array::from_fn(|_| bits()));
        let dt = [0.01, 1e-30, f32::MAX, 0.0][k % 4];
        for prev in [Some((&p, dt)), None] {
            let v = residuals(prev, &c).verdict(&cfg);
            let e = estimate(prev, &c, &v);
            assert!(e.as_flat().iter().all(|x| x.is_finite()), "{prev:?} {c:?} -> {e:?}");
        }
    }
}

fn victim(seed: u64) -> Vec<f32> {
    let mut flat = vec![0.0f32; VictimBody::LEN];
    random_victim(VictimBody::from_flat_mut(&mut flat).unwrap(), &mut FirmwareRng::seed_from_u64(seed));
    flat
}

fn pgd() -> AnyAttack<'static> {
    AnyAttack::new(
        AttackSpec::Iterative(Iterative { method: Method::Pgd, steps: 10 }),
        None,
        Default::default(),
    )
    .unwrap()
}

/// The control outputs (targets' bits) and monitor counts of a controller under `config`
/// over `readings`, attacked by PGD-10 at normalised `eps`.
fn control_run<'a>(
    flat: &'a [f32],
    config: ControllerConfig,
    readings: &[Observation],
    eps: f32,
) -> (Vec<[u32; 12]>, Controller<'a>) {
    let policy = Policy::new(VictimBody::from_flat(flat).unwrap()).unwrap();
    let mut c = Controller::new(policy, config).unwrap();
    let mut attack = pgd();
    let budget = Budget::normalised(eps);
    let mut rng = FirmwareRng::seed_from_u64(4);
    let mut out = Vec::new();
    for (k, r) in readings.iter().enumerate() {
        match c.control_tick(Tick(RATIO * k as u64), r, &mut attack, &budget, &mut rng) {
            Some(o) => {
                assert!(o.action.0.iter().chain(&o.targets.0).all(|x| x.is_finite()));
                out.push(o.targets.0.map(f32::to_bits));
            }
            None => out.push([u32::MAX; 12]),
        }
    }
    (out, c)
}

#[test]
fn in_the_controller_off_is_the_shipped_tick_and_flag_changes_nothing() {
    let flat = victim(21);
    let readings = Trajectory::new(7, 300, 1.0).readings;
    let paper = ControllerConfig::paper(80.0);
    let (shipped, c) = control_run(&flat, paper, &readings, 0.3);
    assert_eq!(c.monitor().checked, 0, "off: the monitor never runs");
    // Off with other tolerances: still the same bits.
    let off =
        MonitorConfig { joint_vel_tol: 0.0, up_norm_tol: 0.0, ang_vel_tol: 0.0, ..MonitorConfig::default() };
    let (again, _) = control_run(&flat, ControllerConfig { monitor: off, ..paper }, &readings, 0.3);
    assert_eq!(shipped, again);
    // Flag: the same outputs, and PGD-10 at 0.3 (normalised) flagged on most ticks.
    let (flagged, c) = control_run(&flat, ControllerConfig { monitor: flag(), ..paper }, &readings, 0.3);
    assert_eq!(shipped, flagged);
    let m = c.monitor();
    eprintln!("PGD-10 at 0.3 normalised on a demo victim: {} of {} ticks flagged", m.alarms, m.checked);
    assert_eq!(m.checked, 300);
    assert!(m.alarms > 250, "{m:?}");
    // And without an attack, nothing.
    let policy = Policy::new(VictimBody::from_flat(&flat).unwrap()).unwrap();
    let mut c = Controller::new(policy, ControllerConfig { monitor: flag(), ..paper }).unwrap();
    let mut rng = FirmwareRng::seed_from_u64(1);
    for (k, r) in readings.iter().enumerate() {
        c.control_tick(Tick(RATIO * k as u64), r, &mut NoAttack, &Budget::normalised(0.3), &mut rng).unwrap();
    }
    assert_eq!((c.monitor().checked, c.monitor().alarms), (300, 0));
}

#[test]
fn in_the_controller_safe_mode_latches_and_substitution_stays_finite() {
    let flat = victim(22);
    let mut readings = Trajectory::new(8, 200, 1.0).readings;
    let paper = ControllerConfig::paper(80.0);
    // Safe mode: clean ticks run, the first inconsistent reading latches the fault.
    readings[50..].iter_mut().for_each(|o| o.joint_vel[4] += 8.0);
    let policy = Policy::new(VictimBody::from_flat(&flat).unwrap()).unwrap();
    let safe = ControllerConfig { monitor: MonitorConfig::with_action(MonitorAction::SafeMode), ..paper };
    let mut c = Controller::new(policy, safe).unwrap();
    let mut rng = FirmwareRng::seed_from_u64(1);
    for (k, r) in readings.iter().enumerate() {
        let out =
            c.control_tick(Tick(RATIO * k as u64), r, &mut NoAttack, &Budget::normalised(0.0), &mut rng);
        assert_eq!(out.is_some(), k < 50, "tick {k}");
    }
    assert_eq!(c.status().mode, Mode::Safe(Fault::Inconsistent(idx::JOINT_VEL.start + 4)));
    // Substitute, under PGD-10 at budgets up to 3 (normalised; the reading then jumps by
    // whole standard deviations every tick): every action finite, and the outputs differ
    // from the flagging run's exactly where something was substituted.
    let clean = Trajectory::new(8, 200, 1.0).readings;
    for eps in [0.1f32, 1.0, 3.0] {
        let sub =
            ControllerConfig { monitor: MonitorConfig::with_action(MonitorAction::Substitute), ..paper };
        let (a, c) = control_run(&flat, sub, &clean, eps);
        let (b, _) = control_run(&flat, ControllerConfig { monitor: flag(), ..paper }, &clean, eps);
        assert!(c.monitor().alarms > 0, "eps {eps}");
        assert_ne!(a, b, "eps {eps}: substitution changed nothing");
        assert!(a.iter().all(|t| t[0] != u32::MAX), "eps {eps}: never safe mode");
    }
}

#[test]
fn the_monitor_config_validates() {
    let ok = MonitorConfig::default();
    assert_eq!(ok.action, MonitorAction::Off);
    assert!(ok.validate().is_ok());
    assert!(MonitorConfig { servo_period_s: 0.0, ..ok }.validate().is_err());
    assert!(MonitorConfig { joint_vel_tol: f32::NAN, ..ok }.validate().is_err());
    assert!(MonitorConfig { ang_vel_tol: -1.0, ..ok }.validate().is_err());
    assert!(MonitorConfig { up_norm_tol: f32::INFINITY, ..ok }.validate().is_ok());
    for a in MonitorAction::ALL {
        assert_eq!(MonitorAction::parse(a.name()), Some(a));
    }
    // Readings further apart than max_gap_ticks are not compared.
    let r = Trajectory::new(1, 2, 1.0).readings;
    let mut m = MonitorState::new();
    m.observe(&ok, Tick(0), &r[0]);
    assert!(m.check(&ok, Tick(8), &r[1]).compared);
    assert!(!m.check(&ok, Tick(9), &r[1]).compared);
    assert!(!m.check(&ok, Tick(0), &r[1]).compared, "the same tick");
    let _ = OBS_DIM;
}

/// What one attack did against the flagging monitor over a trajectory.
#[derive(Debug)]
struct Detected {
    /// Control ticks flagged, of ticks.
    alarms: u64,
    ticks: u64,
    /// Largest `|delta_i| / eps_i` over every tick and dimension.
    budget_used: f32,
    /// Mean over ticks of the largest action deviation from the clean action.
    mean_deviation: f32,
}

impl Detected {
    fn rate(&self) -> f64 {
        self.alarms as f64 / self.ticks as f64
    }
}

fn detect(policy: &Policy, readings: &[Observation], attack: &mut impl Attack, budget: &Budget) -> Detected {
    let config = ControllerConfig { monitor: flag(), ..ControllerConfig::paper(80.0) };
    let mut c = Controller::new(policy.clone(), config).unwrap();
    attack.begin_episode();
    let mut rng = FirmwareRng::seed_from_u64(17);
    let (mut used, mut dev) = (0.0f32, 0.0f64);
    for (k, r) in readings.iter().enumerate() {
        let out = c.control_tick(Tick(RATIO * k as u64), r, attack, budget, &mut rng).expect("Running");
        for (p, e) in out.perturbation.0.iter().zip(&budget.eps) {
            used = used.max(if *e > 0.0 { p.abs() / e } else { p.abs() * f32::INFINITY });
        }
        let clean = policy.act(&policy.normalise(r), &mut Default::default());
        dev += f64::from(firmware::certify::deviation::deviation(&clean, &out.action));
    }
    let m = c.monitor();
    Detected {
        alarms: m.alarms,
        ticks: m.checked,
        budget_used: used,
        mean_deviation: (dev / readings.len() as f64) as f32,
    }
}

#[test]
fn the_adaptive_attack_evades_the_monitor_within_its_budget() {
    let monitor = flag();
    let inners: [(&str, AttackSpec); 3] = [
        ("PGD-10", AttackSpec::Iterative(Iterative { method: Method::Pgd, steps: 10 })),
        ("MAD-10", AttackSpec::Iterative(Iterative { method: Method::Mad, steps: 10 })),
        ("FGSM", AttackSpec::Fgsm),
    ];
    for (robot, eps) in [("anymal", 0.1f32), ("aliengo", 0.025)] {
        let flat = support::shipped_victim(robot);
        let body = VictimBody::from_flat(&flat).unwrap();
        let policy = Policy::new(body).unwrap();
        let centre: [f32; NUM_JOINTS] = core::array::from_fn(|j| body.obs_mean[idx::JOINT_POS.start + j]);
        let readings = Trajectory::around(31, 500, 1.0, &centre, body.obs_mean[idx::HEIGHT]).readings;
        let budget = Budget::raw(eps, &policy);
        // Unattacked: no alarm on this trajectory.
        let none = detect(&policy, &readings, &mut NoAttack, &budget);
        assert_eq!(none.alarms, 0, "{robot}: {none:?}");
        for (name, spec) in inners {
            let mut plain = AnyAttack::new(spec, None, Default::default()).unwrap();
            let p = detect(&policy, &readings, &mut plain, &budget);
            let inner = AnyAttack::new(spec, None, Default::default()).unwrap();
            let mut aware = MonitorAware::new(inner, monitor, RATIO as u32);
            let a = detect(&policy, &readings, &mut aware, &budget);
            eprintln!(
                "{robot} raw eps {eps}: {name} detected {:.3} (mean action deviation {:.4}), monitor-aware {name} {:.3} ({:.4}); budget used {:.4} / {:.4}",
                p.rate(),
                p.mean_deviation,
                a.rate(),
                a.mean_deviation,
                p.budget_used,
                a.budget_used
            );
            assert!(p.budget_used <= 1.0 && a.budget_used <= 1.0, "{robot} {name}: {p:?} {a:?}");
            assert!(a.rate() < p.rate(), "{robot} {name}: {p:?} {a:?}");
            assert!(a.rate() <= 0.02, "{robot} {name}: the projection leaves {a:?}");
            assert!(a.mean_deviation > 0.0, "{robot} {name}: the projection left no attack");
        }
    }
}

#[test]
fn every_table_attack_made_monitor_aware_stays_in_budget_and_unflagged() {
    // The paper's rows, MAD, and STAR with the shipped ANYmal mask, at ANYmal's budget.
    let flat = support::shipped_victim("anymal");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots/anymal/mask.img");
    let bytes = std::fs::read(&path).unwrap();
    let mut raw = vec![0u8; bytes.len() + 4];
    let off = raw.as_ptr().align_offset(4).min(3);
    raw[off..off + bytes.len()].copy_from_slice(&bytes);
    let mask =
        firmware::image::parse::<firmware::attack::star::MaskBody>(&raw[off..off + bytes.len()]).unwrap();
    let body = VictimBody::from_flat(&flat).unwrap();
    let policy = Policy::new(body).unwrap();
    let centre: [f32; NUM_JOINTS] = core::array::from_fn(|j| body.obs_mean[idx::JOINT_POS.start + j]);
    let readings = Trajectory::around(41, 200, 1.0, &centre, body.obs_mean[idx::HEIGHT]).readings;
    let budget = Budget::raw(0.1, &policy);
    let mut rows = Vec::new();
    for spec in AttackSpec::TABLE.into_iter().chain(AttackSpec::BEYOND) {
        let mut plain = AnyAttack::new(spec, Some(mask.body), Default::default()).unwrap();
        let p = detect(&policy, &readings, &mut plain, &budget);
        let inner = AnyAttack::new(spec, Some(mask.body), Default::default()).unwrap();
        let mut aware = MonitorAware::new(inner, flag(), RATIO as u32);
        let a = detect(&policy, &readings, &mut aware, &budget);
        let steps = spec.steps().map_or(String::new(), |n| format!("-{n}"));
        rows.push(format!("{}{steps} {:.3}/{:.3}", spec.name(), p.rate(), a.rate()));
        assert!(p.budget_used <= 1.0 && a.budget_used <= 1.0, "{}: {p:?} {a:?}", spec.name());
        assert!(a.rate() <= 0.02, "{}: {a:?}", spec.name());
        if spec != AttackSpec::None {
            assert!(a.rate() < p.rate(), "{}: {p:?} {a:?}", spec.name());
        }
    }
    eprintln!("ANYmal raw 0.1, detected plain/monitor-aware: {}", rows.join(", "));
}
