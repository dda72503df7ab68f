//! `host-sim import --onnx FILE`: an exported ONNX actor (Isaac Lab's `export_policy_as_onnx`,
//! the normaliser in the graph) to the same checked image as a `.safetensors` import.
//!
//! ```text
//! host-sim import --onnx policy.onnx --robot anymal --layout legged-gym --out policy.img
//! host-sim import overrides.toml --onnx policy.onnx --out policy.img
//! ```
//!
//! The graph ([`graph`]) gives the layers and the normaliser; the rest comes from the flags
//! and defaults, which an optional spec (TOML) overrides:
//!
//! ```toml
//! robot = "anymal"                 # or --robot
//! layout = "legged-gym"            # or --layout; or [[layout]] sources as in an import spec
//! joint_order = ["LF_HAA", ...]    # or --joint-order: the policy's (default: the robot's)
//! [action]                         # target = offset + scale * action (rad)
//! offset = [0.0, 0.4, -0.6, ...]   # default: the robot's nominal pose
//! scale = 0.5                      # default: 0.5 with legged-gym, else the robot's
//! std = 0.0                        # default 0 (an ONNX actor has no std)
//! [normaliser]                     # only for a graph without one
//! mean = [...]
//! var = [...]
//! ```
//!
//! `joint_order` (or `--joint-order`) names the robot's joints in the policy's order (Isaac
//! Lab orders ANYmal's by joint type: `LF_HAA, LH_HAA, RF_HAA, RH_HAA, LF_HFE, ...`; print
//! the articulation's `joint_names` to check); the first layer's columns of each joint source
//! (`joint_pos`, `joint_pos_relative`, `joint_vel`, `last_action`), their normaliser and the
//! last layer's rows are then reordered into the robot's order, in which `[action]` is given.
//!
//! Values are numbers, lists, or names of the graph's float initializers. The layout presets
//! are `legged-gym` (legged_gym's and Isaac Lab's 48-value velocity-task actor input: linear
//! velocity x2, angular velocity x0.25, projected gravity, the command 1 m/s forward scaled
//! 2, 2, 0.25, joint angles relative to the nominal pose, joint velocities x0.05, the last
//! action) and `victim` (the shipped victims' 34 values).

pub mod graph;
pub mod proto;

use std::path::{Path, PathBuf};

use prost::Message;
use serde::Deserialize;

use firmware::layout::{Layout, SourceKind};
use firmware::shaped::Shape;

use super::spec::{ActionSpec, ImportSpec, LayoutSpec, NormaliserSpec, Values};
use super::{ImportError, Imported};

/// Why an ONNX file does not import; each names the node, op, tensor or input at fault.
#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    /// The file is not an ONNX protobuf.
    #[error("{}: not an ONNX model (protobuf: {message})", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// A node the importer does not read.
    #[error("node {node:?} (op {op}) is not supported: {why}")]
    Unsupported {
        /// The node's name (or its position and output).
        node: String,
        /// Its op type.
        op: String,
        /// Why, in words.
        why: String,
    },
    /// The graph's inputs, outputs or chain are not a policy's.
    #[error("graph: {0}")]
    Graph(String),
    /// A constant tensor cannot be read.
    #[error("{name}: {why}")]
    Tensor {
        /// The initializer or constant.
        name: String,
        /// Why.
        why: String,
    },
    /// The graph's normaliser is not one the firmware runs.
    #[error("the graph's normaliser, input {index}: {why}")]
    Normaliser {
        /// The input.
        index: usize,
        /// Why.
        why: String,
    },
    /// The flags and the spec disagree, or one is missing.
    #[error("{0}")]
    Options(String),
}

/// `host-sim import`'s ONNX flags.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OnnxOptions {
    /// An ONNX actor (Isaac Lab's `policy.onnx`) instead of a spec's `.safetensors`; the spec,
    /// if given, then overrides the defaults (see `host-sim/lab/src/import/onnx/mod.rs`).
    pub onnx: Option<PathBuf>,
    /// With --onnx: the robot (a folder of `robots/`).
    pub robot: Option<String>,
    /// With --onnx: the observation layout preset, `legged-gym` or `victim`.
    pub layout: Option<String>,
    /// With --onnx: the policy's joint order, as the robot's joint names, comma-separated
    /// (Isaac Lab's ANYmal: LF_HAA,LH_HAA,RF_HAA,RH_HAA,LF_HFE,...); default the robot's order.
    pub joint_order: Option<Vec<String>>,
}

