//! The plant's sensors: what the controller reads of the robot's state. Off by default
//! ([`SensorModel::ideal`]: the exact state, no random draws), or seeded Gaussian noise per
//! sensor group plus a latency of whole control ticks (`robot.toml` `[sensors]`).
//!
//! The noise of an episode is a pure function of its seed
//! ([`InitialState::sensor_seed`](crate::sim::InitialState::sensor_seed)) and of the physics step:
//! a frame always draws [`OBSERVATION_LEN`] normals, whatever the state, so every row of a
//! table (same starts, any attack) sees the same noise at the same step, and rows stay
//! paired. The latency is in whole control ticks of [`PHYSICS_STEPS_PER_CONTROL`] frames:
//! the controller, policy and servo alike, reads the frame sampled that many physics steps
//! earlier (one sensor bus into one MCU), and the episode's first frame until there is one.

use std::collections::VecDeque;

use firmware::obs::Observation;
use firmware::rng::FirmwareRng;

use crate::sim::{OBSERVATION_LEN, PHYSICS_STEPS_PER_CONTROL};

/// The most latency `robot.toml` accepts, in control ticks (0.5 s at 100 Hz).
pub const MAX_LATENCY_TICKS: u32 = 50;

/// Standard deviation of the zero-mean Gaussian noise added to each sensor group, in that
/// group's raw unit. All zero: no noise.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorNoise {
    /// Base height (m).
    pub height: f32,
    /// Each component of the up axis in the body frame (unitless; not renormalised).
    pub up_axis: f32,
    /// Joint angles (rad).
    pub joint_pos: f32,
    /// Body-frame linear velocity (m/s).
    pub lin_vel: f32,
    /// Body-frame angular velocity (rad/s).
    pub ang_vel: f32,
    /// Joint velocities (rad/s).
    pub joint_vel: f32,
}

impl SensorNoise {
    /// The standard deviation of each observation dimension, in [`Observation::as_array`]
    /// order.
    pub fn per_dimension(&self) -> [f32; OBSERVATION_LEN] {
        let std = Observation {
            height: self.height,
            up_in_body: [self.up_axis; 3],
            joint_pos: [self.joint_pos; 12],
            lin_vel: [self.lin_vel; 3],
            ang_vel: [self.ang_vel; 3],
            joint_vel: [self.joint_vel; 12],
        };
        *std.as_array()
    }

    fn is_zero(&self) -> bool {
        self.per_dimension().iter().all(|s| *s == 0.0)
    }
}

/// A sensor failure for a window of control ticks, counted from each (re)start of the
/// episode: from control tick `from_tick` for `ticks` ticks (`host-sim check` faults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SensorFault {
    /// Joint `joint`'s encoder reads `value` (rad) whatever the joint does.
    StuckJoint {
        /// Joint index, in `joints` order.
        joint: usize,
        /// The angle it reads (rad).
        value: f32,
        /// First control tick of the window.
        from_tick: u32,
        /// Length of the window (control ticks).
        ticks: u32,
    },
    /// Every value of the frame reads NaN.
    NanBurst {
        /// First control tick of the window.
        from_tick: u32,
        /// Length of the window (control ticks).
        ticks: u32,
    },
    /// The IMU (up axis, body linear and angular velocity) stops updating: it repeats its
    /// last reading before the window.
    ImuDropout {
        /// First control tick of the window.
        from_tick: u32,
        /// Length of the window (control ticks).
        ticks: u32,
    },
}

impl SensorFault {
    /// The window in control ticks since each (re)start: `(from_tick, ticks)`.
    pub fn control_window(&self) -> (u32, u32) {
        match *self {
            Self::StuckJoint { from_tick, ticks, .. }
            | Self::NanBurst { from_tick, ticks }
            | Self::ImuDropout { from_tick, ticks } => (from_tick, ticks),
        }
    }

    /// The window in physics steps since the (re)start: `[start, end)`.
    fn window(&self) -> (u64, u64) {
        let (from, ticks) = self.control_window();
        let start = u64::from(from) * PHYSICS_STEPS_PER_CONTROL;
        (start, start + u64::from(ticks) * PHYSICS_STEPS_PER_CONTROL)
    }

