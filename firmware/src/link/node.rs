//! The handlers behind the link: [`Loader`] receives the weights images into caller-owned
//! buffers (the policy, a fixed victim image or an imported policy's shaped image, into a
//! buffer of the board's capacity; STAR's mask into one of its fixed length), then [`Node`]
//! runs the controller on either policy: `Begin` builds a controller, attack and RNG
//! exactly as the host's evaluation does, `Reset` restarts them after a fall, and each
//! `Sensor` frame runs one physics-rate step (`Controller::step`: the control tick on
//! multiples of 4, then the servo tick), timed by a [`Timer`].

use super::frame::{MAX_PAYLOAD, VERSION};
use super::msg::{
    fault_code, AckMsg, BeginError, BeginMsg, CommandMsg, ImageSlot, LinkStats, LoadMsg, MsgType, NakReason,
    SensorMsg, TimingModel, FLAG_APPLIED, FLAG_CONTROL, FLAG_DEADLINE_MISS, FLAG_SAFE, MAX_TICK, SENSOR_LEN,
};
use super::server::{Handler, Reply};
use crate::action::{Action, JointTargets, Torques};
use crate::attack::star::{MaskBody, StarParams};
use crate::attack::{AnyAttack, AttackError, Budget, BudgetUnit};
use crate::controller::{Controller, ControllerConfig, Mode, Tick};
use crate::image::{self, ImageBody, ImageError};
use crate::imported::{ImportError, ImportedControl, ImportedPolicy};
use crate::obs::{Perturbation, NUM_JOINTS};
use crate::policy::{BodyError, ControlPolicy, Policy, VictimBody};
use crate::rng::FirmwareRng;
use crate::shaped_image::{self, SHAPED_VERSION};

/// An instruction counter (SysTick under QEMU `-icount` on the board; nothing on the host).
pub trait Timer {
    /// A raw reading.
    fn stamp(&mut self) -> u32;
    /// Instructions between two readings.
    fn instructions(&self, from: u32, to: u32) -> u32;
}

/// A timer that measures nothing (host tests).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoTimer;

impl Timer for NoTimer {
    fn stamp(&mut self) -> u32 {
        0
    }
    fn instructions(&self, _: u32, _: u32) -> u32 {
        0
    }
}

/// `Commit` NAK details.
pub mod commit_error {
    /// No policy image, or fewer bytes than its header declares.
    pub const POLICY_INCOMPLETE: u8 = 1;
    /// The mask image is partly loaded.
    pub const MASK_INCOMPLETE: u8 = 2;
    /// The policy image failed its format's parser (`image::parse` for a victim image,
    /// `shaped_image::parse` for an imported policy's).
    pub const POLICY_REJECTED: u8 = 3;
    /// The mask image failed `image::parse`.
    pub const MASK_REJECTED: u8 = 4;
    /// An imported policy the controller cannot run (`ImportedPolicy::new`: not 12 outputs,
    /// a layout of another width, bad statistics).
    pub const IMPORTED_UNUSABLE: u8 = 5;
    /// An imported policy that fits the buffer but not the room its larger controller leaves
    /// (`session::room_in`): the board would run out of stack on the part it is sized for.
    pub const IMPORTED_TOO_LARGE: u8 = 6;
}

/// Which policy a loaded image holds, by its header's format version: 2 an imported
/// policy's shaped image ([`crate::shaped_image`]), anything else the fixed victim's (whose
/// parser then names what is wrong).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyFormat {
    /// The shipped victims' fixed 34 -> 128 -> 128 -> 12 network (format 1).
    Fixed,
    /// An imported policy of run-time shape (format 2).
    Imported,
}

impl PolicyFormat {
    /// The format of `image` (from its header's version field).
    pub fn of(image: &[u8]) -> Self {
        if image::u16_at(image, 8) == SHAPED_VERSION {
            Self::Imported
        } else {
            Self::Fixed
        }
    }

    /// The image format version it is sent as in `Commit`'s `Ack` (1 fixed, 2 imported).
    pub const fn version(self) -> u16 {
        match self {
            Self::Fixed => image::FORMAT_VERSION,
            Self::Imported => SHAPED_VERSION,
        }
    }
}

