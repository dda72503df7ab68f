//! The import spec: a TOML file naming, for a `.safetensors` file, the tensors of each layer,
//! the activations, the normaliser, the action map, the observation layout and the robot.
//!
//! ```toml
//! robot = "anymal"
//! weights = "policy.safetensors"        # relative to this file
//!
//! [[layers]]                             # first layer first; PyTorch's Linear [out, in]
//! weight = "actor.0.weight"
//! bias = "actor.0.bias"
//! activation = "elu"                     # identity, relu, leaky_relu, elu, tanh
//! # param = 1.0                          # ELU alpha (1.0) or LeakyReLU slope (0.01)
//!
//! [normaliser]                           # optional: none is mean 0, variance 1
//! mean = "obs_mean"                      # a tensor name, a number, or a list
//! var = "obs_var"
//!
//! [action]                               # target = offset + scale * action (rad)
//! offset = "default_joint_pos"           # optional: the robot's nominal pose
//! scale = 0.5                            # optional: the robot's action scale
//! std = "std"                            # optional: 0 (a deterministic policy)
//!
//! [[layout]]                             # input = scale * (value - offset); or layout = "victim"
//! source = "lin_vel"
//! scale = 2.0
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use firmware::layout::{Layout, Source, SourceKind};
use firmware::shaped::Activation;

use super::ImportError;

/// Values given as a tensor's name, one number for every element, or a list.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Values {
    /// A tensor of the weights file.
    Tensor(String),
    /// One value, repeated.
    Scalar(f32),
    /// The values themselves.
    List(Vec<f32>),
}

/// Where a spec's named tensors come from: the weights file, or an ONNX graph's constants.
pub trait TensorSource {
    /// The values of the tensor `name`, which should hold `n` values for `what`.
    fn values_of(&self, name: &str, what: &str, n: usize) -> Result<Vec<f32>, ImportError>;
}

impl Values {
    /// The `n` values these give for `what`, or `default` when absent (`given` is `None`); a
    /// tensor's values come from `source`.
    /// Refuses a count other than `n` and any non-finite value.
    pub fn resolve(
        given: Option<&Values>,
        what: &str,
        n: usize,
        default: &[f32],
        source: &impl TensorSource,
    ) -> Result<Vec<f32>, ImportError> {
        let values = match given {
            None => default.to_vec(),
            Some(Values::Scalar(v)) => vec![*v; n],
            Some(Values::List(v)) => v.clone(),
            Some(Values::Tensor(name)) => source.values_of(name, what, n)?,
        };
        if values.len() != n {
            return Err(ImportError::Length { what: what.into(), got: values.len(), expected: n });
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(ImportError::NonFinite { name: what.into(), index });
        }
        Ok(values)
    }
}

/// One dense layer.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LayerSpec {
    /// Weight tensor, `[outputs, inputs]`.
    pub weight: String,
    /// Bias tensor, `[outputs]`.
    pub bias: String,
    /// `identity`, `relu`, `leaky_relu`, `elu` or `tanh`.
    pub activation: String,
    /// ELU's alpha or LeakyReLU's slope (defaults 1.0 and 0.01); none for the others.
    pub param: Option<f32>,
}

/// The input normaliser: `(x - mean) / sqrt(var + 1e-8)`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NormaliserSpec {
    /// Mean of the (laid-out) input.
    pub mean: Values,
    /// Variance of the input (>= 0).
    pub var: Values,
}

/// The action map: `target = offset + scale * action` (rad); `std` the action noise.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ActionSpec {
    /// Nominal pose (rad); default the robot's `nominal.joint_angles`.
    pub offset: Option<Values>,
    /// Rad per action unit; default the robot's `control.action_scale`.
    pub scale: Option<Values>,
    /// Gaussian std in action units (>= 0); default 0.
    pub std: Option<Values>,
}

