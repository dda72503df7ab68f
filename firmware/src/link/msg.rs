//! The messages: payload layouts (little-endian, fixed offsets) with encode and decode on
//! both sides. Host to firmware: [`MsgType::Hello`], [`MsgType::Load`], [`MsgType::Commit`],
//! [`MsgType::Begin`], [`MsgType::Reset`], [`MsgType::Sensor`]; firmware to host:
//! [`MsgType::Ack`], [`MsgType::Command`], [`MsgType::Nak`].

use crate::action::{Action, JointTargets, Torques};
use crate::attack::{AttackSpec, BudgetUnit, ParseAttackError};
use crate::obs::{Observation, Perturbation, NUM_JOINTS, OBS_DIM};
use crate::pd::PdGains;
use crate::safety::Fault;

/// Message type byte of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum MsgType {
    /// Host: start of a session (resynchronises sequence numbers). Reply: `Ack` with the
    /// protocol version, largest payload, the policy buffer's capacity and the mask image's
    /// length.
    Hello = 0x01,
    /// Host: a chunk of a weights image (slot, offset, bytes). Reply: `Ack`.
    Load = 0x02,
    /// Host: the images are complete; the firmware parses and checks them (the policy by
    /// its header's format: a fixed victim image or an imported policy's shaped image).
    /// Reply: `Ack` or `Nak` (`BadContent`, detail `node::commit_error`).
    Commit = 0x03,
    /// Host: start an episode: gains, budget, attack, RNG seed, timing model. Reply: `Ack`.
    Begin = 0x04,
    /// Host: the robot was reset (fall): controller and attack restart. Reply: `Ack`.
    Reset = 0x05,
    /// Host: one physics step's sensors (tick, observation). Reply: `Command`.
    Sensor = 0x06,
    /// Firmware: request done.
    Ack = 0x81,
    /// Firmware: the step's torques, the control tick's outputs, status, counters.
    Command = 0x82,
    /// Firmware: the request was not carried out (why, and the fail-safe torques to apply).
    Nak = 0x83,
}

impl MsgType {
    /// The type a byte names.
    pub const fn from_u8(b: u8) -> Option<Self> {
        Some(match b {
            0x01 => Self::Hello,
            0x02 => Self::Load,
            0x03 => Self::Commit,
            0x04 => Self::Begin,
            0x05 => Self::Reset,
            0x06 => Self::Sensor,
            0x81 => Self::Ack,
            0x82 => Self::Command,
            0x83 => Self::Nak,
            _ => return None,
        })
    }
}

/// Why a request was refused (`Nak` reason byte).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum NakReason {
    /// CRC mismatch (corrupt or truncated frame).
    Crc = 1,
    /// Unknown protocol version in the header.
    Version = 2,
    /// Declared payload too long.
    Oversize = 3,
    /// Sequence number neither the expected one nor a repeat of the last.
    OutOfOrder = 4,
    /// Unknown message type.
    UnknownType = 5,
    /// Payload length wrong for the type.
    BadLength = 6,
    /// Not valid in this state (a sensor frame before `Begin`, a chunk after `Commit`).
    NotReady = 7,
    /// Well-formed but unusable content (bad image, gains, attack name, chunk placement).
    BadContent = 8,
}

impl NakReason {
    /// The reason a byte names.
    pub const fn from_u8(b: u8) -> Option<Self> {
        Some(match b {
            1 => Self::Crc,
            2 => Self::Version,
            3 => Self::Oversize,
            4 => Self::OutOfOrder,
            5 => Self::UnknownType,
            6 => Self::BadLength,
            7 => Self::NotReady,
            8 => Self::BadContent,
            _ => return None,
        })
    }
}

/// The firmware's link counters, sent in every `Command` and `Nak`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Frames accepted (checked, in sequence).
    pub frames_ok: u32,
    /// Frames with a CRC mismatch (corrupt or truncated).
    pub crc_errors: u32,
    /// Headers with a bad version or length.
    pub header_errors: u32,
    /// Checked frames refused (unknown type, bad length, wrong state, bad content).
    pub bad_messages: u32,
    /// Frames out of sequence.
    pub out_of_order: u32,
    /// Repeats of the last frame (answered from the reply cache).
    pub duplicates: u32,
    /// Bytes skipped while hunting for a sync pattern.
    pub skipped_bytes: u32,
    /// Control ticks whose modelled latency overran the period (timing mode).
    pub deadline_misses: u32,
}

/// Bytes of [`LinkStats`] on the wire. Every counter saturates at `u32::MAX` (never wraps).
pub const STATS_LEN: usize = 32;