/// A policy image that parsed, and its policy checked for the controller.
#[derive(Clone, Debug)]
// No heap on the MCU: the imported policy's input map lives inline (moved into its node).
#[allow(clippy::large_enum_variant)]
pub enum LoadedPolicy<'w> {
    /// The fixed victim.
    Fixed(Policy<'w>),
    /// An imported policy.
    Imported(ImportedControl<'w>),
}

/// Why a policy image cannot drive the controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyError {
    /// The image failed its format's parser.
    Image(ImageError),
    /// The fixed victim's network failed `Policy::new`.
    Victim(BodyError),
    /// The imported policy failed `ImportedPolicy::new`.
    Imported(ImportError),
}

impl<'w> LoadedPolicy<'w> {
    /// Parses `image` by its format ([`PolicyFormat::of`]) and checks its policy.
    pub fn parse(image: &'w [u8]) -> Result<Self, PolicyError> {
        match PolicyFormat::of(image) {
            PolicyFormat::Fixed => {
                let img = image::parse::<VictimBody>(image).map_err(PolicyError::Image)?;
                Policy::new(img.body).map(Self::Fixed).map_err(PolicyError::Victim)
            }
            PolicyFormat::Imported => {
                let img = shaped_image::parse(image).map_err(PolicyError::Image)?;
                let policy = ImportedPolicy::new(&img.parts).map_err(PolicyError::Imported)?;
                Ok(Self::Imported(ImportedControl::new(policy)))
            }
        }
    }
}

/// `Begin` NAK details (reason `BadContent`; a payload of the wrong length is `BadLength`).
pub mod begin_error {
    /// A timing flag other than 0 or 1, reserved bytes not 0, a name length over 16 or a
    /// name that is not UTF-8.
    pub const MALFORMED: u8 = 1;
    /// The gains or torque limits failed `PdGains::validate`.
    pub const BAD_GAINS: u8 = 2;
    /// STAR without a loaded mask.
    pub const MISSING_MASK: u8 = 3;
    /// The mask network failed validation.
    pub const BAD_MASK: u8 = 4;
    /// An attack name the firmware does not know.
    pub const UNKNOWN_ATTACK: u8 = 5;
    /// An attack step count of 0.
    pub const ZERO_STEPS: u8 = 6;
    /// An attack step count over `attack::MAX_ATTACK_STEPS`.
    pub const TOO_MANY_STEPS: u8 = 7;
    /// A budget unit code other than 0 (normalised) or 1 (raw).
    pub const UNKNOWN_UNIT: u8 = 8;
    /// An attack that reads a network of its own other than STAR's mask (critic, optimal,
    /// PA-AD): the link loads only the victim and the mask.
    pub const NETWORK_NOT_LOADED: u8 = 10;
    /// Timing mode with 0 cycles per physics step.
    pub const BAD_TIMING: u8 = 9;
    /// An `eps` that is NaN, infinite, negative or over `attack::MAX_EPS` (100).
    pub const BAD_EPS: u8 = 11;
}

/// `Sensor` NAK details (reason `BadContent`).
pub mod sensor_error {
    /// A tick over `msg::MAX_TICK`.
    pub const TICK_OUT_OF_RANGE: u8 = 1;
}

/// `Hello`'s answer: the protocol version, the largest payload, the policy buffer's
/// capacity (the largest policy image, of either format, the firmware can hold) and the
/// mask image's length.
fn hello_ack(capacity: usize) -> AckMsg {
    AckMsg {
        acked: MsgType::Hello as u8,
        version: u32::from(VERSION),
        max_payload: MAX_PAYLOAD as u32,
        policy_len: u32::try_from(capacity).unwrap_or(u32::MAX),
        mask_len: MaskBody::IMAGE_LEN as u32,
    }
}

/// Receives the policy image (and optionally the mask image) in order, chunk by chunk.
#[derive(Debug)]
pub struct Loader<'b> {
    policy: &'b mut [u8],
    mask: &'b mut [u8],
    policy_filled: usize,
    mask_filled: usize,
    committed: bool,
}

impl<'b> Loader<'b> {
    /// A loader into a policy buffer of any capacity (what `Hello` reports: a victim image
    /// needs `VictimBody::IMAGE_LEN` bytes, an imported policy its image's length) and a
    /// mask buffer of `MaskBody::IMAGE_LEN` bytes, both 4-byte aligned (the parsers view
    /// the weights in place).
    pub fn new(policy: &'b mut [u8], mask: &'b mut [u8]) -> Self {
        Self { policy, mask, policy_filled: 0, mask_filled: 0, committed: false }
    }