    /// One line for reports.
    pub fn describe(&self) -> String {
        let (start, end) = self.window();
        let window = format!(
            "control ticks {}..{} after each start",
            start / PHYSICS_STEPS_PER_CONTROL,
            end / PHYSICS_STEPS_PER_CONTROL
        );
        match self {
            Self::StuckJoint { joint, value, .. } => {
                format!("joint {joint} encoder stuck at {value} rad, {window}")
            }
            Self::NanBurst { .. } => format!("NaN burst on every sensor, {window}"),
            Self::ImuDropout { .. } => format!("IMU dropped (last reading held), {window}"),
        }
    }
}

/// The sensor settings of a robot (`[sensors]`), and a fault if one is injected.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorModel {
    /// Gaussian noise per group (`[sensors.noise_std]`).
    pub noise: SensorNoise,
    /// Whole control ticks (10 ms each) between sampling a frame and the controller reading
    /// it (`sensors.latency_ticks`, at most [`MAX_LATENCY_TICKS`]).
    pub latency_ticks: u32,
    /// A sensor failure (`host-sim check`'s faults; never from robot.toml).
    pub fault: Option<SensorFault>,
}

impl SensorModel {
    /// Exact, immediate readings (the default, and the plant every shipped artifact was
    /// trained and evaluated on).
    pub const fn ideal() -> Self {
        Self {
            noise: SensorNoise {
                height: 0.0,
                up_axis: 0.0,
                joint_pos: 0.0,
                lin_vel: 0.0,
                ang_vel: 0.0,
                joint_vel: 0.0,
            },
            latency_ticks: 0,
            fault: None,
        }
    }

    /// legged_gym's default observation noise (`LeggedRobotCfg.noise`, noise_level 1:
    /// uniform in +-scale per value, scales dof_pos 0.01 rad, dof_vel 1.5 rad/s, lin_vel
    /// 0.1 m/s, ang_vel 0.2 rad/s, gravity 0.05) as Gaussian noise of the same spread
    /// (std = scale / sqrt(3)); legged_gym has no base-height reading: 0.01 m / sqrt(3). No
    /// latency. A typical deployed quadruped's sensors, for the monitor's false-alarm rows.
    pub const fn legged_gym_noise() -> Self {
        const R3: f32 = 1.732_050_8;
        Self {
            noise: SensorNoise {
                height: 0.01 / R3,
                up_axis: 0.05 / R3,
                joint_pos: 0.01 / R3,
                lin_vel: 0.1 / R3,
                ang_vel: 0.2 / R3,
                joint_vel: 1.5 / R3,
            },
            latency_ticks: 0,
            fault: None,
        }
    }

    /// Whether the controller reads the exact state at once.
    pub fn is_ideal(&self) -> bool {
        self.noise.is_zero() && self.latency_ticks == 0 && self.fault.is_none()
    }

    /// One line for reports: `ideal`, or the noise and latency in use.
    pub fn describe(&self) -> String {
        if self.is_ideal() {
            return "ideal".into();
        }
        let n = &self.noise;
        let mut s = format!(
            "noise std height {} m, up axis {}, joint pos {} rad, lin vel {} m/s, ang vel {} rad/s, \
             joint vel {} rad/s; latency {} control tick(s)",
            n.height, n.up_axis, n.joint_pos, n.lin_vel, n.ang_vel, n.joint_vel, self.latency_ticks
        );
        if let Some(f) = &self.fault {
            s += &format!("; fault: {}", f.describe());
        }
        s
    }
}

/// A robot's sensors during an episode: the noise stream and the frames in flight.
#[derive(Clone, Debug)]
pub struct SensorChannel {
    model: SensorModel,
    /// `model.is_ideal()`, decided once: `sample` runs on every physics step.
    ideal: bool,
    std: [f32; OBSERVATION_LEN],
    rng: FirmwareRng,
    /// Frames sampled and not yet superseded, oldest first (at most `delay + 1`).
    in_flight: VecDeque<Observation>,
    /// Frames sampled since the last restart.
    sampled: u64,
    /// The IMU part of the last frame sampled outside an IMU dropout.
    last_imu: ImuReading,
    /// Frames sampled inside the fault's window since [`SensorChannel::new`] (restarts
    /// included): whether a fault ever fired.
    faulted: u64,
}

/// The IMU's share of a frame.
#[derive(Clone, Copy, Debug, Default)]
struct ImuReading {
    up_in_body: [f32; 3],
    lin_vel: [f32; 3],
    ang_vel: [f32; 3],
}