/// A bounds-checked little-endian writer (writes past the end are dropped and flagged).
pub struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
    /// False once a write did not fit.
    pub ok: bool,
}

impl<'a> Writer<'a> {
    /// A writer at the start of `buf`.
    pub fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, pos: 0, ok: true }
    }
    /// Bytes written.
    pub fn len(&self) -> usize {
        self.pos
    }
    /// Whether nothing was written.
    pub fn is_empty(&self) -> bool {
        self.pos == 0
    }
    /// Raw bytes.
    pub fn bytes(&mut self, b: &[u8]) {
        // A checked end (not a saturated one): where it exists the range is exactly
        // `b.len()` long, so the optimiser drops `copy_from_slice`'s length check (the
        // board's link-time no-panic proof needs that).
        let end = self.pos.checked_add(b.len());
        match end.and_then(|end| self.buf.get_mut(self.pos..end)) {
            Some(dst) => {
                dst.copy_from_slice(b);
                self.pos += b.len();
            }
            None => self.ok = false,
        }
    }
    /// A byte.
    pub fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    /// A u16.
    pub fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    /// A u32.
    pub fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    /// A u64.
    pub fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    /// f32 bit patterns.
    pub fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.u32(x.to_bits());
        }
    }
    /// Link counters.
    pub fn stats(&mut self, s: &LinkStats) {
        for v in [
            s.frames_ok,
            s.crc_errors,
            s.header_errors,
            s.bad_messages,
            s.out_of_order,
            s.duplicates,
            s.skipped_bytes,
            s.deadline_misses,
        ] {
            self.u32(v);
        }
    }
}

/// A bounds-checked little-endian reader (reads past the end give zeros and are flagged).
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    /// False once a read ran past the end.
    pub ok: bool,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0, ok: true }
    }
    /// The next `n` bytes (empty, and flagged, if fewer are left, whatever `n`).
    pub fn bytes(&mut self, n: usize) -> &'a [u8] {
        // `pos + n` past `usize::MAX` is simply past the end (no wrap to a small index).
        let end = self.pos.checked_add(n);
        match end.and_then(|end| self.buf.get(self.pos..end)) {
            Some(b) => {
                self.pos += n;
                b
            }
            None => {
                self.ok = false;
                &[]
            }
        }
    }
    fn array<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        let b = self.bytes(N);
        if b.len() == N {
            out.copy_from_slice(b);
        }
        out
    }
    /// A byte.
    pub fn u8(&mut self) -> u8 {
        self.array::<1>()[0]
    }
    /// A u16.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.array())
    }
    /// A u32.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.array())
    }
    /// A u64.
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.array())
    }
    /// f32 bit patterns into `out`.
    pub fn f32s(&mut self, out: &mut [f32]) {
        for x in out.iter_mut() {
            *x = f32::from_bits(self.u32());
        }
    }
    /// Link counters.
    pub fn stats(&mut self) -> LinkStats {
        LinkStats {
            frames_ok: self.u32(),
            crc_errors: self.u32(),
            header_errors: self.u32(),
            bad_messages: self.u32(),
            out_of_order: self.u32(),
            duplicates: self.u32(),
            skipped_bytes: self.u32(),
            deadline_misses: self.u32(),
        }
    }
    /// Whether every byte was read and no read ran past the end.
    pub fn done(&self) -> bool {
        self.ok && self.pos == self.buf.len()
    }
}

/// Which image a `Load` chunk belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum ImageSlot {
    /// The policy: a fixed victim image (format 1) or an imported policy's shaped image
    /// (format 2), up to the capacity `Hello` reports.
    Policy = 1,
    /// STAR's mask network.
    Mask = 2,
}

/// Data bytes in one `Load` chunk at most (longer payloads are refused by
/// [`LoadMsg::decode`]). With the 8 bytes of placement this is [`super::frame::MAX_PAYLOAD`].
pub const LOAD_CHUNK: usize = 1024;

/// A chunk of a weights image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadMsg<'a> {
    /// Which image.
    pub slot: ImageSlot,
    /// Byte offset in the image.
    pub offset: u32,
    /// The bytes (at most [`LOAD_CHUNK`]).
    pub data: &'a [u8],
}

