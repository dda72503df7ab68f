//! An attack that knows the sensor-consistency monitor ([`crate::monitor`]) and keeps its
//! readings inside what the monitor accepts: [`MonitorAware`] wraps any attack and projects
//! each of its perturbations onto the readings that pass every check, given the reading
//! the monitor saw on the previous control tick (which the attacker knows: it is the clean
//! reading it saw plus the perturbation it chose).
//!
//! # The projection
//!
//! In raw units (`d_i = delta_i * obs_std_i`, the box `|d_i| <= eps_i * obs_std_i`), with
//! the monitor's tolerances scaled by a margin (0.8 by default, room for the rounding of
//! the controller's own reading and for the inner attack's next step):
//!
//! - **Gravity axis and angular velocity.** The reported axis `g = g_c + d_g` is moved to the
//!   nearest point of the ball the angular-velocity check accepts, centre
//!   `g_p + dt g_m x w_m` (the previous reported axis advanced by the reported rate), radius
//!   `dt * margin * ang_vel_tol`; then its length is clamped to `1 +- margin * up_norm_tol`;
//!   each step clipped back into the box. So the axis may drift, but only as fast as the
//!   reported angular velocity turns it, plus the tolerance.
//! - **Joints.** The joint residual `r = (q_c + d_q - q_p) / dt - (qd_c + d_qd + qd_p) / 2` is
//!   brought into `+- margin * joint_vel_tol`, first with the velocity (within its box), then
//!   with the angle (within its box): the angle perturbation may change by about
//!   `dt * joint_vel_tol` per tick.
//! - Everything the monitor does not check (height, linear velocity) is the inner attack's.
//!
//! The first tick of an episode has no previous reading: only the norm is projected. The
//! result is projected into the budget last, so it never leaves it. What the monitor then
//! still flags is what the projection could not reach inside the box (a box edge the
//! tolerance ball does not meet).

use super::{Attack, AttackContext};
use crate::monitor::MonitorConfig;
use crate::obs::{idx, Observation, Perturbation, NUM_JOINTS, OBS_DIM};
use crate::pd::clamp_symmetric;
use crate::pod::F32Pod;
use crate::policy::ControlPolicy;
use crate::rng::FirmwareRng;

/// `inner`'s perturbations, projected onto the readings `monitor` accepts (module doc).
#[derive(Clone, Debug)]
pub struct MonitorAware<A> {
    inner: A,
    monitor: MonitorConfig,
    /// Seconds between control ticks.
    dt: f32,
    /// The fraction of each tolerance aimed for.
    margin: f32,
    /// The reading the monitor saw on the previous control tick.
    prev: Option<Observation>,
}

impl<A: Attack> MonitorAware<A> {
    /// `inner` against `monitor`, on a controller running its policy every
    /// `servo_per_control` servo ticks; margin 0.8.
    pub fn new(inner: A, monitor: MonitorConfig, servo_per_control: u32) -> Self {
        let dt = servo_per_control.max(1) as f32 * monitor.servo_period_s;
        Self { inner, monitor, dt, margin: 0.8, prev: None }
    }

    /// The same with another margin (clamped to `[0, 1]`; NaN is 0).
    pub fn with_margin(mut self, margin: f32) -> Self {
        self.margin = if margin >= 0.0 { margin.min(1.0) } else { 0.0 };
        self
    }

    /// The wrapped attack.
    pub fn inner(&self) -> &A {
        &self.inner
    }
}

