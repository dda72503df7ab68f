//! A sensor-consistency monitor for the control tick: cheap checks (no allocation, no
//! panic, a few hundred floating-point operations) that a reading agrees with itself and
//! with the previous control tick's, catching readings no physical motion could produce.
//!
//! # Checks
//!
//! All in raw sensor units (the layout of [`crate::obs`]). Between two readings `dt`
//! seconds apart, `p` the previous one and `c` the current:
//!
//! 1. **Joint velocity against the finite difference of the joint angle**, joint by joint:
//!    `r_j = |(q_c - q_p) / dt - (qd_c + qd_p) / 2|` (rad/s) against
//!    [`MonitorConfig::joint_vel_tol`]. The trapezoid rule: exact for motion of constant
//!    acceleration, off by at most `dt^2 / 12 max|q'''|` for smooth motion.
//! 2. **The norm of the gravity axis** (the world z-axis in the body frame, a unit vector):
//!    `| |g_c| - 1 |` against [`MonitorConfig::up_norm_tol`]; needs no history.
//! 3. **Angular velocity against the change of orientation.** The world z-axis in the body
//!    frame moves as `dg/dt = g x w` (`w` the body-frame angular velocity), so
//!    `r = |P ((g_c - g_p) / dt) - g_m x w_m|` (rad/s; `g_m`, `w_m` the two readings' means,
//!    `P` the projection across `g_m`: along `g` the change is the norm's, which check 2
//!    judges, and would only add noise) against [`MonitorConfig::ang_vel_tol`]. Only the
//!    components of `w` across `g` are seen: a yaw rate about gravity moves nothing this
//!    reading contains.
//!
//! **Not checked.** Base height against leg kinematics in stance: it needs each robot's leg
//! geometry and a contact estimate, neither of which the firmware has. Body linear velocity
//! and height: the 34 values hold nothing they could be compared with (no accelerometer,
//! no foot positions).
//!
//! A check with no previous reading to compare (the first control tick, after a
//! [`MonitorState::forget`], or readings more than [`MonitorConfig::max_gap_ticks`] apart)
//! is skipped, except the norm check. A NaN residual (a NaN or infinite reading) is a
//! violation. A tolerance of `f32::INFINITY` switches its check off.
//!
//! # Actions
//!
//! [`MonitorAction`], when a reading violates a check:
//!
//! - `Off`: no check runs (the default; the controller's tick is then bit for bit what it
//!   was before the monitor existed).
//! - `Flag`: counted and reported ([`MonitorState`], [`Verdict`]); the policy sees the
//!   reading unchanged.
//! - `Substitute`: the flagged channels are replaced by the monitor's estimate of them
//!   ([`estimate`]) before the policy sees them: a flagged joint's velocity by the finite
//!   difference of its angle (the angle is trusted: encoders are absolute, velocities are
//!   derived), a flagged gravity axis by its direction (normalised), a flagged angular
//!   velocity by the rate the change of orientation implies across `g` (its component along
//!   `g` kept). Every value of an estimate is finite: anything non-finite becomes the
//!   previous reading's value, or 0 (the gravity axis: upright).
//! - `SafeMode`: the controller latches safe mode with
//!   [`Fault::Inconsistent`](crate::safety::Fault::Inconsistent), naming the first flagged
//!   channel's observation index.
//!
//! The monitor keeps the readings as they were reported (not its estimates), so whether a
//! tick is flagged depends only on the stream of readings.
//!
//! ```
//! use firmware::controller::Tick;
//! use firmware::monitor::{MonitorAction, MonitorConfig, MonitorState};
//! use firmware::obs::Observation;
//!
//! let cfg = MonitorConfig { action: MonitorAction::Flag, ..MonitorConfig::default() };
//! let mut m = MonitorState::new();
//! let mut obs = Observation { up_in_body: [0.0, 0.0, 1.0], ..Observation::default() };
//! assert!(!m.observe(&cfg, Tick(0), &obs).0.alarm());
//! // The angle of joint 2 moves 0.1 rad in 10 ms while its velocity reads 0: flagged, and the
//! // estimate of its velocity is the finite difference, 10 rad/s.
//! obs.joint_pos[2] = 0.1;
//! let (verdict, estimate) = m.observe(&cfg, Tick(4), &obs);
//! assert_eq!(verdict.joints, 1 << 2);
//! assert!((estimate.joint_vel[2] - 10.0).abs() < 1e-3);
//! ```

