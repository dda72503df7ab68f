//! Observation layouts: how an imported policy's network input is built from what the robot
//! senses, its own last action and a constant command.
//!
//! A layout is a list of [`Source`]s, each a group of values with one scale and one offset:
//! `input = scale * (value - offset)`. The shipped victims' 34-value observation is one
//! instance ([`Layout::victim`]); legged_gym's 48-value actor input is another:
//!
//! | source | values | legged_gym (scale) |
//! |---|---|---|
//! | [`SourceKind::LinVel`] | 3 | 2.0 |
//! | [`SourceKind::AngVel`] | 3 | 0.25 |
//! | [`SourceKind::UpAxis`] | 3 | -1.0 (projected gravity is minus the up axis) |
//! | 3 x [`SourceKind::Command`] | 1 each | 2.0, 2.0, 0.25 |
//! | [`SourceKind::JointPosRelative`] | 12 | 1.0 |
//! | [`SourceKind::JointVel`] | 12 | 0.05 |
//! | [`SourceKind::LastAction`] | 12 | 1.0 |
//!
//! Sensed sources map to dimensions of the 34-value [`Observation`]: an attack perturbs
//! sensors, never the policy's own last action or its command (see [`Layout::sensor_of`]).

use crate::action::Action;
use crate::obs::{idx, Observation, NUM_JOINTS, OBS_DIM};
use crate::shaped::MAX_WIDTH;

/// Most sources a layout may list.
pub const MAX_SOURCES: usize = 16;

/// What a source reads. Units are the observation's ([`crate::obs`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SourceKind {
    /// Body height above the ground (1 value, m).
    Height,
    /// World z-axis in the body frame (3 values; (0, 0, 1) upright).
    UpAxis,
    /// Body-frame linear velocity (3 values, m/s).
    LinVel,
    /// Body-frame angular velocity (3 values, rad/s).
    AngVel,
    /// Joint angles (12 values, rad).
    JointPos,
    /// Joint angles minus the nominal pose (the policy's output offset; 12 values, rad).
    JointPosRelative,
    /// Joint velocities (12 values, rad/s).
    JointVel,
    /// The policy's previous action, in network output units (12 values).
    LastAction,
    /// A constant (1 value): one component of a velocity command, in its own units.
    Command(f32),
}

impl SourceKind {
    /// Every kind's name, as layouts in TOML spell them.
    pub const NAMES: [&'static str; 9] = [
        "height",
        "up_axis",
        "lin_vel",
        "ang_vel",
        "joint_pos",
        "joint_pos_relative",
        "joint_vel",
        "last_action",
        "command",
    ];

    /// Values this source contributes.
    pub const fn width(self) -> usize {
        match self {
            Self::Height | Self::Command(_) => 1,
            Self::UpAxis | Self::LinVel | Self::AngVel => 3,
            Self::JointPos | Self::JointPosRelative | Self::JointVel | Self::LastAction => NUM_JOINTS,
        }
    }

    /// The name layouts use ([`SourceKind::NAMES`]).
    pub const fn name(self) -> &'static str {
        Self::NAMES[self.code() as usize]
    }

    /// Parses a name; `command` takes its constant from `value`.
    pub fn parse(name: &str, value: f32) -> Option<Self> {
        let code = Self::NAMES.iter().position(|n| *n == name)?;
        Self::from_code(code as u8, value)
    }

    /// The code images store (the index into [`SourceKind::NAMES`]).
    pub const fn code(self) -> u8 {
        match self {
            Self::Height => 0,
            Self::UpAxis => 1,
            Self::LinVel => 2,
            Self::AngVel => 3,
            Self::JointPos => 4,
            Self::JointPosRelative => 5,
            Self::JointVel => 6,
            Self::LastAction => 7,
            Self::Command(_) => 8,
        }
    }

    /// The constant a command carries (0 for the others).
    pub const fn param(self) -> f32 {
        match self {
            Self::Command(v) => v,
            _ => 0.0,
        }
    }

    /// The kind of a code (with `param` for a command); `None` for an unknown code.
    pub fn from_code(code: u8, param: f32) -> Option<Self> {
        Some(match code {
            0 => Self::Height,
            1 => Self::UpAxis,
            2 => Self::LinVel,
            3 => Self::AngVel,
            4 => Self::JointPos,
            5 => Self::JointPosRelative,
            6 => Self::JointVel,
            7 => Self::LastAction,
            8 => Self::Command(param),
            _ => return None,
        })
    }

    /// The first observation dimension this source reads; `None` when it reads no sensor.
    pub const fn sensor_start(self) -> Option<usize> {
        match self {
            Self::Height => Some(idx::HEIGHT),
            Self::UpAxis => Some(idx::GRAVITY.start),
            Self::LinVel => Some(idx::LIN_VEL.start),
            Self::AngVel => Some(idx::ANG_VEL.start),
            Self::JointPos | Self::JointPosRelative => Some(idx::JOINT_POS.start),
            Self::JointVel => Some(idx::JOINT_VEL.start),
            Self::LastAction | Self::Command(_) => None,
        }
    }
}