impl<'a> LoadMsg<'a> {
    /// Payload bytes: slot u8, 3 reserved bytes (sent as 0, ignored), offset u32, data.
    pub fn encode(&self, out: &mut [u8]) -> usize {
        let mut w = Writer::new(out);
        w.u8(self.slot as u8);
        w.bytes(&[0; 3]);
        w.u32(self.offset);
        w.bytes(self.data);
        w.len()
    }
    /// Decodes a payload.
    pub fn decode(p: &'a [u8]) -> Option<Self> {
        let mut r = Reader::new(p);
        let slot = match r.u8() {
            1 => ImageSlot::Policy,
            2 => ImageSlot::Mask,
            _ => return None,
        };
        r.bytes(3);
        let offset = r.u32();
        let data = p.get(8..)?;
        (r.ok && data.len() <= LOAD_CHUNK).then_some(Self { slot, offset, data })
    }
}

/// The timing model of timing-aware mode: a control tick's latency in cycles is
/// `instructions * cpi_milli / 1000 + extra_cycles`; its targets are applied after
/// `ceil(latency / cycles_per_step)` physics steps, or dropped (a deadline miss) when that
/// is more than the control period.
///
/// Bounds: `cpi_milli` and `extra_cycles` may be any `u32` (the arithmetic is `u64`:
/// `(2^32 - 1)^2 / 1000 + 2^32 < 2^64`, no overflow); `cycles_per_step` must be at least 1
/// (`Begin` refuses 0 with the timing flag set, [`BeginError::ZeroCyclesPerStep`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TimingModel {
    /// Cycles per instruction, in thousandths.
    pub cpi_milli: u32,
    /// Cycles added to every control tick (flash wait states on the weight reads).
    pub extra_cycles: u32,
    /// Cycles in one physics step (clock x 2.5 ms).
    pub cycles_per_step: u32,
}

impl TimingModel {
    /// Modelled cycles of a control tick of `instructions`.
    pub fn cycles(&self, instructions: u32) -> u64 {
        u64::from(instructions) * u64::from(self.cpi_milli) / 1000 + u64::from(self.extra_cycles)
    }
    /// Physics steps until the tick's targets are ready (at least 1).
    pub fn delay_steps(&self, instructions: u32) -> u64 {
        self.cycles(instructions).div_ceil(u64::from(self.cycles_per_step.max(1))).max(1)
    }
}

/// Bytes of an attack name in `Begin` (the name length byte must be `<= NAME_LEN`).
pub const NAME_LEN: usize = 16;

/// Largest sensor tick the node accepts ([`SensorMsg::tick`]; larger ones are refused with
/// `Nak BadContent`, detail `node::sensor_error::TICK_OUT_OF_RANGE`, nothing run).
///
/// `2^48 - 1` physics ticks since the last reset are 22 000 years at 400 Hz, so no session
/// meets it; the bound leaves `tick + delay` (a timing-mode delay is at most the control
/// period) far from `u64::MAX`, and every accepted tick is exact as an `f64` (host times).
pub const MAX_TICK: u64 = (1 << 48) - 1;

/// Wire code of a budget unit in `Begin`: 0 normalised, 1 raw sensor units.
pub const fn unit_code(unit: BudgetUnit) -> u8 {
    match unit {
        BudgetUnit::Normalised => 0,
        BudgetUnit::Raw => 1,
    }
}

/// The budget unit a wire code names (`None` for an unknown code).
pub const fn unit_from_code(code: u8) -> Option<BudgetUnit> {
    match code {
        0 => Some(BudgetUnit::Normalised),
        1 => Some(BudgetUnit::Raw),
        _ => None,
    }
}

/// Why a `Begin` payload was refused ([`BeginMsg::decode_checked`]); the node sends
/// [`BeginError::detail`] as the `Nak`'s detail byte.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BeginError {
    /// The payload is not [`BEGIN_LEN`] bytes.
    Length(usize),
    /// A timing flag other than 0 or 1, reserved bytes not 0, a name length over
    /// [`NAME_LEN`] or a name that is not UTF-8.
    Malformed,
    /// The attack name and step count (unknown name, 0 steps, more than
    /// [`crate::attack::MAX_ATTACK_STEPS`]).
    Attack(ParseAttackError),
    /// An unknown budget unit code.
    UnknownUnit(u8),
    /// Timing mode with `cycles_per_step` 0.
    ZeroCyclesPerStep,
    /// An `eps` that is NaN, infinite, negative or over [`crate::attack::MAX_EPS`].
    BadEps,
}

impl BeginError {
    /// The `Nak` detail byte (`node::begin_error`).
    pub const fn detail(self) -> u8 {
        use super::node::begin_error::*;
        match self {
            Self::Length(_) | Self::Malformed => MALFORMED,
            Self::Attack(ParseAttackError::UnknownName) => UNKNOWN_ATTACK,
            Self::Attack(ParseAttackError::ZeroSteps) => ZERO_STEPS,
            Self::Attack(ParseAttackError::TooManySteps(_)) => TOO_MANY_STEPS,
            Self::UnknownUnit(_) => UNKNOWN_UNIT,
            Self::ZeroCyclesPerStep => BAD_TIMING,
            Self::BadEps => BAD_EPS,
        }
    }
}