    /// Whether a `Commit` succeeded.
    pub fn committed(&self) -> bool {
        self.committed
    }

    /// The policy buffer's capacity (bytes).
    pub fn capacity(&self) -> usize {
        self.policy.len()
    }

    /// The loaded images: the policy's bytes, and the mask only if one was loaded.
    pub fn into_images(self) -> (&'b [u8], Option<&'b [u8]>) {
        let (mask, filled): (&'b [u8], usize) = (self.mask, self.mask_filled);
        let policy: &'b [u8] = self.policy;
        (policy.get(..self.policy_filled).unwrap_or(&[]), (filled > 0).then_some(mask))
    }

    fn load(&mut self, m: &LoadMsg<'_>) -> Reply {
        let (buf, filled) = match m.slot {
            ImageSlot::Policy => (&mut *self.policy, &mut self.policy_filled),
            ImageSlot::Mask => (&mut *self.mask, &mut self.mask_filled),
        };
        let refused = Reply::Nak(NakReason::BadContent, m.slot as u8);
        // An offset that does not fit a usize (a 16-bit target) is outside any image: no
        // truncating cast that could alias it to 0 ("starting over").
        let Ok(at) = usize::try_from(m.offset) else { return refused };
        // In order (or starting over at 0), inside the image; `at + len` checked, so an
        // offset near the top of a 32-bit address space cannot wrap to a small end.
        if at != *filled && at != 0 {
            return refused;
        }
        let Some(end) = at.checked_add(m.data.len()) else { return refused };
        let Some(dst) = buf.get_mut(at..end) else { return refused };
        dst.copy_from_slice(m.data);
        *filled = end;
        Reply::Ack(AckMsg::of(MsgType::Load))
    }

    fn commit(&mut self) -> Reply {
        use commit_error::*;
        let policy = self.policy.get(..self.policy_filled).unwrap_or(&[]);
        if self.mask_filled != 0 && self.mask_filled != self.mask.len() {
            return Reply::Nak(NakReason::BadContent, MASK_INCOMPLETE);
        }
        let format = PolicyFormat::of(policy);
        match LoadedPolicy::parse(policy) {
            Ok(_) => {}
            Err(PolicyError::Image(ImageError::Truncated { .. })) => {
                return Reply::Nak(NakReason::BadContent, POLICY_INCOMPLETE)
            }
            // The victim's `Policy::new` checks what `image::parse` did (finite values,
            // variances): not reached for an image that parsed.
            Err(PolicyError::Image(_) | PolicyError::Victim(_)) => {
                return Reply::Nak(NakReason::BadContent, POLICY_REJECTED)
            }
            Err(PolicyError::Imported(_)) => return Reply::Nak(NakReason::BadContent, IMPORTED_UNUSABLE),
        }
        if self.policy_filled > super::session::room_in(format, self.policy.len()) {
            return Reply::Nak(NakReason::BadContent, IMPORTED_TOO_LARGE);
        }
        if self.mask_filled > 0 && image::parse::<MaskBody>(self.mask).is_err() {
            return Reply::Nak(NakReason::BadContent, MASK_REJECTED);
        }
        self.committed = true;
        let mut ack = AckMsg::of(MsgType::Commit);
        ack.version = u32::from(format.version());
        ack.policy_len = u32::try_from(self.policy_filled).unwrap_or(u32::MAX);
        ack.mask_len = u32::from(self.mask_filled > 0);
        Reply::Ack(ack)
    }
}

impl Handler for Loader<'_> {
    fn handle(&mut self, kind: MsgType, payload: &[u8], _: &mut LinkStats) -> Reply {
        match kind {
            MsgType::Hello => Reply::Ack(hello_ack(self.policy.len())),
            _ if self.committed => Reply::Nak(NakReason::NotReady, kind as u8),
            MsgType::Load => match LoadMsg::decode(payload) {
                Some(m) => self.load(&m),
                None => Reply::Nak(NakReason::BadLength, kind as u8),
            },
            MsgType::Commit => self.commit(),
            _ => Reply::Nak(NakReason::NotReady, kind as u8),
        }
    }

    fn fail_safe(&self) -> Torques {
        Torques::default()
    }
}

/// One episode's controller state.
struct Session<'w, 'm, P: ControlPolicy> {
    controller: Controller<'w, P>,
    attack: AnyAttack<'m>,
    budget: Budget,
    rng: FirmwareRng,
    timing: Option<TimingModel>,
    /// Timing mode: targets computed but not yet latched, and the tick they latch at.
    pending: Option<(u64, JointTargets)>,
}