/// One group of network inputs: `input = scale * (value - offset)`, value by value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Source {
    /// What is read.
    pub kind: SourceKind,
    /// Multiplies the value after the offset (input units per source unit).
    pub scale: f32,
    /// Subtracted from the value (source units).
    pub offset: f32,
}

impl Source {
    /// `kind` as it is (scale 1, offset 0).
    pub const fn plain(kind: SourceKind) -> Self {
        Self { kind, scale: 1.0, offset: 0.0 }
    }

    const NONE: Source = Source::plain(SourceKind::Height);
}

/// Why a layout, or a call's buffer, is unusable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutError {
    /// No sources, or more than [`MAX_SOURCES`].
    SourceCount(usize),
    /// Source `k`'s scale, offset or command value is NaN or infinite.
    NonFinite(usize),
    /// An input buffer's length is not the layout's width.
    BufferLen,
}

impl core::fmt::Display for LayoutError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::SourceCount(n) => write!(f, "{n} layout sources: 1 to {MAX_SOURCES}"),
            Self::NonFinite(k) => write!(f, "layout source {k}: scale, offset or value is not finite"),
            Self::BufferLen => f.write_str("an input buffer of another width than the layout's"),
        }
    }
}

impl core::error::Error for LayoutError {}

/// A validated layout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    sources: [Source; MAX_SOURCES],
    count: usize,
    width: usize,
}

impl Layout {
    /// Checks `sources`: 1 to [`MAX_SOURCES`] of them, all finite.
    pub fn new(sources: &[Source]) -> Result<Self, LayoutError> {
        if sources.is_empty() || sources.len() > MAX_SOURCES {
            return Err(LayoutError::SourceCount(sources.len()));
        }
        let mut layout = Layout { sources: [Source::NONE; MAX_SOURCES], count: sources.len(), width: 0 };
        for (k, s) in sources.iter().enumerate() {
            if ![s.scale, s.offset, s.kind.param()].iter().all(|v| v.is_finite()) {
                return Err(LayoutError::NonFinite(k));
            }
            layout.sources[k] = *s;
            layout.width += s.kind.width();
        }
        // At most 16 x 12 = 192 values: always within a network's MAX_WIDTH inputs.
        const { assert!(MAX_SOURCES * NUM_JOINTS <= MAX_WIDTH) };
        Ok(layout)
    }

    /// The shipped victims' 34-value observation, in [`crate::obs`]'s order, unscaled.
    pub fn victim() -> Self {
        use SourceKind::*;
        let kinds = [Height, UpAxis, JointPos, LinVel, AngVel, JointVel];
        let mut sources = [Source::NONE; 6];
        for (s, k) in sources.iter_mut().zip(kinds) {
            *s = Source::plain(k);
        }
        // Six finite sources of 34 values: never an error.
        Self::new(&sources).unwrap_or(Self { sources: [Source::NONE; MAX_SOURCES], count: 0, width: 0 })
    }

    /// legged_gym's 48-value actor input (Isaac Lab's velocity tasks' too) with its default
    /// `obs_scales` and `commands_scale`: base linear velocity x2, angular velocity x0.25,
    /// projected gravity (the up axis negated), the command (1 m/s forward, then 0, 0),
    /// joint angles relative to the nominal pose, joint velocities x0.05, the last action.
    pub fn legged_gym() -> Self {
        use SourceKind::*;
        let s = |kind, scale| Source { kind, scale, offset: 0.0 };
        let sources = [
            s(LinVel, 2.0),
            s(AngVel, 0.25),
            s(UpAxis, -1.0),
            s(Command(1.0), 2.0),
            s(Command(0.0), 2.0),
            s(Command(0.0), 0.25),
            s(JointPosRelative, 1.0),
            s(JointVel, 0.05),
            s(LastAction, 1.0),
        ];
        // Nine finite sources of 48 values: never an error.
        Self::new(&sources).unwrap_or(Self { sources: [Source::NONE; MAX_SOURCES], count: 0, width: 0 })
    }

    /// The sources, in input order.
    pub fn sources(&self) -> &[Source] {
        &self.sources[..self.count.min(MAX_SOURCES)]
    }

    /// Number of network inputs.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Writes the network input (before the policy's normaliser) into `out` (the layout's
    /// width): `obs` as sensed, `nominal` the pose relative joint angles are taken from
    /// (rad), `last` the previous action.
    pub fn build(
        &self,
        obs: &Observation,
        nominal: &[f32; NUM_JOINTS],
        last: &Action,
        out: &mut [f32],
    ) -> Result<(), LayoutError> {
        if out.len() != self.width {
            return Err(LayoutError::BufferLen);
        }
        let raw = obs.as_array();
        let mut at = 0usize;
        // `get` throughout (every index is in range for a layout `new` checked): no
        // reachable panic in the control tick (the board's no-panic proof).
        let at_or_0 = |v: &[f32], i: usize| v.get(i).copied().unwrap_or(0.0);
        for s in self.sources() {
            let n = s.kind.width();
            let Some(dst) = at.checked_add(n).and_then(|end| out.get_mut(at..end)) else {
                return Err(LayoutError::BufferLen);
            };
            at += n;
            let value = |j: usize| match s.kind {
                SourceKind::JointPosRelative => at_or_0(raw, idx::JOINT_POS.start + j) - at_or_0(nominal, j),
                SourceKind::LastAction => at_or_0(&last.0, j),
                SourceKind::Command(v) => v,
                kind => at_or_0(raw, kind.sensor_start().unwrap_or(0) + j),
            };
            for (j, d) in dst.iter_mut().enumerate() {
                *d = s.scale * (value(j) - s.offset);
            }
        }
        Ok(())
    }

