//! `robot.toml`: the per-robot settings beside each URDF (joint order, nominal pose, servo
//! gains, torque limits, foot links, attack budget, ground friction, the motor model).
//!
//! Loading never panics: a missing field, a value of the wrong type, a number out of range
//! or a name the URDF does not have is a [`ConfigError`] naming the file and the field.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use firmware::attack::{BudgetSpec, BudgetUnit};
use firmware::monitor::{MonitorAction, MonitorConfig};

use crate::env::sensors::{SensorModel, SensorNoise, MAX_LATENCY_TICKS};
use crate::sim::actuator::{ActuatorModel, Actuators, DcMotor};
use crate::sim::urdf::{JointKind, Urdf};
pub use crate::toml_file::FileError;

/// Number of actuated joints of a quadruped (3 per leg) and of legs: the firmware's.
pub use firmware::obs::{NUM_JOINTS, NUM_LEGS};

/// A validated `robot.toml`.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotConfig {
    /// Robot name (`name`).
    pub name: String,
    /// The file this configuration was read from (for error messages).
    pub source: PathBuf,
    /// URDF file name, relative to the robot directory (`urdf`).
    pub urdf: PathBuf,
    /// Leg names in leg order (`legs`).
    pub legs: [String; NUM_LEGS],
    /// The 12 actuated joint names in observation/action order (`joints`).
    pub joints: [String; NUM_JOINTS],
    /// The link whose pose and velocity the observation reports (`base_link`).
    pub base_link: String,
    /// One link per leg, in leg order, whose ground contact is a foot contact (`foot_links`).
    pub foot_links: [String; NUM_LEGS],
    /// Nominal standing joint angles in `joints` order, rad (`nominal.joint_angles`).
    pub nominal_joint_angles: [f32; NUM_JOINTS],
    /// Initial height of the base link frame above the ground, m (`nominal.trunk_height`).
    pub trunk_height: f32,
    /// Joint target = nominal + `action_scale` * action, rad per unit (`control.action_scale`).
    pub action_scale: f32,
    /// Proportional servo gain, N m / rad (`control.kp`).
    pub kp: f32,
    /// Derivative servo gain, N m s / rad (`control.kd`).
    pub kd: f32,
    /// Actuator torque limits in `joints` order, N m (`control.torque_limits`).
    pub torque_limits: [f32; NUM_JOINTS],
    /// The default L-infinity budget of the adversarial observation perturbation:
    /// `attack.eps` in `attack.eps_unit` (`"raw"`, the default, or `"normalised"`).
    pub attack_budget: BudgetSpec,
    /// Coulomb friction coefficient of ground and robot colliders (`ground.friction`).
    pub ground_friction: f32,
    /// The motor model the plant applies (`[actuator]`; `ideal` when the table is absent).
    pub actuators: Actuators,
    /// What the controller reads of the plant's state (`[sensors]`; ideal when absent).
    pub sensors: SensorModel,
    /// The firmware's sensor-consistency monitor on the control tick (`[monitor]`; off, with
    /// the firmware's default tolerances, when absent).
    pub monitor: MonitorConfig,
    /// Factor on the root (trunk) body's mass and inertia, 1 as read from `robot.toml`: the
    /// plant check (`host-sim plant`) moves it by +-20% as a proxy for model error.
    pub trunk_mass_scale: f32,
}

/// Why a `robot.toml` could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read or parsed, or a field has a value out of its allowed range.
    #[error(transparent)]
    File(#[from] FileError),
    /// The URDF the configuration names could not be read.
    #[error("{file}: field `urdf`: {source}")]
    Urdf {
        /// The configuration file.
        file: PathBuf,
        /// The URDF error.
        source: crate::sim::urdf::UrdfError,
    },
}

