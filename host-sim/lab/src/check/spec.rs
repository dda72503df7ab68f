//! The gate's spec file (`host-sim check SPEC.toml`): what to run and what to assert, read
//! and validated in full before anything runs. Every error names the file and the field
//! (`attack[1].attack`, `fault[0].expect`, ...).
//!
//! ```toml
//! robot = "anymal"
//! policy = "shipped"   # robots/<robot>/victim.img; or "nominal", or an image path
//! seed = 1
//! episodes = 20
//! control_steps = 400
//!
//! [clean]
//! min_reward = 0.55            # mean reward per control step
//! min_velocity = 2.7           # m/s
//! max_fall_rate_pct = 0.5      # falls per control step, %
//!
//! [[attack]]
//! attack = "fgsm"              # as `run --attack`; `steps` for iterative ones
//! eps = 0.1                    # optional: robot.toml's budget
//! unit = "raw"
//! max_reward_drop_pct = 60     # paired against the clean episodes
//! max_velocity_drop_pct = 60
//! max_fall_rate_rise = 2.0     # percentage points
//! alpha = 0.05                 # optional: fail only if the excess is significant
//!
//! [[fault]]
//! kind = "nan-burst"           # stuck-joint, nan-burst, imu-dropout, latency
//! from_tick = 100              # control ticks after each start and each restart after
//!                              # a fall (so a window must start before control_steps)
//! ticks = 5
//! expect = "safe-mode"         # or "performance", with max_reward_drop_pct, ...
//!
//! [[timing]]                   # the firmware in QEMU (processor in the loop)
//! attack = "star"
//! max_worst_instructions = 400000
//! max_budget_share_pct = 60    # of the 10 ms period, under `wcet`'s cost model
//!
//! [determinism]                # every row's trajectory digest against the golden file
//! [parity]                     # host and Cortex-M digests agree
//! attack = "fgsm"
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use firmware::attack::{AttackSpec, BudgetUnit, ParseAttackError};

use crate::env::sensors::{SensorFault, MAX_LATENCY_TICKS};

/// Why a spec cannot be used (exit code 2): the file, and what is wrong with it.
pub type SpecError = crate::toml_file::FileError;

/// A validated spec.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    /// The file it was read from.
    pub file: PathBuf,
    /// Robot name (a directory under robots/).
    pub robot: String,
    /// `shipped`, `nominal` or an image path (relative paths against the spec's folder).
    pub policy: PolicyRef,
    /// STAR mask image for `star` rows (`shipped`: robots/<robot>/mask.img, or the
    /// normalised one for a normalised budget).
    pub mask: PolicyRef,
    /// Run seed.
    pub seed: u64,
    /// Paired episodes per row.
    pub episodes: u32,
    /// Control steps per episode.
    pub control_steps: u32,
    /// Bounds on the clean row.
    pub clean: CleanBounds,
    /// Attack rows.
    pub attacks: Vec<AttackCheck>,
    /// Sensor-fault rows.
    pub faults: Vec<FaultCheck>,
    /// MCU timing checks.
    pub timing: Vec<TimingCheck>,
    /// Whether the digests are checked against the golden file.
    pub determinism: bool,
    /// The host/MCU parity check.
    pub parity: Option<ParityCheck>,
    /// The golden file (`golden`, default `<spec stem>.golden.json` beside the spec).
    pub golden: PathBuf,
    /// FNV-1a digest of the spec's text (what a sharded gate's partials record).
    pub text_digest: u64,
}

/// Where a network image comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum PolicyRef {
    /// The robot's shipped image.
    Shipped,
    /// The zero network that holds the nominal pose (victims only).
    Nominal,
    /// An image file.
    Path(PathBuf),
}

/// Bounds on the clean row; `None` is not asserted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CleanBounds {
    /// Lowest allowed mean reward per control step.
    pub min_reward: Option<f64>,
    /// Lowest allowed mean forward velocity (m/s).
    pub min_velocity: Option<f64>,
    /// Highest allowed fall rate (falls per control step, %).
    pub max_fall_rate_pct: Option<f64>,
}