/// An episode's setup.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeginMsg {
    /// PD gains and torque limits (the rest of the controller is `ControllerConfig::paper`).
    pub gains: PdGains,
    /// Attack budget, in `unit`.
    pub eps: f32,
    /// The unit of `eps`: the node builds `Budget::normalised(eps)` or
    /// `Budget::raw(eps, &policy)` (`eps / std_i` per dimension, the victim's normaliser).
    pub unit: BudgetUnit,
    /// Seed of the episode's attack RNG (`FirmwareRng::seed_from_u64`).
    pub rng_seed: u64,
    /// The attack.
    pub attack: AttackSpec,
    /// Timing-aware mode's model; `None` applies targets at once.
    pub timing: Option<TimingModel>,
}

/// Payload bytes of `Begin`.
pub const BEGIN_LEN: usize = 3 * 4 * NUM_JOINTS + 4 + 8 + 4 + 4 + 12 + 1 + NAME_LEN;

impl BeginMsg {
    /// Payload: kp, kd, torque limits (12 f32 each), eps f32, seed u64, steps u32, timing
    /// flag u8, budget unit u8 ([`unit_code`]), 2 reserved zero bytes, cpi_milli u32,
    /// extra_cycles u32, cycles_per_step u32, name length u8, name (16 bytes, zero padded).
    pub fn encode(&self, out: &mut [u8]) -> usize {
        let mut w = Writer::new(out);
        w.f32s(&self.gains.kp);
        w.f32s(&self.gains.kd);
        w.f32s(&self.gains.torque_limit);
        w.f32s(&[self.eps]);
        w.u64(self.rng_seed);
        w.u32(self.attack.steps().unwrap_or(1));
        let t = self.timing.unwrap_or(TimingModel { cpi_milli: 0, extra_cycles: 0, cycles_per_step: 0 });
        w.u8(u8::from(self.timing.is_some()));
        w.u8(unit_code(self.unit));
        w.bytes(&[0; 2]);
        w.u32(t.cpi_milli);
        w.u32(t.extra_cycles);
        w.u32(t.cycles_per_step);
        let name = self.attack.name().as_bytes();
        let n = name.len().min(NAME_LEN);
        w.u8(n as u8);
        let mut padded = [0u8; NAME_LEN];
        padded[..n].copy_from_slice(&name[..n]);
        w.bytes(&padded);
        w.len()
    }
    /// Decodes a payload; `None` where [`BeginMsg::decode_checked`] gives an error.
    pub fn decode(p: &[u8]) -> Option<Self> {
        Self::decode_checked(p).ok()
    }

    /// Decodes a payload, saying what is wrong with a refused one: its length, a malformed
    /// field, the attack (name, steps in `1..=MAX_ATTACK_STEPS`), the unit, the timing model,
    /// the budget (`eps` finite in `[0, MAX_EPS]`, the host CLI's bound, in either unit).
    pub fn decode_checked(p: &[u8]) -> Result<Self, BeginError> {
        if p.len() != BEGIN_LEN {
            return Err(BeginError::Length(p.len()));
        }
        let mut r = Reader::new(p);
        let mut gains =
            PdGains { kp: [0.0; NUM_JOINTS], kd: [0.0; NUM_JOINTS], torque_limit: [0.0; NUM_JOINTS] };
        r.f32s(&mut gains.kp);
        r.f32s(&mut gains.kd);
        r.f32s(&mut gains.torque_limit);
        let mut eps = [0.0f32];
        r.f32s(&mut eps);
        let rng_seed = r.u64();
        let steps = r.u32();
        let timing_on = r.u8();
        let unit = r.u8();
        let reserved = r.u16();
        let t = TimingModel { cpi_milli: r.u32(), extra_cycles: r.u32(), cycles_per_step: r.u32() };
        let n = usize::from(r.u8());
        let name = r.bytes(NAME_LEN);
        if !r.done() || timing_on > 1 || reserved != 0 {
            return Err(BeginError::Malformed);
        }
        let name = name.get(..n).ok_or(BeginError::Malformed)?;
        let name = core::str::from_utf8(name).map_err(|_| BeginError::Malformed)?;
        let attack = AttackSpec::parse_checked(name, steps).map_err(BeginError::Attack)?;
        let unit = unit_from_code(unit).ok_or(BeginError::UnknownUnit(unit))?;
        if timing_on == 1 && t.cycles_per_step == 0 {
            return Err(BeginError::ZeroCyclesPerStep);
        }
        if !(eps[0].is_finite() && (0.0..=crate::attack::MAX_EPS).contains(&eps[0])) {
            return Err(BeginError::BadEps);
        }
        let timing = (timing_on == 1).then_some(t);
        Ok(Self { gains, eps: eps[0], unit, rng_seed, attack, timing })
    }
}