/// One layout source.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    /// One of [`SourceKind::NAMES`].
    pub source: String,
    /// Input units per source unit (default 1).
    #[serde(default = "one")]
    pub scale: f32,
    /// Subtracted before scaling (default 0).
    #[serde(default)]
    pub offset: f32,
    /// A command's constant (required for `command`, refused for the others).
    pub value: Option<f32>,
}

fn one() -> f32 {
    1.0
}

/// A named layout or a list of sources.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum LayoutSpec {
    /// `victim`: the shipped victims' 34 values.
    Preset(String),
    /// The sources in input order.
    Sources(Vec<SourceSpec>),
}

/// A parsed import spec.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImportSpec {
    /// Robot name (a folder of `robots/`).
    pub robot: String,
    /// The `.safetensors` file, relative to the spec's folder.
    pub weights: PathBuf,
    /// The dense layers, input first.
    pub layers: Vec<LayerSpec>,
    /// The normaliser; none is the identity.
    pub normaliser: Option<NormaliserSpec>,
    /// The action map.
    #[serde(default)]
    pub action: ActionSpec,
    /// The observation layout.
    pub layout: LayoutSpec,
}

impl ImportSpec {
    /// Reads and parses `path`.
    pub fn read(path: &Path) -> Result<Self, ImportError> {
        let text = crate::image_io::read_text(path)
            .map_err(|e| ImportError::Io { path: path.to_path_buf(), message: e.to_string() })?;
        toml::from_str(&text)
            .map_err(|e| ImportError::Spec { path: path.to_path_buf(), message: e.to_string() })
    }

    /// The weights file, relative paths against the folder of the spec at `spec_path`.
    pub fn weights_path(&self, spec_path: &Path) -> PathBuf {
        spec_path.parent().unwrap_or(Path::new(".")).join(&self.weights)
    }

    /// Layer `k`'s activation.
    pub fn activation(&self, k: usize) -> Result<Activation, ImportError> {
        let l = &self.layers[k];
        let bad = || ImportError::Activation { layer: k, name: l.activation.clone(), param: l.param };
        match (l.activation.as_str(), l.param) {
            ("identity", None) => Ok(Activation::Identity),
            ("relu", None) => Ok(Activation::Relu),
            ("tanh", None) => Ok(Activation::Tanh),
            ("leaky_relu", p) => Ok(Activation::LeakyRelu(p.unwrap_or(firmware::mlp::LEAKY_SLOPE))),
            ("elu", p) => Ok(Activation::Elu(p.unwrap_or(1.0))),
            _ => Err(bad()),
        }
    }

    /// The observation layout.
    pub fn layout(&self) -> Result<Layout, ImportError> {
        let sources = match &self.layout {
            LayoutSpec::Preset(name) if name == "victim" => return Ok(Layout::victim()),
            LayoutSpec::Preset(name) => {
                return Err(ImportError::Layout(format!(
                    "unknown layout preset {name:?} (the one preset is \"victim\")"
                )))
            }
            LayoutSpec::Sources(s) => s,
        };
        let mut out = Vec::with_capacity(sources.len());
        for (k, s) in sources.iter().enumerate() {
            let kind = match (s.source.as_str(), s.value) {
                ("command", Some(v)) => SourceKind::Command(v),
                ("command", None) => {
                    return Err(ImportError::Layout(format!(
                        "layout source {k}: a command needs its `value`"
                    )))
                }
                (name, None) => SourceKind::parse(name, 0.0).ok_or_else(|| {
                    ImportError::Layout(format!(
                        "layout source {k}: unknown source {name:?} (known: {})",
                        SourceKind::NAMES.join(", ")
                    ))
                })?,
                (name, Some(_)) => {
                    return Err(ImportError::Layout(format!(
                        "layout source {k}: `value` is for commands, not {name:?}"
                    )))
                }
            };
            out.push(Source { kind, scale: s.scale, offset: s.offset });
        }
        Layout::new(&out).map_err(|e| ImportError::Layout(e.to_string()))
    }
}