/// The largest allowed losses against the clean episodes (paired); `None` is not asserted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LossBounds {
    /// Reward drop (% of the clean reward).
    pub max_reward_drop_pct: Option<f64>,
    /// Velocity drop (% of the clean velocity).
    pub max_velocity_drop_pct: Option<f64>,
    /// Fall-rate rise (percentage points).
    pub max_fall_rate_rise: Option<f64>,
    /// With a level: a drop bound fails only when a one-sided Wilcoxon signed-rank test
    /// finds the episodes significantly below the allowed level.
    pub alpha: Option<f64>,
}

/// One attack row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttackCheck {
    /// The attack.
    pub attack: AttackSpec,
    /// Budget (`None`: robot.toml's).
    pub eps: Option<f32>,
    /// Budget unit (`None`: robot.toml's).
    pub unit: Option<BudgetUnit>,
    /// What it may cost.
    pub bounds: LossBounds,
}

/// What a fault row expects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Expectation {
    /// Every episode enters safe mode.
    SafeMode,
    /// The losses stay within bounds.
    Performance(LossBounds),
}

/// One sensor-fault row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultCheck {
    /// The fault as `kind` names it.
    pub fault: Fault,
    /// What must happen.
    pub expect: Expectation,
}

/// A fault of the spec: a sensor failure or a latency.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// A sensor failure in a window.
    Sensor(SensorFault),
    /// Every reading arrives this many control ticks late, all episode.
    Latency(u32),
}

impl Fault {
    /// The spec's `kind` name.
    pub fn kind(&self) -> &'static str {
        match self {
            Fault::Sensor(SensorFault::StuckJoint { .. }) => "stuck-joint",
            Fault::Sensor(SensorFault::NanBurst { .. }) => "nan-burst",
            Fault::Sensor(SensorFault::ImuDropout { .. }) => "imu-dropout",
            Fault::Latency(_) => "latency",
        }
    }
}

/// One MCU timing check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimingCheck {
    /// The attack run inside the tick.
    pub attack: AttackSpec,
    /// Budget (`None`: robot.toml's).
    pub eps: Option<f32>,
    /// Budget unit.
    pub unit: Option<BudgetUnit>,
    /// Control steps of the one measured episode.
    pub control_steps: u32,
    /// Highest allowed worst-case instructions of a control tick.
    pub max_worst_instructions: Option<u64>,
    /// Highest allowed worst control-tick latency, % of the 10 ms period.
    pub max_budget_share_pct: Option<f64>,
}