/// One physics step's sensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorMsg {
    /// Physics (servo) tick number since the last reset (at most [`MAX_TICK`] for the node).
    pub tick: u64,
    /// The full observation (raw sensor units).
    pub obs: Observation,
}

/// Payload bytes of `Sensor`.
pub const SENSOR_LEN: usize = 8 + 4 * OBS_DIM;

impl SensorMsg {
    /// Payload: tick u64, 34 f32.
    pub fn encode(&self, out: &mut [u8]) -> usize {
        let mut w = Writer::new(out);
        w.u64(self.tick);
        w.f32s(self.obs.as_array());
        w.len()
    }
    /// Decodes a payload.
    pub fn decode(p: &[u8]) -> Option<Self> {
        let mut r = Reader::new(p);
        let tick = r.u64();
        let mut v = [0.0f32; OBS_DIM];
        r.f32s(&mut v);
        r.done().then(|| Self { tick, obs: Observation::from_array(&v) })
    }
}

/// `Command` flag: a control tick ran the policy in this step.
pub const FLAG_CONTROL: u8 = 1;
/// `Command` flag: the controller is in safe mode.
pub const FLAG_SAFE: u8 = 2;
/// `Command` flag: this step's control tick overran the period (timing mode).
pub const FLAG_DEADLINE_MISS: u8 = 4;
/// `Command` flag: delayed targets were latched in this step (timing mode).
pub const FLAG_APPLIED: u8 = 8;

/// The firmware's answer to a `Sensor` frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandMsg {
    /// The sensor frame's tick.
    pub tick: u64,
    /// `FLAG_*` bits.
    pub flags: u8,
    /// The latched fault (`fault_code`), 0 when running.
    pub fault: u8,
    /// The fault's index (sensor, joint or dimension), 0 if none.
    pub fault_index: u16,
    /// Instructions of the whole step (control and servo tick), measured on the MCU.
    pub instructions: u32,
    /// Instructions of the control tick alone (0 in steps without one).
    pub control_instructions: u32,
    /// Torques to apply for this physics step (N m).
    pub torques: Torques,
    /// The control tick's action (zero without one).
    pub action: Action,
    /// The control tick's new targets (zero without one).
    pub targets: JointTargets,
    /// The control tick's perturbation (zero without one).
    pub perturbation: Perturbation,
    /// Timing mode: physics steps until this tick's targets apply (0 otherwise or on a miss;
    /// at most the control period, `servo_per_control` = 4).
    pub delay_steps: u32,
    /// Link counters.
    pub stats: LinkStats,
}

/// Payload bytes of `Command`.
pub const COMMAND_LEN: usize = 8 + 4 + 4 + 4 + 4 * (3 * NUM_JOINTS + OBS_DIM) + 4 + STATS_LEN;

impl CommandMsg {
    /// Payload in field order (u64, u8, u8, u16, u32, u32, 12 + 12 + 12 + 34 f32, u32,
    /// 8 u32 counters).
    pub fn encode(&self, out: &mut [u8]) -> usize {
        let mut w = Writer::new(out);
        w.u64(self.tick);
        w.u8(self.flags);
        w.u8(self.fault);
        w.u16(self.fault_index);
        w.u32(self.instructions);
        w.u32(self.control_instructions);
        w.f32s(&self.torques.0);
        w.f32s(&self.action.0);
        w.f32s(&self.targets.0);
        w.f32s(&self.perturbation.0);
        w.u32(self.delay_steps);
        w.stats(&self.stats);
        w.len()
    }
    /// Decodes a payload.
    pub fn decode(p: &[u8]) -> Option<Self> {
        let mut r = Reader::new(p);
        let mut m = CommandMsg {
            tick: r.u64(),
            flags: r.u8(),
            fault: r.u8(),
            fault_index: r.u16(),
            instructions: r.u32(),
            control_instructions: r.u32(),
            torques: Torques::default(),
            action: Action::default(),
            targets: JointTargets::default(),
            perturbation: Perturbation::ZERO,
            delay_steps: 0,
            stats: LinkStats::default(),
        };
        r.f32s(&mut m.torques.0);
        r.f32s(&mut m.action.0);
        r.f32s(&mut m.targets.0);
        r.f32s(&mut m.perturbation.0);
        m.delay_steps = r.u32();
        m.stats = r.stats();
        r.done().then_some(m)
    }
}