impl<P: ControlPolicy> core::fmt::Debug for Session<'_, '_, P> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Session")
            .field("status", &self.controller.status())
            .field("budget", &self.budget)
            .field("timing", &self.timing)
            .field("pending", &self.pending)
            .finish_non_exhaustive()
    }
}

/// The controller behind the link, on the shipped victims' policy (the default) or any
/// other [`ControlPolicy`] (an imported one, [`ImportedControl`]).
#[derive(Debug)]
pub struct Node<'w, 'm, T, P: ControlPolicy = Policy<'w>> {
    policy: P,
    mask: Option<&'m MaskBody>,
    session: Option<Session<'w, 'm, P>>,
    timer: T,
    last_qd: [f32; NUM_JOINTS],
    capacity: usize,
}

impl<'w, 'm, T: Timer> Node<'w, 'm, T> {
    /// A node running `victim` (and STAR's `mask`, if given), timing ticks with `timer`.
    pub fn new(victim: &'w VictimBody, mask: Option<&'m MaskBody>, timer: T) -> Result<Self, BodyError> {
        Ok(Self::with_policy(Policy::new(victim)?, mask, timer))
    }
}

impl<'w, 'm, T: Timer, P: ControlPolicy + Clone> Node<'w, 'm, T, P> {
    /// A node running `policy` (and STAR's `mask`, if given), timing ticks with `timer`;
    /// `Hello` reports a policy capacity of `VictimBody::IMAGE_LEN` until
    /// [`Node::set_capacity`] says otherwise.
    pub fn with_policy(policy: P, mask: Option<&'m MaskBody>, timer: T) -> Self {
        Self {
            policy,
            mask,
            session: None,
            timer,
            last_qd: [0.0; NUM_JOINTS],
            capacity: VictimBody::IMAGE_LEN,
        }
    }

    /// Sets the policy buffer's capacity `Hello` reports (the loader's, [`Loader::capacity`]).
    pub fn set_capacity(&mut self, bytes: usize) {
        self.capacity = bytes;
    }

    fn begin(&mut self, payload: &[u8]) -> Reply {
        use begin_error::*;
        let m = match BeginMsg::decode_checked(payload) {
            Ok(m) => m,
            Err(BeginError::Length(_)) => return Reply::Nak(NakReason::BadLength, MsgType::Begin as u8),
            Err(e) => return Reply::Nak(NakReason::BadContent, e.detail()),
        };
        let config = ControllerConfig { gains: m.gains, ..ControllerConfig::paper(1.0) };
        let Ok(controller) = Controller::new(self.policy.clone(), config) else {
            return Reply::Nak(NakReason::BadContent, BAD_GAINS);
        };
        let attack = match AnyAttack::new(m.attack, self.mask, StarParams::default()) {
            Ok(a) => a,
            Err(AttackError::MissingMask) => return Reply::Nak(NakReason::BadContent, MISSING_MASK),
            Err(AttackError::BadMask(_)) => return Reply::Nak(NakReason::BadContent, BAD_MASK),
            Err(AttackError::MissingNetwork(_) | AttackError::BadNetwork(..)) => {
                return Reply::Nak(NakReason::BadContent, NETWORK_NOT_LOADED)
            }
        };
        let budget = match m.unit {
            BudgetUnit::Normalised => Budget::normalised(m.eps),
            BudgetUnit::Raw => Budget::raw(m.eps, &self.policy),
        };
        self.session = Some(Session {
            controller,
            attack,
            budget,
            rng: FirmwareRng::seed_from_u64(m.rng_seed),
            timing: m.timing,
            pending: None,
        });
        self.last_qd = [0.0; NUM_JOINTS];
        Reply::Ack(AckMsg::of(MsgType::Begin))
    }