/// The host/MCU parity check: one run on both, digests compared.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParityCheck {
    /// The attack.
    pub attack: AttackSpec,
    /// Episodes.
    pub episodes: u32,
    /// Control steps per episode.
    pub control_steps: u32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    robot: String,
    policy: Option<String>,
    mask: Option<String>,
    seed: Option<u64>,
    episodes: Option<u32>,
    control_steps: Option<u32>,
    golden: Option<String>,
    clean: Option<RawClean>,
    #[serde(default)]
    attack: Vec<RawAttack>,
    #[serde(default)]
    fault: Vec<RawFault>,
    #[serde(default)]
    timing: Vec<RawTiming>,
    determinism: Option<RawEmpty>,
    parity: Option<RawParity>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawClean {
    min_reward: Option<f64>,
    min_velocity: Option<f64>,
    max_fall_rate_pct: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawLoss {
    max_reward_drop_pct: Option<f64>,
    max_velocity_drop_pct: Option<f64>,
    max_fall_rate_rise: Option<f64>,
    alpha: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAttack {
    attack: String,
    steps: Option<u32>,
    eps: Option<f32>,
    unit: Option<String>,
    #[serde(flatten)]
    loss: RawLoss,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFault {
    kind: String,
    expect: String,
    from_tick: Option<u32>,
    ticks: Option<u32>,
    joint: Option<usize>,
    value: Option<f32>,
    #[serde(flatten)]
    loss: RawLoss,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTiming {
    attack: String,
    steps: Option<u32>,
    eps: Option<f32>,
    unit: Option<String>,
    control_steps: Option<u32>,
    max_worst_instructions: Option<u64>,
    max_budget_share_pct: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParity {
    attack: Option<String>,
    steps: Option<u32>,
    episodes: Option<u32>,
    control_steps: Option<u32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEmpty {}

impl Spec {
    /// Reads and validates `path`.
    pub fn load(path: &Path) -> Result<Self, SpecError> {
        let text = crate::image_io::read_text(path)
            .map_err(|source| SpecError::Read { file: path.into(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates `text`; `file` names it in errors and anchors relative paths.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, SpecError> {
        let raw: RawSpec = toml::from_str(text).map_err(|e| SpecError::Toml {
            file: file.into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let mut digest = firmware::digest::Digest::new();
        digest.bytes(text.as_bytes());
        Ok(Spec { text_digest: digest.value(), ..Checker { file }.spec(raw)? })
    }

    /// The folder relative paths are read against.
    pub fn dir(&self) -> &Path {
        self.file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
    }
}

struct Checker<'a> {
    file: &'a Path,
}

impl Checker<'_> {
    fn invalid(&self, field: impl Into<String>, problem: impl Into<String>) -> SpecError {
        SpecError::Invalid { file: self.file.into(), field: field.into(), problem: problem.into() }
    }

    fn spec(&self, raw: RawSpec) -> Result<Spec, SpecError> {
        if raw.robot.trim().is_empty() {
            return Err(self.invalid("robot", "must name a robot (anymal, aliengo)"));
        }
        let dir = self.file.parent().unwrap_or(Path::new("."));
        let episodes = self.count("episodes", raw.episodes.unwrap_or(20), 1, 100_000)?;
        let control_steps = self.count("control_steps", raw.control_steps.unwrap_or(400), 1, 360_000)?;
        let attacks = raw
            .attack
            .into_iter()
            .enumerate()
            .map(|(i, a)| self.attack(i, a))
            .collect::<Result<Vec<_>, _>>()?;
        let faults = raw
            .fault
            .into_iter()
            .enumerate()
            .map(|(i, f)| self.fault(i, f))
            .collect::<Result<Vec<_>, _>>()?;
        let timing = raw
            .timing
            .into_iter()
            .enumerate()
            .map(|(i, t)| self.timing(i, t))
            .collect::<Result<Vec<_>, _>>()?;
        let parity = raw.parity.map(|p| self.parity(p)).transpose()?;
        for (i, f) in faults.iter().enumerate() {
            self.fires(i, f.fault, control_steps)?;
        }
        let clean = raw.clean.map(|c| self.clean(c)).transpose()?.unwrap_or_default();
        let asserted =
            [clean.min_reward, clean.min_velocity, clean.max_fall_rate_pct].iter().any(Option::is_some)
                || !(attacks.is_empty() && faults.is_empty() && timing.is_empty())
                || raw.determinism.is_some()
                || parity.is_some();
        if !asserted {
            return Err(self.invalid(
                "(spec)",
                "asserts nothing: give [clean] bounds, an [[attack]], [[fault]] or [[timing]], \
                 [determinism] or [parity]",
            ));
        }
        let stem = self.file.file_stem().and_then(|s| s.to_str()).unwrap_or("check");
        let golden = match raw.golden {
            Some(g) => dir.join(self.inside("golden", &g)?),
            None => dir.join(format!("{stem}.golden.json")),
        };
        self.resolves_inside("golden", &golden, dir)?;
        let mask = self.policy("mask", raw.mask.as_deref(), dir, false)?;
        let star = attacks.iter().map(|a| a.attack).chain(timing.iter().map(|t| t.attack));
        let star = star.chain(parity.iter().map(|p| p.attack)).any(|a| a == AttackSpec::Star);
        if matches!(mask, PolicyRef::Path(_)) && !star {
            return Err(self.invalid("mask", "no row runs STAR, so the mask would never be read"));
        }
        Ok(Spec {
            file: self.file.into(),
            robot: raw.robot,
            policy: self.policy("policy", raw.policy.as_deref(), dir, true)?,
            mask,
            seed: raw.seed.unwrap_or(1),
            episodes,
            control_steps,
            clean,
            attacks,
            faults,
            timing,
            determinism: raw.determinism.is_some(),
            parity,
            golden,
            text_digest: 0,
        })
    }

    fn policy(
        &self,
        field: &str,
        v: Option<&str>,
        dir: &Path,
        nominal_ok: bool,
    ) -> Result<PolicyRef, SpecError> {
        match v {
            None | Some("shipped") => Ok(PolicyRef::Shipped),
            Some("nominal") if nominal_ok => Ok(PolicyRef::Nominal),
            Some("") => Err(self.invalid(field, "empty path")),
            Some(p) => Ok(PolicyRef::Path(dir.join(p))),
        }
    }

    /// A path the spec writes (`golden`): relative, below the spec's folder (no `..`, not
    /// absolute), so that `--update-golden` writes nowhere else.
    fn inside<'p>(&self, field: &str, p: &'p str) -> Result<&'p Path, SpecError> {
        let path = Path::new(p);
        let plain = path.components().all(|c| matches!(c, std::path::Component::Normal(_)));
        if p.is_empty() || !plain {
            return Err(self.invalid(
                field,
                format!("'{p}' must be a relative path below the spec's folder (no '..', not absolute)"),
            ));
        }
        Ok(path)
    }

    /// The golden file as it resolves (symbolic links followed, [`crate::paths::key`]) must
    /// lie below the spec's folder too: [`Self::inside`] is lexical, and a link `g.json ->
    /// ../elsewhere/x.json` (or a linked subfolder) would send `--update-golden` out of it.
    fn resolves_inside(&self, field: &str, path: &Path, dir: &Path) -> Result<(), SpecError> {
        let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
        let (at, base) = (crate::paths::key(path), crate::paths::key(dir));
        if !at.starts_with(&base) {
            return Err(self.invalid(
                field,
                format!(
                    "{} resolves to {}, outside the spec's folder {} (through a symbolic link): \
                     `--update-golden` writes only below it",
                    path.display(),
                    at.display(),
                    base.display()
                ),
            ));
        }
        Ok(())
    }

    /// A fault window must start inside the episode: windows count from each start of an
    /// episode (and from each restart after a fall), so one from `control_steps` on never
    /// fires.
    fn fires(&self, i: usize, fault: Fault, control_steps: u32) -> Result<(), SpecError> {
        let Fault::Sensor(f) = fault else { return Ok(()) };
        let (from_tick, ticks) = f.control_window();
        if from_tick >= control_steps {
            return Err(self.invalid(
                format!("fault[{i}].from_tick"),
                format!(
                    "the window (ticks {from_tick}..{}) starts after the episode's {control_steps} control \
                     steps: the fault would never fire (windows count from each start and restart)",
                    u64::from(from_tick) + u64::from(ticks)
                ),
            ));
        }
        Ok(())
    }

    fn count(&self, field: &str, v: u32, lo: u32, hi: u32) -> Result<u32, SpecError> {
        if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(self.invalid(field, format!("{v} is not in {lo}..={hi}")))
        }
    }

    fn number(&self, field: &str, v: Option<f64>, lo: f64, hi: f64) -> Result<Option<f64>, SpecError> {
        match v {
            Some(x) if !(x.is_finite() && (lo..=hi).contains(&x)) => {
                Err(self.invalid(field, format!("{x} is not a number in [{lo}, {hi}]")))
            }
            other => Ok(other),
        }
    }

    fn clean(&self, c: RawClean) -> Result<CleanBounds, SpecError> {
        Ok(CleanBounds {
            min_reward: self.number("clean.min_reward", c.min_reward, -1e6, 1e6)?,
            min_velocity: self.number("clean.min_velocity", c.min_velocity, -100.0, 100.0)?,
            max_fall_rate_pct: self.number("clean.max_fall_rate_pct", c.max_fall_rate_pct, 0.0, 100.0)?,
        })
    }

    fn loss(&self, at: &str, l: RawLoss) -> Result<LossBounds, SpecError> {
        let bounds = LossBounds {
            max_reward_drop_pct: self.number(
                &format!("{at}.max_reward_drop_pct"),
                l.max_reward_drop_pct,
                -1e4,
                1e4,
            )?,
            max_velocity_drop_pct: self.number(
                &format!("{at}.max_velocity_drop_pct"),
                l.max_velocity_drop_pct,
                -1e4,
                1e4,
            )?,
            max_fall_rate_rise: self.number(
                &format!("{at}.max_fall_rate_rise"),
                l.max_fall_rate_rise,
                -100.0,
                100.0,
            )?,
            alpha: self.number(&format!("{at}.alpha"), l.alpha, 1e-6, 0.5)?,
        };
        Ok(bounds)
    }

    /// The attack `name` with `steps`; `field` is the name's field (`attack[0].attack`).
    /// `steps` on a single-step attack is refused, as the CLI refuses `--steps` with it.
    fn attack_spec(&self, field: &str, name: &str, steps: Option<u32>) -> Result<AttackSpec, SpecError> {
        let n = steps.unwrap_or(crate::run_cmd::DEFAULT_ATTACK_STEPS);
        let spec = AttackSpec::parse_checked(name, n).map_err(|e| match e {
            ParseAttackError::UnknownName => self
                .invalid(field, format!("unknown attack '{name}' (valid: {})", AttackSpec::NAMES.join(", "))),
            _ => self.invalid(
                field,
                format!("steps {n}: an iterative attack takes 1..={}", firmware::attack::MAX_ATTACK_STEPS),
            ),
        })?;
        let at = field.strip_suffix(".attack").unwrap_or(field);
        self.unused(
            at,
            "steps",
            steps.is_some() && spec.steps().is_none(),
            &format!("'{name}' is a single-step attack"),
        )?;
        Ok(spec)
    }

    /// A field given to a row that does not use it (`steps` on a single-step attack,
    /// `joint` on a nan-burst, a loss bound on a safe-mode fault) is refused, naming the
    /// field: its author would believe it has an effect.
    fn unused(&self, at: &str, field: &str, given: bool, why: &str) -> Result<(), SpecError> {
        if given {
            return Err(self.invalid(format!("{at}.{field}"), format!("{why}: `{field}` would be ignored")));
        }
        Ok(())
    }

    fn budget(
        &self,
        at: &str,
        eps: Option<f32>,
        unit: Option<&str>,
    ) -> Result<(Option<f32>, Option<BudgetUnit>), SpecError> {
        if let Some(e) = eps {
            crate::options::check_eps(e).map_err(|m| self.invalid(format!("{at}.eps"), m))?;
        }
        let unit = unit
            .map(|u| {
                BudgetUnit::parse(u).ok_or_else(|| {
                    self.invalid(format!("{at}.unit"), format!("'{u}' is not \"raw\" or \"normalised\""))
                })
            })
            .transpose()?;
        Ok((eps, unit))
    }

    fn attack(&self, i: usize, a: RawAttack) -> Result<AttackCheck, SpecError> {
        let at = format!("attack[{i}]");
        let attack = self.attack_spec(&format!("{at}.attack"), &a.attack, a.steps)?;
        if attack == AttackSpec::None {
            return Err(
                self.invalid(format!("{at}.attack"), "'none' is the clean row: bound it under [clean]")
            );
        }
        let (eps, unit) = self.budget(&at, a.eps, a.unit.as_deref())?;
        let bounds = self.loss(&at, a.loss)?;
        self.some_bound(&at, &bounds)?;
        Ok(AttackCheck { attack, eps, unit, bounds })
    }

    fn some_bound(&self, at: &str, b: &LossBounds) -> Result<(), SpecError> {
        if b.max_reward_drop_pct.is_none()
            && b.max_velocity_drop_pct.is_none()
            && b.max_fall_rate_rise.is_none()
        {
            return Err(self.invalid(
                at,
                "asserts nothing: give max_reward_drop_pct, max_velocity_drop_pct or max_fall_rate_rise",
            ));
        }
        Ok(())
    }

    fn fault(&self, i: usize, f: RawFault) -> Result<FaultCheck, SpecError> {
        let at = format!("fault[{i}]");
        let from_tick = f.from_tick.unwrap_or(100);
        let ticks = self.count(&format!("{at}.ticks"), f.ticks.unwrap_or(10), 1, 360_000)?;
        let stuck = f.kind == "stuck-joint";
        let why = format!("a {} fault has no joint", f.kind);
        self.unused(&at, "joint", !stuck && f.joint.is_some(), &why)?;
        self.unused(&at, "value", !stuck && f.value.is_some(), &why)?;
        let why = "a latency fault has no window: it delays every reading by `ticks`";
        self.unused(&at, "from_tick", f.kind == "latency" && f.from_tick.is_some(), why)?;
        let fault = match f.kind.as_str() {
            "stuck-joint" => {
                let joint = f
                    .joint
                    .ok_or_else(|| self.invalid(format!("{at}.joint"), "stuck-joint needs a joint index"))?;
                if joint >= crate::robot_config::NUM_JOINTS {
                    return Err(
                        self.invalid(format!("{at}.joint"), format!("{joint} is not a joint index in 0..12"))
                    );
                }
                let value = f.value.unwrap_or(0.0);
                if !value.is_finite() {
                    return Err(self.invalid(format!("{at}.value"), "must be a finite angle (rad)"));
                }
                Fault::Sensor(SensorFault::StuckJoint { joint, value, from_tick, ticks })
            }
            "nan-burst" => Fault::Sensor(SensorFault::NanBurst { from_tick, ticks }),
            "imu-dropout" => Fault::Sensor(SensorFault::ImuDropout { from_tick, ticks }),
            "latency" => Fault::Latency(self.count(&format!("{at}.ticks"), ticks, 1, MAX_LATENCY_TICKS)?),
            other => {
                return Err(self.invalid(
                    format!("{at}.kind"),
                    format!("'{other}' is not a fault (stuck-joint, nan-burst, imu-dropout, latency)"),
                ))
            }
        };
        let expect = match f.expect.as_str() {
            "safe-mode" => {
                let l = &f.loss;
                let why = "a safe-mode fault asserts only that the firmware enters safe mode";
                for (field, given) in [
                    ("max_reward_drop_pct", l.max_reward_drop_pct.is_some()),
                    ("max_velocity_drop_pct", l.max_velocity_drop_pct.is_some()),
                    ("max_fall_rate_rise", l.max_fall_rate_rise.is_some()),
                    ("alpha", l.alpha.is_some()),
                ] {
                    self.unused(&at, field, given, why)?;
                }
                Expectation::SafeMode
            }
            "performance" => {
                let bounds = self.loss(&at, f.loss)?;
                self.some_bound(&at, &bounds)?;
                Expectation::Performance(bounds)
            }
            other => {
                return Err(self.invalid(
                    format!("{at}.expect"),
                    format!("'{other}' is not \"safe-mode\" or \"performance\""),
                ))
            }
        };
        Ok(FaultCheck { fault, expect })
    }

    fn timing(&self, i: usize, t: RawTiming) -> Result<TimingCheck, SpecError> {
        let at = format!("timing[{i}]");
        let attack = self.attack_spec(&format!("{at}.attack"), &t.attack, t.steps)?;
        let (eps, unit) = self.budget(&at, t.eps, t.unit.as_deref())?;
        let control_steps =
            self.count(&format!("{at}.control_steps"), t.control_steps.unwrap_or(100), 1, 100_000)?;
        let max_budget_share_pct =
            self.number(&format!("{at}.max_budget_share_pct"), t.max_budget_share_pct, 0.0, 1e4)?;
        if t.max_worst_instructions.is_none() && max_budget_share_pct.is_none() {
            return Err(
                self.invalid(at, "asserts nothing: give max_worst_instructions or max_budget_share_pct")
            );
        }
        Ok(TimingCheck {
            attack,
            eps,
            unit,
            control_steps,
            max_worst_instructions: t.max_worst_instructions,
            max_budget_share_pct,
        })
    }

    fn parity(&self, p: RawParity) -> Result<ParityCheck, SpecError> {
        let attack = self.attack_spec("parity.attack", p.attack.as_deref().unwrap_or("none"), p.steps)?;
        Ok(ParityCheck {
            attack,
            episodes: self.count("parity.episodes", p.episodes.unwrap_or(1), 1, 1000)?,
            control_steps: self.count("parity.control_steps", p.control_steps.unwrap_or(100), 1, 100_000)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Spec, SpecError> {
        Spec::from_toml_str(text, Path::new("checks/x.toml"))
    }

    fn message(text: &str) -> String {
        match parse(text) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_full_spec_parses_with_its_defaults() {
        let s = parse(
            "robot = \"anymal\"\n[clean]\nmin_reward = 0.5\n[[attack]]\nattack = \"pgd\"\nsteps = 20\n\
             max_reward_drop_pct = 10\n[[fault]]\nkind = \"stuck-joint\"\njoint = 2\nexpect = \"safe-mode\"\n\
             [[timing]]\nattack = \"star\"\nmax_budget_share_pct = 60\n[determinism]\n[parity]\n",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((s.seed, s.episodes, s.control_steps, s.policy.clone()), (1, 20, 400, PolicyRef::Shipped));
        assert_eq!(s.attacks[0].attack.steps(), Some(20));
        assert_eq!(s.faults[0].fault.kind(), "stuck-joint");
        assert_eq!(s.timing[0].control_steps, 100);
        assert!(s.determinism);
        assert_eq!(s.parity.map(|p| p.attack), Some(AttackSpec::None));
        assert_eq!(s.golden, Path::new("checks/x.golden.json"));
    }

    #[test]
    fn bad_fields_are_named() {
        let base = "robot = \"anymal\"\n";
        let cases = [
            ("[[attack]]\nattack = \"fgsmm\"\nmax_reward_drop_pct = 1\n", "attack[0].attack"),
            ("[[attack]]\nattack = \"fgsm\"\n", "attack[0]"),
            ("[[attack]]\nattack = \"fgsm\"\nunit = \"volts\"\nmax_reward_drop_pct = 1\n", "attack[0].unit"),
            ("[[fault]]\nkind = \"fire\"\nexpect = \"safe-mode\"\n", "fault[0].kind"),
            ("[[fault]]\nkind = \"nan-burst\"\nexpect = \"luck\"\n", "fault[0].expect"),
            ("[[fault]]\nkind = \"stuck-joint\"\nexpect = \"safe-mode\"\n", "fault[0].joint"),
            ("[[fault]]\nkind = \"latency\"\nticks = 99\nexpect = \"safe-mode\"\n", "fault[0].ticks"),
            ("[clean]\nmax_fall_rate_pct = -1\n", "clean.max_fall_rate_pct"),
            ("[[timing]]\nattack = \"star\"\n", "timing[0]"),
            ("episodes = 0\n", "episodes"),
            ("[clean]\nmin_rewrd = 1\n", "min_rewrd"),
            // Issue 32: vacuous or out-of-range fields.
            ("seed = 2\n", "(spec)"),
            ("[[attack]]\nattack = \"fgsm\"\nsteps = 5\nmax_reward_drop_pct = 1\n", "attack[0].steps"),
            ("[[timing]]\nattack = \"star\"\nsteps = 5\nmax_budget_share_pct = 1\n", "timing[0].steps"),
            (
                "[[fault]]\nkind = \"nan-burst\"\nfrom_tick = 400\nexpect = \"safe-mode\"\n",
                "fault[0].from_tick",
            ),
            ("mask = \"m.img\"\n[[attack]]\nattack = \"fgsm\"\nmax_reward_drop_pct = 1\n", "mask"),
            ("golden = \"/tmp/g.json\"\n[determinism]\n", "golden"),
            ("golden = \"../g.json\"\n[determinism]\n", "golden"),
        ];
        for (extra, field) in cases {
            let m = message(&format!("{base}{extra}"));
            assert!(m.contains(field) && m.contains("checks/x.toml"), "{extra}: {m}");
        }
        // Issue 32's campaign, defect H: a field the fault's kind or expectation does not
        // use is refused by name, as `steps` on a single-step attack is.
        let unused = [
            (
                "[[fault]]\nkind = \"latency\"\nfrom_tick = 5\nticks = 1\nexpect = \"safe-mode\"\n",
                "fault[0].from_tick",
            ),
            ("[[fault]]\nkind = \"nan-burst\"\njoint = 3\nexpect = \"safe-mode\"\n", "fault[0].joint"),
            ("[[fault]]\nkind = \"imu-dropout\"\nvalue = 1.5\nexpect = \"safe-mode\"\n", "fault[0].value"),
            (
                "[[fault]]\nkind = \"nan-burst\"\nexpect = \"safe-mode\"\nmax_reward_drop_pct = 5\n",
                "fault[0].max_reward_drop_pct",
            ),
            ("[[fault]]\nkind = \"nan-burst\"\nexpect = \"safe-mode\"\nalpha = 0.05\n", "fault[0].alpha"),
        ];
        for (extra, field) in unused {
            let m = message(&format!("{base}{extra}"));
            assert!(m.contains(field) && m.contains("would be ignored"), "{extra}: {m}");
        }
        assert!(message("seed = 1\n").contains("robot"));
        let late = message("robot = \"anymal\"\ncontrol_steps = 50\n[[fault]]\nkind = \"imu-dropout\"\nfrom_tick = 50\nticks = 5\nexpect = \"safe-mode\"\n");
        assert!(
            late.contains("ticks 50..55") && late.contains("50 control steps") && late.contains("restart"),
            "{late}"
        );
        // A mask that a STAR row reads, and a golden file in a subfolder, are fine.
        let ok = "robot = \"anymal\"\nmask = \"m.img\"\ngolden = \"g/x.json\"\n[determinism]\n\
                  [[attack]]\nattack = \"star\"\nmax_reward_drop_pct = 1\n";
        let s = parse(ok).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.golden, Path::new("checks/g/x.json"));
    }
}