use core::cmp::Ordering;

use crate::controller::Tick;
use crate::obs::{idx, Observation, NUM_JOINTS};
use crate::pod::F32Pod;

/// What the controller does when a reading violates a check (module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MonitorAction {
    /// No check runs.
    #[default]
    Off,
    /// Count and report; the policy sees the reading unchanged.
    Flag,
    /// Replace the flagged channels by their estimates ([`estimate`]).
    Substitute,
    /// Latch safe mode ([`crate::safety::Fault::Inconsistent`]).
    SafeMode,
}

impl MonitorAction {
    /// Every action, in order.
    pub const ALL: [Self; 4] = [Self::Off, Self::Flag, Self::Substitute, Self::SafeMode];

    /// The name a configuration file uses: `off`, `flag`, `substitute`, `safe-mode`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Flag => "flag",
            Self::Substitute => "substitute",
            Self::SafeMode => "safe-mode",
        }
    }

    /// The action a name names ([`MonitorAction::name`]).
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == name)
    }
}

/// The monitor's settings (what robot.toml will state). Units in each field's doc.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonitorConfig {
    /// What a violation does; `Off` runs no check.
    pub action: MonitorAction,
    /// Seconds per servo tick (the controller's time unit, [`Tick`]): 0.0025 at 400 Hz.
    pub servo_period_s: f32,
    /// Readings more than this many servo ticks apart are not compared (the history starts
    /// again); 8 is two control periods at 100 Hz.
    pub max_gap_ticks: u32,
    /// Largest `|(q_c - q_p) / dt - (qd_c + qd_p) / 2|` per joint (rad/s).
    pub joint_vel_tol: f32,
    /// Largest `| |g| - 1 |` of the gravity axis (unitless).
    pub up_norm_tol: f32,
    /// Largest `|P ((g_c - g_p) / dt) - g_m x w_m|`, across `g_m` (rad/s).
    pub ang_vel_tol: f32,
}

impl Default for MonitorConfig {
    /// Off, with tolerances for a 100 Hz control tick: far above the error of smooth motion
    /// (a 0.8 rad, 4 Hz joint swing: 0.11 rad/s; a 2 rad/s body rate changing at
    /// 50 rad/s^2: about 0.005 rad/s), far below what an independent reading error of
    /// 0.1 rad in an angle or 0.1 in the gravity axis shows (10 rad/s). What they must
    /// absorb is impacts and sensor noise: not yet fitted to the simulator's clean runs and
    /// noise model (tests/monitor.rs measures false alarms under Gaussian noise).
    fn default() -> Self {
        Self {
            action: MonitorAction::Off,
            servo_period_s: 0.0025,
            max_gap_ticks: 8,
            joint_vel_tol: 3.0,
            up_norm_tol: 0.05,
            ang_vel_tol: 1.0,
        }
    }
}

/// Why a [`MonitorConfig`] is unusable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MonitorConfigError {
    /// The servo period is not a finite number `> 0`.
    ServoPeriod,
    /// A tolerance is NaN or negative (infinity switches a check off).
    Tolerance,
}

impl MonitorConfig {
    /// The default tolerances with `action`.
    pub fn with_action(action: MonitorAction) -> Self {
        Self { action, ..Self::default() }
    }

    /// Checks the settings. An invalid servo period compares nothing (the norm check still
    /// runs); a NaN tolerance flags every reading.
    pub fn validate(&self) -> Result<(), MonitorConfigError> {
        if !(self.servo_period_s.is_finite() && self.servo_period_s > 0.0) {
            return Err(MonitorConfigError::ServoPeriod);
        }
        if ![self.joint_vel_tol, self.up_norm_tol, self.ang_vel_tol].iter().all(|t| *t >= 0.0) {
            return Err(MonitorConfigError::Tolerance);
        }
        Ok(())
    }
}

/// The checks' residuals for one reading (units of the matching tolerances).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Residuals {
    /// Whether a previous reading was compared (else `joint` and `ang_vel` are 0).
    pub compared: bool,
    /// Per joint, `|(q_c - q_p) / dt - (qd_c + qd_p) / 2|` (rad/s).
    pub joint: [f32; NUM_JOINTS],
    /// `| |g_c| - 1 |` (unitless).
    pub up_norm: f32,
    /// `|P ((g_c - g_p) / dt) - g_m x w_m|`, across `g_m` (rad/s).
    pub ang_vel: f32,
}