/// An ONNX import's spec: everything optional, each overriding a default.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OnnxSpec {
    /// Robot name.
    pub robot: Option<String>,
    /// A preset name or the sources.
    pub layout: Option<LayoutSpec>,
    /// The normaliser, for a graph without one.
    pub normaliser: Option<NormaliserSpec>,
    /// The action map (in the robot's joint order).
    #[serde(default)]
    pub action: ActionSpec,
    /// The policy's joint order, as the robot's joint names.
    pub joint_order: Option<Vec<String>>,
}

impl OnnxSpec {
    /// Reads and parses `path`.
    pub fn read(path: &Path) -> Result<Self, ImportError> {
        let text = crate::image_io::read_text(path)
            .map_err(|e| ImportError::Io { path: path.to_path_buf(), message: e.to_string() })?;
        toml::from_str(&text)
            .map_err(|e| ImportError::Spec { path: path.to_path_buf(), message: e.to_string() })
    }
}

/// The layout presets' names.
pub const PRESETS: [&str; 2] = ["legged-gym", "victim"];

/// legged_gym's action scale (`control.action_scale`), Isaac Lab's velocity tasks' too.
pub const LEGGED_GYM_ACTION_SCALE: f32 = 0.5;

fn preset(name: &str) -> Result<Layout, ImportError> {
    match name {
        "legged-gym" | "legged_gym" => Ok(Layout::legged_gym()),
        "victim" => Ok(Layout::victim()),
        other => Err(ImportError::Layout(format!(
            "unknown layout preset {other:?} (presets: {})",
            PRESETS.join(", ")
        ))),
    }
}

/// One of a flag and a spec's value: either, or both when equal.
fn either<T: PartialEq + std::fmt::Debug>(
    what: &str,
    flag: Option<T>,
    spec: Option<T>,
) -> Result<Option<T>, OnnxError> {
    match (flag, spec) {
        (Some(f), Some(s)) if f != s => {
            Err(OnnxError::Options(format!("--{what} {f:?} and the spec's {what} {s:?} disagree")))
        }
        (f, s) => Ok(f.or(s)),
    }
}

impl super::spec::TensorSource for graph::Network {
    /// A constant of the graph (an initializer or a `Constant` node).
    fn values_of(&self, name: &str, _what: &str, _n: usize) -> Result<Vec<f32>, ImportError> {
        let c = self.constants.get(name).ok_or_else(|| {
            let mut names: Vec<&str> = self.constants.keys().map(String::as_str).collect();
            names.sort_unstable();
            ImportError::MissingTensor { name: name.into(), available: names.join(", ") }
        })?;
        Ok(c.values.clone())
    }
}

/// Decodes an ONNX file's bytes and reads its graph; initializers in external files are read
/// from the folder of `path`.
pub fn read_network(bytes: &[u8], path: &Path) -> Result<graph::Network, OnnxError> {
    let model = proto::ModelProto::decode(bytes)
        .map_err(|e| OnnxError::Decode { path: path.to_path_buf(), message: e.to_string() })?;
    let mut graph = model.graph.ok_or_else(|| OnnxError::Decode {
        path: path.to_path_buf(),
        message: "no graph in the model".into(),
    })?;
    load_external(&mut graph, path.parent().unwrap_or(Path::new(".")))?;
    graph::read(&graph)
}

/// The external data files an ONNX file names (its initializers' `location`s beside it, as
/// [`load_external`] would read them), so that the path check counts them as inputs; none
/// when the file cannot be read or decoded (the import itself then says why).
pub fn external_files(onnx: &Path) -> Vec<PathBuf> {
    let Ok(bytes) = crate::image_io::read_input(onnx, crate::image_io::MAX_DATA_BYTES) else {
        return Vec::new();
    };
    let Ok(model) = proto::ModelProto::decode(bytes.as_slice()) else { return Vec::new() };
    let dir = onnx.parent().unwrap_or(Path::new("."));
    let mut files: Vec<PathBuf> = model
        .graph
        .iter()
        .flat_map(|g| &g.initializer)
        .flat_map(|t| &t.external_data)
        .filter(|e| e.key == "location")
        .map(|e| dir.join(&e.value))
        .collect();
    files.sort();
    files.dedup();
    files
}