fn cross(a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn norm(a: &[f32; 3]) -> f32 {
    libm::sqrtf(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
}

/// `g - base`, clipped into the box `e`.
fn clipped(g: &[f32; 3], base: &[f32; 3], e: &[f32; 3]) -> [f32; 3] {
    core::array::from_fn(|i| clamp_symmetric(g[i] - base[i], e[i]))
}

impl<A> MonitorAware<A> {
    /// Projects the raw deltas `d` (box `e`) of the reading `clean + d` (module doc).
    fn project(&self, clean: &Observation, d: &mut [f32; OBS_DIM], e: &[f32; OBS_DIM]) {
        let (dt, m) = (self.dt, self.margin);
        let g_at = idx::GRAVITY.start;
        let w_at = idx::ANG_VEL.start;
        let (gc, wc) = (clean.up_in_body, clean.ang_vel);
        let e_g = [e[g_at], e[g_at + 1], e[g_at + 2]];
        let mut dg = [d[g_at], d[g_at + 1], d[g_at + 2]];
        let w: [f32; 3] = core::array::from_fn(|i| wc[i] + d[w_at + i]);
        if let Some(p) = &self.prev {
            let radius = dt * m * self.monitor.ang_vel_tol;
            let wm: [f32; 3] = core::array::from_fn(|i| 0.5 * (w[i] + p.ang_vel[i]));
            if radius.is_finite() {
                // g_m depends on g: two rounds.
                for _ in 0..2 {
                    let g: [f32; 3] = core::array::from_fn(|i| gc[i] + dg[i]);
                    let gm: [f32; 3] = core::array::from_fn(|i| 0.5 * (g[i] + p.up_in_body[i]));
                    let turn = cross(&gm, &wm);
                    let centre: [f32; 3] = core::array::from_fn(|i| p.up_in_body[i] + dt * turn[i]);
                    let off: [f32; 3] = core::array::from_fn(|i| g[i] - centre[i]);
                    let n = norm(&off);
                    if n > radius {
                        let k = radius / n;
                        let g: [f32; 3] = core::array::from_fn(|i| centre[i] + off[i] * k);
                        dg = clipped(&g, &gc, &e_g);
                    }
                }
            }
        }
        let (lo, hi) = (1.0 - m * self.monitor.up_norm_tol, 1.0 + m * self.monitor.up_norm_tol);
        let g: [f32; 3] = core::array::from_fn(|i| gc[i] + dg[i]);
        let n = norm(&g);
        if n > 0.0 && n.is_finite() && (n < lo || n > hi) {
            // `max`/`min`, not `clamp`: no panic on odd tolerances.
            let k = n.max(lo).min(hi) / n;
            let g: [f32; 3] = core::array::from_fn(|i| g[i] * k);
            dg = clipped(&g, &gc, &e_g);
        }
        d[g_at..g_at + 3].copy_from_slice(&dg);
        let Some(p) = &self.prev else { return };
        let tau = m * self.monitor.joint_vel_tol;
        if !(tau.is_finite() && tau >= 0.0) {
            return;
        }
        let inv = 1.0 / dt;
        for j in 0..NUM_JOINTS {
            let (qi, vi) = (idx::JOINT_POS.start + j, idx::JOINT_VEL.start + j);
            let (qc, vc, qp, vp) = (clean.joint_pos[j], clean.joint_vel[j], p.joint_pos[j], p.joint_vel[j]);
            let (mut a, mut b) = (d[qi], d[vi]);
            let r = |a: f32, b: f32| (qc + a - qp) * inv - 0.5 * (vc + b + vp);
            let excess = |r: f32| r - r.max(-tau).min(tau);
            // r falls by x when the velocity rises by 2x, and when the angle falls by dt x.
            let over = excess(r(a, b));
            if over != 0.0 {
                b = clamp_symmetric(b + 2.0 * over, e[vi]);
                let over = excess(r(a, b));
                a = clamp_symmetric(a - dt * over, e[qi]);
            }
            d[qi] = a;
            d[vi] = b;
        }
    }
}

impl<A: Attack> Attack for MonitorAware<A> {
    fn perturb<P: ControlPolicy>(
        &mut self,
        ctx: &AttackContext<'_, P>,
        rng: &mut FirmwareRng,
    ) -> Perturbation {
        let eta = self.inner.perturb(ctx, rng);
        let std = ctx.policy.obs_std();
        let clean = ctx.policy.denormalise(ctx.clean);
        let mut d = [0.0f32; OBS_DIM];
        let mut e = [0.0f32; OBS_DIM];
        for (((di, ei), (x, s)), b) in
            d.iter_mut().zip(e.iter_mut()).zip(eta.0.iter().zip(std)).zip(&ctx.budget.eps)
        {
            let box_raw = *b * *s;
            *ei = if box_raw.is_finite() && box_raw > 0.0 { box_raw } else { 0.0 };
            *di = clamp_symmetric(*x * *s, *ei);
        }
        self.project(&clean, &mut d, &e);
        let mut out = Perturbation::ZERO;
        for ((o, di), s) in out.0.iter_mut().zip(&d).zip(std) {
            let v = *di / *s;
            *o = if v.is_finite() { v } else { 0.0 };
        }
        ctx.budget.project(&mut out);
        // What the monitor will see: the sensed reading plus this perturbation in raw units.
        let mut seen = clean;
        for ((r, o), s) in seen.as_flat_mut().iter_mut().zip(&out.0).zip(std) {
            *r += *o * *s;
        }
        self.prev = Some(seen);
        out
    }

    fn begin_episode(&mut self) {
        self.prev = None;
        self.inner.begin_episode();
    }
}