/// Which checks a reading violated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Verdict {
    /// Whether a previous reading was compared.
    pub compared: bool,
    /// Bit `j`: joint `j`'s velocity disagrees with its angle's finite difference.
    pub joints: u16,
    /// The gravity axis is not of unit length.
    pub up_norm: bool,
    /// The angular velocity disagrees with the change of the gravity axis.
    pub ang_vel: bool,
}

impl Verdict {
    /// Any check violated.
    pub fn alarm(&self) -> bool {
        self.joints != 0 || self.up_norm || self.ang_vel
    }

    /// The observation index of the first flagged channel, in observation order: the
    /// gravity axis (1), the angular velocity (19), a joint velocity (22 + j).
    pub fn first_index(&self) -> Option<usize> {
        if self.up_norm {
            Some(idx::GRAVITY.start)
        } else if self.ang_vel {
            Some(idx::ANG_VEL.start)
        } else if self.joints != 0 {
            Some(idx::JOINT_VEL.start + self.joints.trailing_zeros() as usize)
        } else {
            None
        }
    }
}

impl Residuals {
    /// The violations under `cfg`'s tolerances (a NaN residual violates).
    pub fn verdict(&self, cfg: &MonitorConfig) -> Verdict {
        // Not `r <= tol`: a NaN residual or tolerance violates.
        let over = |r: f32, tol: f32| !matches!(r.partial_cmp(&tol), Some(Ordering::Less | Ordering::Equal));
        let mut joints = 0u16;
        for (j, r) in self.joint.iter().enumerate() {
            if over(*r, cfg.joint_vel_tol) {
                joints |= 1 << j;
            }
        }
        Verdict {
            compared: self.compared,
            joints,
            up_norm: over(self.up_norm, cfg.up_norm_tol),
            ang_vel: over(self.ang_vel, cfg.ang_vel_tol),
        }
    }
}

fn cross(a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn mean3(a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])]
}

/// The residuals of `cur` against `prev`, read `dt` seconds earlier (`None`: only the norm
/// check).
pub fn residuals(prev: Option<(&Observation, f32)>, cur: &Observation) -> Residuals {
    let n2 = dot(&cur.up_in_body, &cur.up_in_body);
    let mut r = Residuals { up_norm: libm::fabsf(libm::sqrtf(n2) - 1.0), ..Residuals::default() };
    let Some((p, dt)) = prev else { return r };
    let inv = 1.0 / dt;
    for (((rj, (qc, qp)), vc), vp) in
        r.joint.iter_mut().zip(cur.joint_pos.iter().zip(&p.joint_pos)).zip(&cur.joint_vel).zip(&p.joint_vel)
    {
        *rj = libm::fabsf((qc - qp) * inv - 0.5 * (vc + vp));
    }
    let (gc, gp) = (&cur.up_in_body, &p.up_in_body);
    let gm = mean3(gc, gp);
    let rate = cross(&gm, &mean3(&cur.ang_vel, &p.ang_vel));
    let mut e: [f32; 3] = core::array::from_fn(|i| (gc[i] - gp[i]) * inv - rate[i]);
    // Across g only: along g the change is the norm's (its own check), and only noise.
    let n2 = dot(&gm, &gm);
    if n2 > 0.01 {
        let k = dot(&e, &gm) / n2;
        e = core::array::from_fn(|i| e[i] - k * gm[i]);
    }
    r.ang_vel = libm::sqrtf(dot(&e, &e));
    r.compared = true;
    r
}