/// Reads each initializer kept in an external file (ONNX's external data: `location`, a
/// relative path without `..`, and `offset` and `length` in bytes) into its `raw_data`.
fn load_external(graph: &mut proto::GraphProto, dir: &Path) -> Result<(), OnnxError> {
    let mut files: std::collections::HashMap<String, Vec<u8>> = std::collections::HashMap::new();
    for t in graph.initializer.iter_mut().filter(|t| t.data_location == 1) {
        let bad = |why: String| OnnxError::Tensor { name: format!("initializer {:?}", t.name), why };
        let get = |key: &str| t.external_data.iter().find(|e| e.key == key).map(|e| e.value.as_str());
        let location = get("location").ok_or_else(|| bad("external data without a location".into()))?;
        let rel = Path::new(location);
        if rel.is_absolute() || rel.components().any(|c| !matches!(c, std::path::Component::Normal(_))) {
            return Err(bad(format!("external data location {location:?}: a file beside the model is read")));
        }
        let number = |key: &str| -> Result<Option<usize>, OnnxError> {
            get(key)
                .map(|v| v.parse::<usize>().map_err(|_| bad(format!("external data {key} {v:?}"))))
                .transpose()
        };
        let (offset, length) = (number("offset")?.unwrap_or(0), number("length")?);
        if !files.contains_key(location) {
            let file = dir.join(rel);
            let data = crate::image_io::read_input(&file, crate::image_io::MAX_DATA_BYTES)
                .map_err(|e| bad(format!("its external data {}: {e}", file.display())))?;
            files.insert(location.to_string(), data);
        }
        let data = &files[location];
        let end = match length {
            Some(n) => offset.checked_add(n),
            None => Some(data.len()),
        };
        let slice = end.and_then(|end| data.get(offset..end)).ok_or_else(|| {
            bad(format!("external data bytes {offset}..{end:?} of a {}-byte file {location:?}", data.len()))
        })?;
        t.raw_data = slice.to_vec();
        t.data_location = 0;
        t.external_data.clear();
    }
    Ok(())
}

/// Reads, checks and encodes the ONNX policy at `onnx`, with the flags and an optional spec.
pub fn build(onnx: &Path, args: &OnnxOptions, spec_path: Option<&Path>) -> Result<Imported, ImportError> {
    let spec = spec_path.map(OnnxSpec::read).transpose()?.unwrap_or_default();
    let raw = crate::image_io::read_input(onnx, crate::image_io::MAX_DATA_BYTES)
        .map_err(|e| ImportError::Io { path: onnx.to_path_buf(), message: e.to_string() })?;
    let mut net = read_network(&raw, onnx)?;

    let robot_name = either("robot", args.robot.clone(), spec.robot.clone())?
        .ok_or_else(|| OnnxError::Options("the robot: --robot NAME (or `robot` in the spec)".into()))?;
    let robot = crate::robots::load_named(&robot_name).map_err(|e| ImportError::Robot(e.to_string()))?;
    let flag_layout = args.layout.clone().map(LayoutSpec::Preset);
    let layout_spec = match (flag_layout, spec.layout.clone()) {
        (Some(f), Some(s)) if f != s => {
            return Err(OnnxError::Options("--layout and the spec's layout disagree: give one".into()).into())
        }
        (f, s) => f.or(s).ok_or_else(|| {
            OnnxError::Options(format!(
                "the observation layout: --layout {} (or `layout` in the spec)",
                PRESETS.join(" or --layout ")
            ))
        })?,
    };
    let legged_gym = matches!(&layout_spec, LayoutSpec::Preset(p) if p == "legged-gym" || p == "legged_gym");
    let layout = match &layout_spec {
        LayoutSpec::Preset(p) => preset(p)?,
        sources @ LayoutSpec::Sources(_) => ImportSpec {
            robot: robot.name.clone(),
            weights: PathBuf::new(),
            layers: Vec::new(),
            normaliser: None,
            action: ActionSpec::default(),
            layout: sources.clone(),
        }
        .layout()?,
    };

    if let Some(order) = either("joint-order", args.joint_order.clone(), spec.joint_order.clone())? {
        let perm = joint_permutation(&order, &robot.joints)?;
        if net.layers.first().map(|l| usize::from(l.inputs)) != Some(layout.width()) {
            return Err(ImportError::LayoutWidth {
                layout: layout.width(),
                inputs: usize::from(net.layers[0].inputs),
            });
        }
        permute_joints(&mut net, &layout, &perm)?;
    }
    let shape = Shape::new(&net.layers).map_err(|e| {
        super::shape_error(e, |k| {
            ImportError::Network(format!("layer {k}: activation {:?} out of range", net.layers[k].activation))
        })
    })?;
    if layout.width() != shape.inputs() {
        return Err(ImportError::LayoutWidth { layout: layout.width(), inputs: shape.inputs() });
    }
    let (i, o) = (shape.inputs(), shape.outputs());
    let (mean, var) =
        match (&net.normaliser, &spec.normaliser) {
            (Some(_), Some(_)) => return Err(OnnxError::Options(
                "the graph has a normaliser (Sub/Div before the first layer); the spec's [normaliser] would \
                 apply a second one: leave it out"
                    .into(),
            )
            .into()),
            (Some((m, v)), None) => (m.clone(), v.clone()),
            (None, n) => (
                Values::resolve(n.as_ref().map(|n| &n.mean), "normaliser.mean", i, &vec![0.0; i], &net)?,
                Values::resolve(n.as_ref().map(|n| &n.var), "normaliser.var", i, &vec![1.0; i], &net)?,
            ),
        };
    let a = &spec.action;
    let scale_default = if legged_gym { LEGGED_GYM_ACTION_SCALE } else { robot.action_scale };
    let offset = Values::resolve(a.offset.as_ref(), "action.offset", o, &robot.nominal_joint_angles, &net)?;
    let scale = Values::resolve(a.scale.as_ref(), "action.scale", o, &vec![scale_default; o], &net)?;
    let std = Values::resolve(a.std.as_ref(), "action.std", o, &vec![0.0; o], &net)?;
    Imported::encode(robot.name, shape, layout, [&mean, &var], [&offset, &scale, &std], &net.params)
}