/// The file layout, as serde reads it (before validation).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    name: String,
    urdf: String,
    legs: Vec<String>,
    joints: Vec<String>,
    base_link: String,
    foot_links: Vec<String>,
    nominal: RawNominal,
    control: RawControl,
    attack: RawAttack,
    ground: RawGround,
    actuator: Option<RawActuator>,
    sensors: Option<RawSensors>,
    monitor: Option<RawMonitor>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMonitor {
    action: Option<String>,
    max_gap_ticks: Option<u32>,
    joint_vel_tol: Option<f32>,
    up_norm_tol: Option<f32>,
    ang_vel_tol: Option<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensors {
    latency_ticks: Option<u32>,
    noise_std: Option<RawNoise>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawNoise {
    height: Option<f32>,
    up_axis: Option<f32>,
    joint_pos: Option<f32>,
    lin_vel: Option<f32>,
    ang_vel: Option<f32>,
    joint_vel: Option<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawActuator {
    model: String,
    dc_motor: Option<RawDcMotor>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDcMotor {
    saturation_torque: Vec<f32>,
    effort_limit: Vec<f32>,
    velocity_limit: Vec<f32>,
    armature: Vec<f32>,
    viscous_friction: Vec<f32>,
    coulomb_friction: Vec<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNominal {
    joint_angles: Vec<f32>,
    trunk_height: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawControl {
    action_scale: f32,
    kp: f32,
    kd: f32,
    torque_limits: Vec<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAttack {
    eps: f32,
    eps_unit: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGround {
    friction: f32,
}

/// A file holding only a `[sensors]` table (`--sensors FILE`), the schema of robot.toml's.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensorsFile {
    sensors: RawSensors,
}

/// Reads a sensor model from `path`: a TOML file with a `[sensors]` table as in
/// `robot.toml` (`latency_ticks`, `[sensors.noise_std]`), for `--sensors FILE`.
pub fn load_sensors(path: &Path) -> Result<SensorModel, ConfigError> {
    let text = crate::image_io::read_text(path)
        .map_err(|source| FileError::Read { file: path.to_path_buf(), source })?;
    let raw: RawSensorsFile = toml::from_str(&text).map_err(|e| FileError::Toml {
        file: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })?;
    Validator { file: path }.sensors(raw.sensors)
}

impl RobotConfig {
    /// This configuration with the controller reading the plant through `sensors`
    /// (`--sensors FILE`).
    pub fn with_sensors(mut self, sensors: SensorModel) -> Self {
        self.sensors = sensors;
        self
    }

    /// This configuration with the plant's motor model set to `model` (`--actuator`): an
    /// error naming the file when `dc-motor` is asked of a file without its table.
    pub fn with_actuator_model(mut self, model: ActuatorModel) -> Result<Self, String> {
        if model == ActuatorModel::DcMotor && self.actuators.dc_motor.is_none() {
            return Err(format!(
                "{}: --actuator dc-motor needs an [actuator.dc_motor] table",
                self.source.display()
            ));
        }
        self.actuators.model = model;
        Ok(self)
    }

    /// Reads `path`, validates it, and checks every joint and link name against the URDF
    /// it names (resolved relative to the file's directory).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = crate::image_io::read_text(path)
            .map_err(|source| FileError::Read { file: path.to_path_buf(), source })?;
        let config = Self::from_toml_str(&text, path)?;
        let urdf = Urdf::load(&config.urdf_path())
            .map_err(|source| ConfigError::Urdf { file: path.to_path_buf(), source })?;
        config.check_against_urdf(&urdf)?;
        Ok(config)
    }

    /// Parses and validates TOML text; `source` names the file in errors and is the base of
    /// the relative `urdf` path. Names are not checked against the URDF (see [`Self::load`]).
    pub fn from_toml_str(text: &str, source: &Path) -> Result<Self, ConfigError> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| FileError::Toml {
            file: source.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Validator { file: source }.config(raw)
    }

    /// Directory of the configuration file (the robot directory).
    pub fn robot_dir(&self) -> &Path {
        self.source.parent().unwrap_or(Path::new("."))
    }

    /// The URDF path, resolved against the robot directory.
    pub fn urdf_path(&self) -> PathBuf {
        self.robot_dir().join(&self.urdf)
    }

    /// Checks that every configured joint is a revolute or continuous joint of `urdf`, that
    /// the actuated joints of `urdf` are exactly the configured ones, and that the base and
    /// foot links exist.
    pub fn check_against_urdf(&self, urdf: &Urdf) -> Result<(), ConfigError> {
        for (i, name) in self.joints.iter().enumerate() {
            match urdf.joint(name) {
                Some(j) if j.kind != JointKind::Fixed => {}
                Some(_) => return Err(self.invalid(format!("joints[{i}]"), "is a fixed joint")),
                None => return Err(self.invalid(format!("joints[{i}]"), "unknown joint")),
            }
        }
        let actuated = urdf.joints.iter().filter(|j| j.kind != JointKind::Fixed);
        if let Some(extra) = actuated.clone().find(|j| !self.joints.contains(&j.name)) {
            return Err(self.invalid(
                "joints".into(),
                &format!("URDF joint '{}' is actuated but not listed", extra.name),
            ));
        }
        self.check_link("base_link".into(), &self.base_link, urdf)?;
        for (i, name) in self.foot_links.iter().enumerate() {
            self.check_link(format!("foot_links[{i}]"), name, urdf)?;
        }
        Ok(())
    }

    fn check_link(&self, field: String, name: &str, urdf: &Urdf) -> Result<(), ConfigError> {
        match urdf.link(name) {
            Some(_) => Ok(()),
            None => Err(self.invalid(field, &format!("unknown link '{name}'"))),
        }
    }

    fn invalid(&self, field: String, problem: &str) -> ConfigError {
        FileError::Invalid { file: self.source.clone(), field, problem: problem.to_string() }.into()
    }
}

/// Turns a [`RawConfig`] into a [`RobotConfig`], naming the file and field on failure.
struct Validator<'a> {
    file: &'a Path,
}

impl Validator<'_> {
    fn config(&self, raw: RawConfig) -> Result<RobotConfig, ConfigError> {
        let joints = self.names::<NUM_JOINTS>("joints", raw.joints)?;
        let legs = self.names::<NUM_LEGS>("legs", raw.legs)?;
        let foot_links = self.names::<NUM_LEGS>("foot_links", raw.foot_links)?;
        self.joints_grouped_by_leg(&joints, &legs)?;
        let n = raw.nominal;
        let c = raw.control;
        let nominal_joint_angles = self.numbers("nominal.joint_angles", n.joint_angles, -7.0, 7.0)?;
        let torque_limits = self.numbers("control.torque_limits", c.torque_limits, 1e-3, 1e4)?;
        Ok(RobotConfig {
            name: self.non_empty("name", raw.name)?,
            source: self.file.to_path_buf(),
            urdf: self.inside_robot_dir("urdf", raw.urdf)?,
            legs,
            joints,
            base_link: self.non_empty("base_link", raw.base_link)?,
            foot_links,
            nominal_joint_angles,
            trunk_height: self.number("nominal.trunk_height", n.trunk_height, 0.01, 10.0)?,
            action_scale: self.number("control.action_scale", c.action_scale, 0.0, 10.0)?,
            kp: self.number("control.kp", c.kp, 0.0, 1e5)?,
            kd: self.number("control.kd", c.kd, 0.0, 1e4)?,
            torque_limits,
            attack_budget: self.budget(raw.attack)?,
            ground_friction: self.number("ground.friction", raw.ground.friction, 0.0, 10.0)?,
            actuators: raw.actuator.map(|a| self.actuators(a)).transpose()?.unwrap_or_default(),
            sensors: raw.sensors.map(|s| self.sensors(s)).transpose()?.unwrap_or_default(),
            monitor: raw.monitor.map(|m| self.monitor(m)).transpose()?.unwrap_or_default(),
            trunk_mass_scale: 1.0,
        })
    }

    /// `actuator.model` (`"ideal"` or `"dc-motor"`) and `[actuator.dc_motor]` (required by
    /// `dc-motor`; checked whenever present).
    fn actuators(&self, a: RawActuator) -> Result<Actuators, ConfigError> {
        let model = ActuatorModel::parse(&a.model).ok_or_else(|| {
            self.invalid("actuator.model", format!("'{}' is not \"ideal\" or \"dc-motor\"", a.model))
        })?;
        let dc_motor = a.dc_motor.map(|d| self.dc_motor(d)).transpose()?;
        if model == ActuatorModel::DcMotor && dc_motor.is_none() {
            return Err(self.invalid("actuator.dc_motor", "\"dc-motor\" needs this table".into()));
        }
        Ok(Actuators { model, dc_motor })
    }

    fn dc_motor(&self, d: RawDcMotor) -> Result<DcMotor, ConfigError> {
        let f = "actuator.dc_motor";
        Ok(DcMotor {
            saturation_torque: self.numbers(
                &format!("{f}.saturation_torque"),
                d.saturation_torque,
                1e-3,
                1e4,
            )?,
            effort_limit: self.numbers(&format!("{f}.effort_limit"), d.effort_limit, 1e-3, 1e4)?,
            velocity_limit: self.numbers(&format!("{f}.velocity_limit"), d.velocity_limit, 1e-3, 1e4)?,
            armature: self.numbers(&format!("{f}.armature"), d.armature, 0.0, 100.0)?,
            viscous_friction: self.numbers(&format!("{f}.viscous_friction"), d.viscous_friction, 0.0, 1e3)?,
            coulomb_friction: self.numbers(&format!("{f}.coulomb_friction"), d.coulomb_friction, 0.0, 1e3)?,
        })
    }

    /// `[sensors]`: `latency_ticks` in `0..=MAX_LATENCY_TICKS` and each `noise_std` entry in
    /// `[0, 10]` (its group's unit); absent entries are 0.
    fn sensors(&self, s: RawSensors) -> Result<SensorModel, ConfigError> {
        let latency_ticks = s.latency_ticks.unwrap_or(0);
        if latency_ticks > MAX_LATENCY_TICKS {
            let problem = format!("{latency_ticks} is not a whole number in 0..={MAX_LATENCY_TICKS}");
            return Err(self.invalid("sensors.latency_ticks", problem));
        }
        let n = s.noise_std.unwrap_or_default();
        let std = |name: &str, v: Option<f32>| {
            self.number(&format!("sensors.noise_std.{name}"), v.unwrap_or(0.0), 0.0, 10.0)
        };
        let noise = SensorNoise {
            height: std("height", n.height)?,
            up_axis: std("up_axis", n.up_axis)?,
            joint_pos: std("joint_pos", n.joint_pos)?,
            lin_vel: std("lin_vel", n.lin_vel)?,
            ang_vel: std("ang_vel", n.ang_vel)?,
            joint_vel: std("joint_vel", n.joint_vel)?,
        };
        Ok(SensorModel { noise, latency_ticks, fault: None })
    }

    /// `[monitor]`: `action` (`off`, `flag`, `substitute` or `safe-mode`; default `off`),
    /// `max_gap_ticks` in `1..=400`, and the tolerances (rad/s, unitless, rad/s) in
    /// `[0, 1000]`; absent entries keep the firmware's defaults.
    fn monitor(&self, m: RawMonitor) -> Result<MonitorConfig, ConfigError> {
        let d = MonitorConfig::default();
        let action = match m.action.as_deref() {
            None => d.action,
            Some(name) => MonitorAction::parse(name).ok_or_else(|| {
                self.invalid("monitor.action", format!("'{name}': off, flag, substitute or safe-mode"))
            })?,
        };
        let max_gap_ticks = m.max_gap_ticks.unwrap_or(d.max_gap_ticks);
        if !(1..=400).contains(&max_gap_ticks) {
            return Err(self.invalid("monitor.max_gap_ticks", format!("{max_gap_ticks} is not in 1..=400")));
        }
        let tol = |name: &str, v: Option<f32>, default: f32| {
            self.number(&format!("monitor.{name}"), v.unwrap_or(default), 0.0, 1000.0)
        };
        Ok(MonitorConfig {
            action,
            max_gap_ticks,
            joint_vel_tol: tol("joint_vel_tol", m.joint_vel_tol, d.joint_vel_tol)?,
            up_norm_tol: tol("up_norm_tol", m.up_norm_tol, d.up_norm_tol)?,
            ang_vel_tol: tol("ang_vel_tol", m.ang_vel_tol, d.ang_vel_tol)?,
            ..d
        })
    }

    fn invalid(&self, field: &str, problem: String) -> ConfigError {
        FileError::Invalid { file: self.file.to_path_buf(), field: field.to_string(), problem }.into()
    }

    /// `attack.eps` (in `[0, 100]`) and `attack.eps_unit` (default `raw`).
    fn budget(&self, a: RawAttack) -> Result<BudgetSpec, ConfigError> {
        let eps = self.number("attack.eps", a.eps, 0.0, 100.0)?;
        let unit = match a.eps_unit.as_deref() {
            None => BudgetUnit::Raw,
            Some(name) => BudgetUnit::parse(name).ok_or_else(|| {
                self.invalid("attack.eps_unit", format!("'{name}' is not \"raw\" or \"normalised\""))
            })?,
        };
        Ok(BudgetSpec::new(eps, unit))
    }

    /// A relative path that stays inside the robot directory (no `..`, not absolute).
    fn inside_robot_dir(&self, field: &str, value: String) -> Result<PathBuf, ConfigError> {
        let path = PathBuf::from(self.non_empty(field, value)?);
        let inside = path
            .components()
            .all(|c| matches!(c, std::path::Component::Normal(_) | std::path::Component::CurDir));
        if !inside {
            return Err(
                self.invalid(field, format!("'{}' must be a path inside the robot folder", path.display()))
            );
        }
        Ok(path)
    }

    fn non_empty(&self, field: &str, value: String) -> Result<String, ConfigError> {
        if value.trim().is_empty() {
            return Err(self.invalid(field, "must not be empty".into()));
        }
        Ok(value)
    }

    /// A finite number within `[lo, hi]`.
    fn number(&self, field: &str, v: f32, lo: f32, hi: f32) -> Result<f32, ConfigError> {
        if !v.is_finite() || v < lo || v > hi {
            return Err(self.invalid(field, format!("{v} is not a number in [{lo}, {hi}]")));
        }
        Ok(v)
    }

    /// Exactly `N` finite numbers within `[lo, hi]`.
    fn numbers<const N: usize>(
        &self,
        field: &str,
        values: Vec<f32>,
        lo: f32,
        hi: f32,
    ) -> Result<[f32; N], ConfigError> {
        let len = values.len();
        let array: [f32; N] =
            values.try_into().map_err(|_| self.invalid(field, format!("needs {N} numbers, has {len}")))?;
        for (i, v) in array.iter().enumerate() {
            self.number(&format!("{field}[{i}]"), *v, lo, hi)?;
        }
        Ok(array)
    }

    /// Exactly `N` distinct, non-empty names.
    fn names<const N: usize>(&self, field: &str, values: Vec<String>) -> Result<[String; N], ConfigError> {
        let len = values.len();
        let array: [String; N] =
            values.try_into().map_err(|_| self.invalid(field, format!("needs {N} names, has {len}")))?;
        for (i, name) in array.iter().enumerate() {
            if name.trim().is_empty() {
                return Err(self.invalid(&format!("{field}[{i}]"), "empty name".into()));
            }
            if array[..i].contains(name) {
                return Err(self.invalid(&format!("{field}[{i}]"), format!("'{name}' repeats")));
            }
        }
        Ok(array)
    }

    /// Joint `3 * leg + k` must start with that leg's name, so the order groups by leg.
    fn joints_grouped_by_leg(
        &self,
        joints: &[String; NUM_JOINTS],
        legs: &[String; NUM_LEGS],
    ) -> Result<(), ConfigError> {
        for (i, joint) in joints.iter().enumerate() {
            let leg = &legs[i / 3];
            if !joint.starts_with(leg.as_str()) {
                let problem = format!("'{joint}' is not a joint of leg '{leg}' (legs[{}])", i / 3);
                return Err(self.invalid(&format!("joints[{i}]"), problem));
            }
        }
        Ok(())
    }
}