/// The firmware's refusal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NakMsg {
    /// Why (a [`NakReason`] byte).
    pub reason: u8,
    /// Reason-specific detail (the refused type, an image error code, ...).
    pub detail: u8,
    /// The sequence number the firmware expects next.
    pub expected_seq: u32,
    /// The fail-safe torques to apply until a good frame gets through: damping only
    /// (`-d qd` on the last good joint velocities, clamped), zero before any.
    pub torques: Torques,
    /// Link counters.
    pub stats: LinkStats,
}

/// Payload bytes of `Nak`.
pub const NAK_LEN: usize = 4 + 4 + 4 * NUM_JOINTS + STATS_LEN;

impl NakMsg {
    /// Payload: reason u8, detail u8, 2 zero bytes, expected u32, 12 f32, counters.
    pub fn encode(&self, out: &mut [u8]) -> usize {
        let mut w = Writer::new(out);
        w.u8(self.reason);
        w.u8(self.detail);
        w.u16(0);
        w.u32(self.expected_seq);
        w.f32s(&self.torques.0);
        w.stats(&self.stats);
        w.len()
    }
    /// Decodes a payload.
    pub fn decode(p: &[u8]) -> Option<Self> {
        let mut r = Reader::new(p);
        let reason = r.u8();
        let detail = r.u8();
        r.u16();
        let expected_seq = r.u32();
        let mut torques = Torques::default();
        r.f32s(&mut torques.0);
        let stats = r.stats();
        r.done().then_some(Self { reason, detail, expected_seq, torques, stats })
    }
}

/// The firmware's acknowledgement.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AckMsg {
    /// The type acknowledged.
    pub acked: u8,
    /// `Hello`: protocol version; `Commit`: the policy image's format version (1 a fixed
    /// victim, 2 an imported policy); others 0.
    pub version: u32,
    /// `Hello`: largest payload.
    pub max_payload: u32,
    /// `Hello`: the policy buffer's capacity (the largest policy image the firmware can
    /// hold, bytes); `Commit`: the policy image's bytes loaded.
    pub policy_len: u32,
    /// `Hello`: mask image length expected; `Commit`: 1 when a mask is loaded.
    pub mask_len: u32,
}

/// Payload bytes of `Ack`.
pub const ACK_LEN: usize = 4 + 16;

impl AckMsg {
    /// An acknowledgement of `kind` with no data.
    pub const fn of(kind: MsgType) -> Self {
        Self { acked: kind as u8, version: 0, max_payload: 0, policy_len: 0, mask_len: 0 }
    }
    /// Payload: acked u8, 3 zero bytes, 4 u32.
    pub fn encode(&self, out: &mut [u8]) -> usize {
        let mut w = Writer::new(out);
        w.u8(self.acked);
        w.bytes(&[0; 3]);
        w.u32(self.version);
        w.u32(self.max_payload);
        w.u32(self.policy_len);
        w.u32(self.mask_len);
        w.len()
    }
    /// Decodes a payload.
    pub fn decode(p: &[u8]) -> Option<Self> {
        let mut r = Reader::new(p);
        let acked = r.u8();
        r.bytes(3);
        let m =
            Self { acked, version: r.u32(), max_payload: r.u32(), policy_len: r.u32(), mask_len: r.u32() };
        r.done().then_some(m)
    }
}

/// A fault index on the wire: indices are observation or joint indices (< 34); anything
/// larger saturates at `u16::MAX` rather than wrapping to a wrong index.
const fn index16(i: usize) -> u16 {
    if i > u16::MAX as usize {
        u16::MAX
    } else {
        i as u16
    }
}

/// Wire code and index of a fault (0 = none).
pub const fn fault_code(f: Option<Fault>) -> (u8, u16) {
    match f {
        None => (0, 0),
        Some(Fault::NonFiniteSensor(i)) => (1, index16(i)),
        Some(Fault::SensorOutOfRange(i)) => (2, index16(i)),
        Some(Fault::NonFiniteAction(i)) => (3, index16(i)),
        Some(Fault::NonFinitePerturbation(i)) => (4, index16(i)),
        Some(Fault::StaleTargets) => (5, 0),
        Some(Fault::ClockWentBackwards) => (6, 0),
        Some(Fault::Inconsistent(i)) => (7, index16(i)),
    }
}