/// `perm[i]`: the robot's index of the policy's joint `i`.
fn joint_permutation(order: &[String], joints: &[String]) -> Result<Vec<usize>, OnnxError> {
    let bad = |why: String| {
        OnnxError::Options(format!("joint order: {why} (the robot's joints: {})", joints.join(", ")))
    };
    if order.len() != joints.len() {
        return Err(bad(format!("{} names, the robot has {} joints", order.len(), joints.len())));
    }
    let mut perm = Vec::with_capacity(order.len());
    for name in order {
        let j = joints.iter().position(|n| n == name).ok_or_else(|| bad(format!("no joint {name:?}")))?;
        if perm.contains(&j) {
            return Err(bad(format!("{name:?} twice")));
        }
        perm.push(j);
    }
    Ok(perm)
}

/// Rewrites a network whose joint values (inputs of the layout's joint sources, and the
/// outputs) are in the policy's joint order into one in the robot's: the first layer's
/// columns and the normaliser of each joint source, and the last layer's rows.
fn permute_joints(net: &mut graph::Network, layout: &Layout, perm: &[usize]) -> Result<(), OnnxError> {
    let n = perm.len();
    let (first, last) = (net.layers[0], net.layers[net.layers.len() - 1]);
    let (i0, o0) = (usize::from(first.inputs), usize::from(first.outputs));
    if usize::from(last.outputs) != n {
        return Err(OnnxError::Options(format!(
            "joint order: the network has {} outputs, not {n}",
            last.outputs
        )));
    }
    // Columns: policy column start + i is robot column start + perm[i].
    let mut col: Vec<usize> = (0..i0).collect();
    let mut start = 0;
    for src in layout.sources() {
        let w = src.kind.width();
        if w == n
            && matches!(
                src.kind,
                SourceKind::JointPos
                    | SourceKind::JointPosRelative
                    | SourceKind::JointVel
                    | SourceKind::LastAction
            )
        {
            for (i, p) in perm.iter().enumerate() {
                col[start + i] = start + p;
            }
        }
        start += w;
    }
    let w0: Vec<f32> = net.params[..i0 * o0].to_vec();
    for o in 0..o0 {
        for (k, c) in col.iter().enumerate() {
            net.params[o * i0 + c] = w0[o * i0 + k];
        }
    }
    if let Some((mean, var)) = &mut net.normaliser {
        let (m0, v0) = (mean.clone(), var.clone());
        for (k, c) in col.iter().enumerate() {
            mean[*c] = m0[k];
            var[*c] = v0[k];
        }
    }
    // Rows of the last layer: policy output i is robot joint perm[i].
    let li = usize::from(last.inputs);
    let at: usize = net.layers[..net.layers.len() - 1].iter().map(|l| l.param_len()).sum();
    let old: Vec<f32> = net.params[at..at + last.param_len()].to_vec();
    for (i, p) in perm.iter().enumerate() {
        net.params[at + p * li..at + (p + 1) * li].copy_from_slice(&old[i * li..(i + 1) * li]);
        net.params[at + n * li + p] = old[n * li + i];
    }
    Ok(())
}