/// `cur` with each channel `verdict` flags replaced by the monitor's estimate of it, and
/// every non-finite value by the previous reading's (or 0; the gravity axis: upright) (module
/// doc, `Substitute`); `prev` as for [`residuals`]. Every value of the result is finite.
pub fn estimate(prev: Option<(&Observation, f32)>, cur: &Observation, verdict: &Verdict) -> Observation {
    let mut out = *cur;
    if let Some((p, dt)) = prev {
        let inv = 1.0 / dt;
        for j in 0..NUM_JOINTS {
            if verdict.joints & (1 << j) != 0 {
                out.joint_vel[j] = (cur.joint_pos[j] - p.joint_pos[j]) * inv;
            }
        }
        if verdict.ang_vel {
            let gm = mean3(&cur.up_in_body, &p.up_in_body);
            let n2 = dot(&gm, &gm);
            if n2 > 0.01 {
                let gdot: [f32; 3] = core::array::from_fn(|i| (cur.up_in_body[i] - p.up_in_body[i]) * inv);
                let across = cross(&gm, &gdot);
                let along = dot(&cur.ang_vel, &gm) / n2;
                // w = (w . g) g / |g|^2 (kept) - (g x dg/dt) / |g|^2 (from dg/dt = g x w).
                for i in 0..3 {
                    out.ang_vel[i] = gm[i] * along - across[i] / n2;
                }
            } else {
                out.ang_vel = p.ang_vel;
            }
        }
    }
    if verdict.up_norm {
        let g = &cur.up_in_body;
        let n = libm::sqrtf(dot(g, g));
        out.up_in_body = if n.is_finite() && n > 0.1 {
            [g[0] / n, g[1] / n, g[2] / n]
        } else {
            prev.map_or([0.0, 0.0, 1.0], |(p, _)| p.up_in_body)
        };
    }
    // Nothing non-finite passes: the previous reading's value, else 0 (upright for the axis).
    let fallback = prev.map(|(p, _)| *p);
    let upright = Observation { up_in_body: [0.0, 0.0, 1.0], ..Observation::default() };
    let back = fallback.as_ref().unwrap_or(&upright).as_flat();
    let home = upright.as_flat();
    for ((v, b), h) in out.as_flat_mut().iter_mut().zip(back).zip(home) {
        if !v.is_finite() {
            *v = if b.is_finite() { *b } else { *h };
        }
    }
    out
}

/// What the monitor carries from one control tick to the next: the last reading, and
/// counts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MonitorState {
    /// The last reading as reported, and when.
    prev: Option<(Tick, Observation)>,
    /// The last reading's verdict.
    pub last: Verdict,
    /// Readings checked (control ticks the monitor ran in).
    pub checked: u64,
    /// Readings with at least one violation.
    pub alarms: u64,
}

impl MonitorState {
    /// No history, no counts.
    pub const fn new() -> Self {
        Self {
            prev: None,
            last: Verdict { compared: false, joints: 0, up_norm: false, ang_vel: false },
            checked: 0,
            alarms: 0,
        }
    }

    /// The previous reading and its age (s) if a reading at `now` is compared with it.
    pub fn previous(&self, cfg: &MonitorConfig, now: Tick) -> Option<(&Observation, f32)> {
        let (at, obs) = self.prev.as_ref()?;
        let gap = now.0.checked_sub(at.0)?;
        if gap == 0 || gap > u64::from(cfg.max_gap_ticks) {
            return None;
        }
        let dt = gap as f32 * cfg.servo_period_s;
        (dt.is_finite() && dt > 0.0).then_some((obs, dt))
    }

    /// The residuals of `reading` at `now` (changes nothing).
    pub fn check(&self, cfg: &MonitorConfig, now: Tick, reading: &Observation) -> Residuals {
        residuals(self.previous(cfg, now), reading)
    }

    /// Checks `reading` at `now`, counts it, and keeps it as the next tick's previous
    /// reading. Returns the verdict and the reading with the flagged channels replaced by
    /// their estimates ([`estimate`]; `reading` itself when nothing is flagged and every
    /// value is finite).
    pub fn observe(
        &mut self,
        cfg: &MonitorConfig,
        now: Tick,
        reading: &Observation,
    ) -> (Verdict, Observation) {
        let prev = self.previous(cfg, now);
        let verdict = residuals(prev, reading).verdict(cfg);
        let finite = reading.as_flat().iter().all(|v| v.is_finite());
        let out = if verdict.alarm() || !finite { estimate(prev, reading, &verdict) } else { *reading };
        self.prev = Some((now, *reading));
        self.last = verdict;
        self.checked += 1;
        self.alarms += u64::from(verdict.alarm());
        (verdict, out)
    }

    /// Forgets the previous reading (a new episode); keeps the counts.
    pub fn forget(&mut self) {
        self.prev = None;
    }
}