    /// For network input `k`: the observation dimension it reads and `d input / d obs`
    /// (the source's scale); `None` for a last action, a command, or `k` past the width.
    pub fn sensor_of(&self, k: usize) -> Option<(usize, f32)> {
        let mut at = 0;
        for s in self.sources() {
            let n = s.kind.width();
            if k < at + n {
                return s.kind.sensor_start().map(|start| (start + k - at, s.scale));
            }
            at += n;
        }
        None
    }

    /// Which observation dimensions some input reads (the others the policy never sees).
    pub fn observed(&self) -> [bool; OBS_DIM] {
        let mut seen = [false; OBS_DIM];
        for k in 0..self.width {
            if let Some((j, _)) = self.sensor_of(k) {
                seen[j] = true;
            }
        }
        seen
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs() -> Observation {
        let mut v = [0.0f32; OBS_DIM];
        v.iter_mut().enumerate().for_each(|(i, x)| *x = i as f32 * 0.5 - 3.0);
        Observation::from_array(&v)
    }

    #[test]
    fn the_victim_layout_is_the_observation_itself() {
        let layout = Layout::victim();
        assert_eq!(layout.width(), OBS_DIM);
        let mut x = [0.0f32; OBS_DIM];
        layout.build(&obs(), &[9.0; 12], &Action([7.0; 12]), &mut x).unwrap();
        assert_eq!(&x, obs().as_array());
        for k in 0..OBS_DIM {
            assert_eq!(layout.sensor_of(k), Some((k, 1.0)), "input {k}");
        }
        assert!(layout.observed().iter().all(|o| *o));
    }

    #[test]
    fn legged_gym_layout_scales_offsets_and_reads_action_and_command() {
        use SourceKind::*;
        let s = |kind, scale| Source { kind, scale, offset: 0.0 };
        let layout = Layout::new(&[
            s(LinVel, 2.0),
            s(AngVel, 0.25),
            s(UpAxis, -1.0),
            s(Command(1.5), 2.0),
            s(Command(0.0), 2.0),
            Source { kind: Command(0.5), scale: 0.25, offset: 0.1 },
            s(JointPosRelative, 1.0),
            s(JointVel, 0.05),
            s(LastAction, 1.0),
        ])
        .unwrap();
        assert_eq!(layout.width(), 48);
        let (o, nominal, last) = (obs(), [0.25f32; 12], Action([0.75; 12]));
        let mut x = [0.0f32; 48];
        layout.build(&o, &nominal, &last, &mut x).unwrap();
        let raw = o.as_array();
        assert_eq!(x[0], 2.0 * raw[16]);
        assert_eq!(x[3], 0.25 * raw[19]);
        assert_eq!(x[6], -raw[1]);
        assert_eq!(&x[9..12], &[3.0, 0.0, 0.25 * (0.5 - 0.1)]);
        assert_eq!(x[12], raw[4] - 0.25);
        assert_eq!(x[24], 0.05 * raw[22]);
        assert_eq!(x[36..48], [0.75; 12]);
        assert_eq!(layout.sensor_of(6), Some((1, -1.0)));
        assert_eq!(layout.sensor_of(9), None, "a command is no sensor");
        assert_eq!(layout.sensor_of(40), None, "nor is the last action");
        assert_eq!(layout.sensor_of(48), None);
        assert!(!layout.observed()[0], "legged_gym does not see the body height");
        assert_eq!(layout.build(&o, &nominal, &last, &mut [0.0; 47]), Err(LayoutError::BufferLen));
    }

    #[test]
    fn bad_layouts_are_refused() {
        let height = Source::plain(SourceKind::Height);
        assert_eq!(Layout::new(&[]), Err(LayoutError::SourceCount(0)));
        assert_eq!(Layout::new(&[height; 17]), Err(LayoutError::SourceCount(17)));
        let nan = Source { scale: f32::NAN, ..height };
        assert_eq!(Layout::new(&[height, nan]), Err(LayoutError::NonFinite(1)));
        let inf = Source::plain(SourceKind::Command(f32::INFINITY));
        assert_eq!(Layout::new(&[inf]), Err(LayoutError::NonFinite(0)));
        let wide = [Source::plain(SourceKind::JointVel); 16];
        assert_eq!(Layout::new(&wide).map(|l| l.width()), Ok(192));
        assert!(SourceKind::NAMES.iter().all(|n| SourceKind::parse(n, 0.0).map(|k| k.name()) == Some(*n)));
        assert_eq!(SourceKind::parse("gravity", 0.0), None);
        assert_eq!(SourceKind::from_code(9, 0.0), None);
    }
}