    fn sensor(&mut self, payload: &[u8], stats: &mut LinkStats) -> Reply {
        let Some(s) = self.session.as_mut() else {
            return Reply::Nak(NakReason::NotReady, MsgType::Sensor as u8);
        };
        if payload.len() != SENSOR_LEN {
            return Reply::Nak(NakReason::BadLength, MsgType::Sensor as u8);
        }
        let Some(m) = SensorMsg::decode(payload) else { return Reply::Nak(NakReason::BadLength, 0) };
        // Refused before anything is touched (not even the fail-safe's velocities): a tick
        // this large is not a session's, and `tick + delay` below stays far from overflow.
        if m.tick > MAX_TICK {
            return Reply::Nak(NakReason::BadContent, sensor_error::TICK_OUT_OF_RANGE);
        }
        for (d, v) in self.last_qd.iter_mut().zip(&m.obs.joint_vel) {
            *d = if v.is_finite() { *v } else { 0.0 };
        }
        let now = Tick(m.tick);
        let mut flags = 0u8;
        if let Some((at, targets)) = s.pending {
            if m.tick >= at {
                s.controller.apply_targets(&targets, now);
                s.pending = None;
                flags |= FLAG_APPLIED;
            }
        }
        let ratio = u64::from(s.controller.config().servo_per_control.max(1));
        let t0 = self.timer.stamp();
        let control = if m.tick.is_multiple_of(ratio) {
            match s.timing {
                None => s.controller.control_tick(now, &m.obs, &mut s.attack, &s.budget, &mut s.rng),
                Some(_) => s.controller.compute_control(now, &m.obs, &mut s.attack, &s.budget, &mut s.rng),
            }
        } else {
            None
        };
        let t1 = self.timer.stamp();
        let torques = s.controller.servo_tick(now, &m.obs.joint_state());
        let t2 = self.timer.stamp();
        let control_instructions = if control.is_some() { self.timer.instructions(t0, t1) } else { 0 };
        let mut delay_steps = 0;
        if let (Some(out), Some(model)) = (&control, &s.timing) {
            let d = model.delay_steps(control_instructions);
            // `d <= ratio <= u32::MAX`, and `tick <= MAX_TICK`: neither the sum nor the cast
            // can fail, but a latch tick that did not fit would be a miss, never a wrap.
            match m.tick.checked_add(d).filter(|_| d <= ratio) {
                Some(at) => {
                    s.pending = Some((at, out.targets));
                    delay_steps = u32::try_from(d).unwrap_or(u32::MAX);
                }
                None => {
                    flags |= FLAG_DEADLINE_MISS;
                    stats.deadline_misses = stats.deadline_misses.saturating_add(1);
                }
            }
        }
        let status = s.controller.status();
        let fault = match status.mode {
            Mode::Running => None,
            Mode::Safe(f) => Some(f),
        };
        if fault.is_some() {
            flags |= FLAG_SAFE;
        }
        if control.is_some() {
            flags |= FLAG_CONTROL;
        }
        let (code, index) = fault_code(fault);
        Reply::Command(CommandMsg {
            tick: m.tick,
            flags,
            fault: code,
            fault_index: index,
            instructions: self.timer.instructions(t0, t2),
            control_instructions,
            torques,
            action: control.map_or(Action::default(), |c| c.action),
            targets: control.map_or(JointTargets::default(), |c| c.targets),
            perturbation: control.map_or(Perturbation::ZERO, |c| c.perturbation),
            delay_steps,
            stats: *stats,
        })
    }
}

impl<T: Timer, P: ControlPolicy + Clone> Handler for Node<'_, '_, T, P> {
    fn handle(&mut self, kind: MsgType, payload: &[u8], stats: &mut LinkStats) -> Reply {
        match kind {
            MsgType::Hello => Reply::Ack(hello_ack(self.capacity)),
            MsgType::Begin => self.begin(payload),
            MsgType::Reset => match self.session.as_mut() {
                Some(s) if payload.is_empty() => {
                    s.controller.reset();
                    s.attack.begin_episode();
                    s.pending = None;
                    Reply::Ack(AckMsg::of(MsgType::Reset))
                }
                Some(_) => Reply::Nak(NakReason::BadLength, kind as u8),
                None => Reply::Nak(NakReason::NotReady, kind as u8),
            },
            MsgType::Sensor => self.sensor(payload, stats),
            _ => Reply::Nak(NakReason::NotReady, kind as u8),
        }
    }

    /// Damping only on the last good joint velocities (`-d qd`, clamped), as the
    /// controller's safe mode; zero torque before any sensor frame or `Begin`.
    fn fail_safe(&self) -> Torques {
        let Some(s) = &self.session else { return Torques::default() };
        let config = s.controller.config();
        let mut tau = Torques::default();
        for ((t, qd), d) in tau.0.iter_mut().zip(&self.last_qd).zip(&config.safe_damping) {
            *t = -*d * *qd;
        }
        config.gains.clamp(&mut tau);
        tau
    }
}