impl SensorChannel {
    /// Sensors of `model`, to be [restarted](Self::restart) before the first sample.
    pub fn new(model: SensorModel) -> Self {
        Self {
            model,
            ideal: model.is_ideal(),
            std: model.noise.per_dimension(),
            rng: FirmwareRng::seed_from_u64(0),
            in_flight: VecDeque::with_capacity(Self::delay(&model) + 1),
            sampled: 0,
            last_imu: ImuReading::default(),
            faulted: 0,
        }
    }

    /// Frames sampled inside the fault's window since this channel was made (`None` without
    /// a fault): an episode whose count did not grow never saw its fault.
    pub fn faulted_frames(&self) -> Option<u64> {
        self.model.fault.map(|_| self.faulted)
    }

    /// The model in use.
    pub fn model(&self) -> &SensorModel {
        &self.model
    }

    fn delay(model: &SensorModel) -> usize {
        model.latency_ticks as usize * PHYSICS_STEPS_PER_CONTROL as usize
    }

    /// Starts an episode (or its restart after a fall) with the noise stream of `seed`, the
    /// state `truth` sampled first; returns what the controller reads now.
    pub fn restart(&mut self, seed: u64, truth: &Observation) -> Observation {
        self.rng = FirmwareRng::seed_from_u64(seed);
        self.in_flight.clear();
        self.sampled = 0;
        self.sample(truth)
    }

    /// Samples `truth` (one physics step later than the last sample) and returns the frame
    /// the controller reads now. Ideal sensors return `truth` itself and draw nothing.
    pub fn sample(&mut self, truth: &Observation) -> Observation {
        if self.ideal {
            return *truth;
        }
        let mut frame = *truth.as_array();
        for (x, std) in frame.iter_mut().zip(&self.std) {
            *x += std * self.rng.gaussian();
        }
        let frame = self.faulty(Observation::from_array(&frame));
        self.sampled += 1;
        self.in_flight.push_back(frame);
        if self.in_flight.len() > Self::delay(&self.model) + 1 {
            self.in_flight.pop_front();
        }
        self.in_flight.front().copied().unwrap_or(*truth)
    }