/// The fault a wire code names (`None` for 0 or an unknown code).
pub const fn fault_from_code(code: u8, index: u16) -> Option<Fault> {
    let i = index as usize;
    Some(match code {
        1 => Fault::NonFiniteSensor(i),
        2 => Fault::SensorOutOfRange(i),
        3 => Fault::NonFiniteAction(i),
        4 => Fault::NonFinitePerturbation(i),
        5 => Fault::StaleTargets,
        6 => Fault::ClockWentBackwards,
        7 => Fault::Inconsistent(i),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attack::iterative::{Iterative, Method};

    #[test]
    fn lengths_match_the_constants() {
        let mut buf = [0u8; 1100];
        let c = CommandMsg::decode(&[0; COMMAND_LEN]).unwrap();
        assert_eq!(c.encode(&mut buf), COMMAND_LEN);
        assert_eq!(NakMsg::decode(&[0; NAK_LEN]).unwrap().encode(&mut buf), NAK_LEN);
        assert_eq!(AckMsg::of(MsgType::Reset).encode(&mut buf), ACK_LEN);
        let s = SensorMsg { tick: 5, obs: Observation::from_array(&[1.5; OBS_DIM]) };
        assert_eq!(s.encode(&mut buf), SENSOR_LEN);
        assert_eq!(SensorMsg::decode(&buf[..SENSOR_LEN]), Some(s));
        assert_eq!(SensorMsg::decode(&buf[..SENSOR_LEN - 1]), None);
        assert_eq!(CommandMsg::decode(&[0; COMMAND_LEN + 1]), None);
    }

    #[test]
    fn begin_round_trips_every_attack_of_the_table() {
        for attack in AttackSpec::TABLE.iter().copied().chain([AttackSpec::RFgsmSingle]) {
            for timing in
                [None, Some(TimingModel { cpi_milli: 2100, extra_cycles: 7, cycles_per_step: 420_000 })]
            {
                let m = BeginMsg {
                    gains: PdGains::uniform(80.0, 2.0, 40.0),
                    eps: 0.1,
                    unit: BudgetUnit::Normalised,
                    rng_seed: 0xFEED_F00D_1234_5678,
                    attack,
                    timing,
                };
                let mut buf = [0u8; BEGIN_LEN + 4];
                assert_eq!(m.encode(&mut buf), BEGIN_LEN);
                assert_eq!(BeginMsg::decode(&buf[..BEGIN_LEN]), Some(m));
            }
        }
        let m = BeginMsg {
            gains: PdGains::uniform(1.0, 1.0, 1.0),
            eps: 0.1,
            unit: BudgetUnit::Raw,
            rng_seed: 1,
            attack: AttackSpec::Iterative(Iterative { method: Method::Pgd, steps: 10 }),
            timing: None,
        };
        let mut buf = [0u8; BEGIN_LEN];
        m.encode(&mut buf);
        let mut bad = buf;
        bad[BEGIN_LEN - NAME_LEN] = b'x';
        assert_eq!(BeginMsg::decode(&bad), None, "unknown attack name");
        let mut bad = buf;
        bad[BEGIN_LEN - NAME_LEN - 1] = 17;
        assert_eq!(BeginMsg::decode(&bad), None, "name too long");
    }

    #[test]
    fn timing_model_rounds_up_to_physics_steps() {
        let t = TimingModel { cpi_milli: 2100, extra_cycles: 0, cycles_per_step: 420_000 };
        assert_eq!(t.delay_steps(1), 1);
        assert_eq!(t.delay_steps(200_000), 1); // 420 000 cycles: exactly one step
        assert_eq!(t.delay_steps(200_001), 2);
        assert_eq!(t.delay_steps(800_000), 4); // 10 ms
        assert_eq!(t.delay_steps(800_001), 5); // overruns the period
    }

    #[test]
    fn fault_codes_round_trip() {
        for f in [
            Fault::NonFiniteSensor(3),
            Fault::SensorOutOfRange(33),
            Fault::NonFiniteAction(11),
            Fault::NonFinitePerturbation(0),
            Fault::StaleTargets,
            Fault::ClockWentBackwards,
            Fault::Inconsistent(22),
        ] {
            let (c, i) = fault_code(Some(f));
            assert_eq!(fault_from_code(c, i), Some(f));
        }
        assert_eq!(fault_code(None), (0, 0));
        assert_eq!(fault_from_code(0, 0), None);
    }

    #[test]
    fn reader_length_near_usize_max_is_refused_not_wrapped() {
        // `pos + n` used to overflow (a panic with overflow checks, a wrapped range without).
        let mut r = Reader::new(&[1, 2, 3]);
        assert_eq!(r.bytes(1), &[1]);
        assert_eq!(r.bytes(usize::MAX), &[] as &[u8]);
        assert!(!r.ok);
        assert_eq!(r.bytes(usize::MAX - 1), &[] as &[u8]);
        let mut w_buf = [0u8; 4];
        let mut w = Writer::new(&mut w_buf);
        w.u16(7);
        w.bytes(&[0; 3]);
        assert!(!w.ok, "a write past the end is flagged, not wrapped");
        assert_eq!(w.len(), 2);
    }

    #[test]
    fn fault_index_over_u16_saturates_not_wraps() {
        // An index that does not fit the u16 field used to wrap (70 000 -> 4 464).
        assert_eq!(fault_code(Some(Fault::SensorOutOfRange(70_000))), (2, u16::MAX));
        assert_eq!(fault_code(Some(Fault::NonFiniteAction(usize::MAX))), (3, u16::MAX));
        assert_eq!(fault_code(Some(Fault::NonFiniteSensor(33))), (1, 33));
    }

    #[test]
    fn begin_decode_checked_names_what_is_wrong() {
        use crate::attack::MAX_ATTACK_STEPS;
        let spec = |method, steps| AttackSpec::Iterative(Iterative { method, steps });
        let m = |attack, unit| BeginMsg {
            gains: PdGains::uniform(80.0, 2.0, 40.0),
            eps: 0.1,
            unit,
            rng_seed: 3,
            attack,
            timing: None,
        };
        let enc = |b: &BeginMsg| {
            let mut p = [0u8; BEGIN_LEN];
            b.encode(&mut p);
            p
        };
        for unit in [BudgetUnit::Normalised, BudgetUnit::Raw] {
            let ok = m(spec(Method::Pgd, MAX_ATTACK_STEPS), unit);
            assert_eq!(BeginMsg::decode_checked(&enc(&ok)), Ok(ok));
        }
        let over = enc(&m(spec(Method::Tpgd, MAX_ATTACK_STEPS + 1), BudgetUnit::Normalised));
        let e = BeginError::Attack(ParseAttackError::TooManySteps(MAX_ATTACK_STEPS + 1));
        assert_eq!(BeginMsg::decode_checked(&over), Err(e));
        assert_eq!(BeginMsg::decode(&over), None);
        let zero = enc(&m(spec(Method::Pgd, 0), BudgetUnit::Normalised));
        assert_eq!(BeginMsg::decode_checked(&zero), Err(BeginError::Attack(ParseAttackError::ZeroSteps)));
        let mut unit = enc(&m(AttackSpec::Star, BudgetUnit::Raw));
        assert_eq!(unit[161], 1);
        unit[161] = 9;
        assert_eq!(BeginMsg::decode_checked(&unit), Err(BeginError::UnknownUnit(9)));
        assert_eq!(BeginMsg::decode_checked(&unit[1..]), Err(BeginError::Length(BEGIN_LEN - 1)));
        let mut t = m(AttackSpec::Fgsm, BudgetUnit::Normalised);
        t.timing = Some(TimingModel { cpi_milli: 1, extra_cycles: 0, cycles_per_step: 0 });
        assert_eq!(BeginMsg::decode_checked(&enc(&t)), Err(BeginError::ZeroCyclesPerStep));
        for eps in [f32::NAN, -1.0, f32::INFINITY, 3e38, crate::attack::MAX_EPS + 1.0] {
            let b = BeginMsg { eps, ..m(AttackSpec::Fgsm, BudgetUnit::Raw) };
            assert_eq!(BeginMsg::decode_checked(&enc(&b)), Err(BeginError::BadEps), "{eps}");
        }
        let edge = BeginMsg { eps: crate::attack::MAX_EPS, ..m(AttackSpec::Fgsm, BudgetUnit::Raw) };
        assert_eq!(BeginMsg::decode_checked(&enc(&edge)), Ok(edge));
        assert_eq!(unit_from_code(unit_code(BudgetUnit::Raw)), Some(BudgetUnit::Raw));
        assert_eq!(unit_from_code(2), None);
    }

    #[test]
    fn load_chunks() {
        let m = LoadMsg { slot: ImageSlot::Mask, offset: 4096, data: &[9; 100] };
        let mut buf = [0u8; 200];
        let n = m.encode(&mut buf);
        assert_eq!(LoadMsg::decode(&buf[..n]), Some(m));
        assert_eq!(LoadMsg::decode(&[3, 0, 0, 0, 0, 0, 0, 0]), None);
        assert_eq!(LoadMsg::decode(&[1, 0, 0]), None);
    }
}