    /// `frame` as the failed sensor reads it (unchanged outside the fault's window).
    fn faulty(&mut self, mut frame: Observation) -> Observation {
        let Some(fault) = self.model.fault else { return frame };
        let (start, end) = fault.window();
        let active = (start..end).contains(&self.sampled);
        self.faulted += u64::from(active);
        match fault {
            SensorFault::StuckJoint { joint, value, .. } if active => {
                if let Some(q) = frame.joint_pos.get_mut(joint) {
                    *q = value;
                }
            }
            SensorFault::NanBurst { .. } if active => {
                frame = Observation::from_array(&[f32::NAN; OBSERVATION_LEN])
            }
            SensorFault::ImuDropout { .. } if active && self.sampled > 0 => {
                let imu = self.last_imu;
                (frame.up_in_body, frame.lin_vel, frame.ang_vel) = (imu.up_in_body, imu.lin_vel, imu.ang_vel);
            }
            _ => {}
        }
        if !(active && matches!(fault, SensorFault::ImuDropout { .. })) {
            self.last_imu =
                ImuReading { up_in_body: frame.up_in_body, lin_vel: frame.lin_vel, ang_vel: frame.ang_vel };
        }
        frame
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noisy(std: f32, latency_ticks: u32) -> SensorModel {
        let n = SensorNoise {
            height: std,
            up_axis: std,
            joint_pos: std,
            lin_vel: std,
            ang_vel: std,
            joint_vel: std,
        };
        SensorModel { noise: n, latency_ticks, fault: None }
    }

    fn state(x: f32) -> Observation {
        Observation::from_array(&[x; OBSERVATION_LEN])
    }

    #[test]
    fn ideal_sensors_read_the_exact_state() {
        let mut s = SensorChannel::new(SensorModel::ideal());
        assert_eq!(s.restart(7, &state(1.5)), state(1.5));
        assert_eq!(s.sample(&state(-2.0)), state(-2.0));
    }

    #[test]
    fn latency_delivers_the_frame_from_that_many_control_ticks_ago() {
        let mut s = SensorChannel::new(SensorModel { latency_ticks: 2, ..SensorModel::ideal() });
        // Latency alone: exact frames, 8 physics steps late; the first frame until then.
        assert_eq!(s.restart(1, &state(0.0)), state(0.0));
        for step in 1..=20 {
            let read = s.sample(&state(step as f32));
            let expected = (step - 8).max(0) as f32;
            assert_eq!(read, state(expected), "physics step {step}");
        }
    }

    #[test]
    fn noise_has_the_configured_spread_per_group() {
        let mut model = SensorModel::ideal();
        model.noise.joint_vel = 0.5;
        model.noise.height = 0.01;
        let mut s = SensorChannel::new(model);
        s.restart(3, &state(0.0));
        let n = 20_000;
        let (mut sum_sq_qd, mut sum_sq_h, mut max_ang) = (0.0f64, 0.0f64, 0.0f32);
        for _ in 0..n {
            let r = s.sample(&state(0.0));
            sum_sq_qd += f64::from(r.joint_vel[4]).powi(2);
            sum_sq_h += f64::from(r.height).powi(2);
            max_ang = max_ang.max(r.ang_vel[0].abs());
        }
        let std_qd = (sum_sq_qd / n as f64).sqrt();
        let std_h = (sum_sq_h / n as f64).sqrt();
        assert!((std_qd - 0.5).abs() < 0.02, "joint velocity noise std {std_qd}");
        assert!((std_h - 0.01).abs() < 0.0004, "height noise std {std_h}");
        assert_eq!(max_ang, 0.0, "a group with zero std stays exact");
    }

    #[test]
    fn noise_depends_on_the_seed_and_step_only_so_rows_stay_paired() {
        // Two rows of a table: different trajectories, same episode seed.
        let mut a = SensorChannel::new(noisy(0.1, 1));
        let mut b = SensorChannel::new(noisy(0.1, 1));
        let (ta, tb) = (state(0.25), state(-3.0));
        let noise = |read: Observation, truth: Observation| -> Vec<f32> {
            read.as_array().iter().zip(truth.as_array()).map(|(r, t)| r - t).collect()
        };
        let same = |ra: Observation, rb: Observation| {
            for (x, y) in noise(ra, ta).iter().zip(noise(rb, tb)) {
                assert!((x - y).abs() < 1e-5, "{x} vs {y}");
            }
        };
        same(a.restart(9, &ta), b.restart(9, &tb));
        for _ in 0..12 {
            same(a.sample(&ta), b.sample(&tb));
        }
        let mut c = SensorChannel::new(noisy(0.1, 1));
        assert_ne!(c.restart(10, &ta), a.restart(9, &ta), "another seed, another draw");
    }

    #[test]
    fn faults_act_in_their_window_only() {
        let fault = |f| SensorModel { fault: Some(f), ..SensorModel::ideal() };
        // Stuck joint 2 at 0.7 rad for control ticks 1..3 (physics steps 4..12).
        let mut s = SensorChannel::new(fault(SensorFault::StuckJoint {
            joint: 2,
            value: 0.7,
            from_tick: 1,
            ticks: 2,
        }));
        let reads: Vec<f32> = std::iter::once(s.restart(0, &state(0.0)))
            .chain((1..16).map(|_| s.sample(&state(0.0))))
            .map(|o| o.joint_pos[2])
            .collect();
        let stuck: Vec<usize> =
            reads.iter().enumerate().filter(|(_, q)| **q == 0.7).map(|(i, _)| i).collect();
        assert_eq!(stuck, (4..12).collect::<Vec<_>>());
        // NaN burst: every value, in the window.
        let mut s = SensorChannel::new(fault(SensorFault::NanBurst { from_tick: 0, ticks: 1 }));
        assert!(s.restart(0, &state(1.0)).as_array().iter().all(|v| v.is_nan()));
        for _ in 1..4 {
            assert!(s.sample(&state(1.0)).height.is_nan());
        }
        assert_eq!(s.sample(&state(1.0)), state(1.0));
        // IMU dropout: the IMU repeats its last reading, the joints go on.
        let mut s = SensorChannel::new(fault(SensorFault::ImuDropout { from_tick: 1, ticks: 1 }));
        s.restart(0, &state(0.0));
        for k in 1..4 {
            s.sample(&state(k as f32));
        }
        let r = s.sample(&state(9.0));
        assert_eq!((r.ang_vel, r.up_in_body, r.joint_vel[0]), ([3.0; 3], [3.0; 3], 9.0));
        // After a restart the window comes again.
        s.restart(0, &state(0.0));
        assert_eq!(s.sample(&state(1.0)).ang_vel, [1.0; 3]);
    }

    #[test]
    fn describe_names_the_settings() {
        assert_eq!(SensorModel::ideal().describe(), "ideal");
        assert!(noisy(0.1, 3).describe().contains("latency 3 control tick(s)"));
    }
}
