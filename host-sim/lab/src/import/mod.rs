//! `host-sim import`: a policy trained elsewhere (PyTorch weights as `.safetensors`, plus a
//! TOML [`spec`]) to a checked weights image and its manifest; [`export`] is the way back.
//!
//! A network of the shipped victims' shape (34 -> 128 -> 128 -> 12, LeakyReLU 0.01) on their
//! 34-value layout becomes a victim image (format 1, the fixed-shape fast path); any other
//! becomes a shaped image (format 2, [`firmware::shaped_image`]). Every check runs before
//! anything is written: the image is parsed back and its policy built by the firmware.

pub mod export;
pub mod onnx;
pub mod spec;

use std::path::{Path, PathBuf};

use anyhow::Context;
use safetensors::{Dtype, SafeTensors};

use firmware::image::RobotId;
use firmware::imported::ImportedPolicy;
use firmware::layout::Layout;
use firmware::policy::{victim_shape, Policy, VictimBody};
use firmware::shaped::{Layer, Shape, ShapeError};
use firmware::shaped_image::{self, ShapedParts};

use crate::image_io::ImageBytes;
use crate::params::Params;
use spec::{ImportSpec, Values};

/// Why an import failed: each names the file, tensor, layer or field at fault.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A file could not be read.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The spec is not valid TOML of the spec's fields.
    #[error("{}: {message}", path.display())]
    Spec {
        /// The spec file.
        path: PathBuf,
        /// The parser's message (it names the field and line).
        message: String,
    },
    /// The weights file is not a safetensors file.
    #[error("{}: not a safetensors file: {message}", path.display())]
    Safetensors {
        /// The weights file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A tensor the spec names is not in the weights file.
    #[error("tensor {name:?} is not in the weights file (it has: {available})")]
    MissingTensor {
        /// The name the spec gives.
        name: String,
        /// The names the file has.
        available: String,
    },
    /// A tensor has another shape than its place needs.
    #[error("tensor {name:?} has shape {got:?}, expected {expected}")]
    TensorShape {
        /// The tensor.
        name: String,
        /// Its shape.
        got: Vec<usize>,
        /// The shape needed, in words.
        expected: String,
    },
    /// A tensor of a type other than F32 or F64.
    #[error("tensor {name:?} is {dtype}: F32 and F64 are read")]
    Dtype {
        /// The tensor.
        name: String,
        /// Its type.
        dtype: String,
    },
    /// A value is NaN or infinite.
    #[error("{name}: value {index} is not finite")]
    NonFinite {
        /// The tensor or field.
        name: String,
        /// Index of the value.
        index: usize,
    },
    /// An unknown activation, or a parameter on one that takes none.
    #[error("layer {layer}: activation {name:?}{} is not one of identity, relu, leaky_relu (param: slope >= 0), elu (param: alpha > 0), tanh", param.map(|p| format!(" with param {p}")).unwrap_or_default())]
    Activation {
        /// The layer (0 first).
        layer: usize,
        /// The name given.
        name: String,
        /// The parameter given.
        param: Option<f32>,
    },
    /// The layout is invalid.
    #[error("layout: {0}")]
    Layout(String),
    /// The layout and the first layer disagree on the input width.
    #[error("the layout builds {layout} values, the first layer takes {inputs}")]
    LayoutWidth {
        /// Values the layout builds.
        layout: usize,
        /// The first layer's input width.
        inputs: usize,
    },
    /// The layers do not make a network the firmware runs.
    #[error("network: {0}")]
    Network(String),
    /// A list of values has the wrong length.
    #[error("{what}: {got} values, expected {expected}")]
    Length {
        /// The field.
        what: String,
        /// Values given.
        got: usize,
        /// Values needed.
        expected: usize,
    },
    /// The robot is unknown.
    #[error("{0}")]
    Robot(String),
    /// The firmware refused the built policy.
    #[error("the firmware refuses the policy: {0}")]
    Refused(String),
    /// An ONNX file does not import ([`onnx`]).
    #[error(transparent)]
    Onnx(#[from] onnx::OnnxError),
}

/// Which image format an import wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Format 1, kind 1: the shipped victims' fixed shape and layout.
    Victim,
    /// Format 2, kind 3: any other shape or layout.
    Shaped,
}

/// A checked imported policy, ready to write.
#[derive(Clone, Debug)]
pub struct Imported {
    /// The image.
    pub bytes: Vec<u8>,
    /// Its format.
    pub format: Format,
    /// The network's shape.
    pub shape: Shape,
    /// The observation layout.
    pub layout: Layout,
    /// The robot it drives.
    pub robot: String,
}

impl Imported {
    /// Encodes a checked network for `robot`: its normaliser (`[mean, var]`, one per input),
    /// action values (`[offset, scale, std]`, one per output) and parameters.
    fn encode(
        robot: String,
        shape: Shape,
        layout: Layout,
        [obs_mean, obs_var]: [&[f32]; 2],
        [out_offset, out_scale, out_std]: [&[f32]; 3],
        params: &[f32],
    ) -> Result<Self, ImportError> {
        let parts = ShapedParts { shape, layout, obs_mean, obs_var, out_offset, out_scale, out_std, params };
        let (bytes, format) = encode(crate::image_io::robot_id(&robot), &parts)?;
        Ok(Imported { bytes, format, shape, layout, robot })
    }
}

/// The weights file's tensors, read as f32.
struct Weights<'a> {
    file: SafeTensors<'a>,
}

impl Weights<'_> {
    fn tensor(&self, name: &str) -> Result<(Vec<usize>, Vec<f32>), ImportError> {
        let view = self.file.tensor(name).map_err(|_| {
            let mut names = self.file.names();
            names.sort();
            ImportError::MissingTensor { name: name.into(), available: names.join(", ") }
        })?;
        let values: Vec<f32> = match view.dtype() {
            Dtype::F32 => {
                view.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
            }
            Dtype::F64 => view
                .data()
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32)
                .collect(),
            other => return Err(ImportError::Dtype { name: name.into(), dtype: format!("{other:?}") }),
        };
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(ImportError::NonFinite { name: format!("tensor {name:?}"), index });
        }
        Ok((view.shape().to_vec(), values))
    }
}

impl spec::TensorSource for Weights<'_> {
    /// A tensor of `n` elements: `[n]`, `[1, n]` or `[n, 1]`.
    fn values_of(&self, name: &str, what: &str, n: usize) -> Result<Vec<f32>, ImportError> {
        let (shape, v) = self.tensor(name)?;
        if shape.iter().filter(|d| **d != 1).count() > 1 || v.len() != n {
            return Err(ImportError::TensorShape {
                name: name.into(),
                got: shape,
                expected: format!("[{n}] for {what}"),
            });
        }
        Ok(v)
    }
}

/// The layers' shape and their parameters (per layer: weights row-major, then biases).
fn network(spec: &ImportSpec, weights: &Weights<'_>) -> Result<(Shape, Vec<f32>), ImportError> {
    let mut layers = Vec::with_capacity(spec.layers.len());
    let mut params = Vec::new();
    for (k, l) in spec.layers.iter().enumerate() {
        let (w_shape, w) = weights.tensor(&l.weight)?;
        let [outputs, inputs] = w_shape[..] else {
            return Err(ImportError::TensorShape {
                name: l.weight.clone(),
                got: w_shape,
                expected: format!("[outputs, inputs] for layer {k}'s weight"),
            });
        };
        if let Some(prev) = layers.last().map(|p: &Layer| usize::from(p.outputs)) {
            if inputs != prev {
                return Err(ImportError::TensorShape {
                    name: l.weight.clone(),
                    got: w_shape,
                    expected: format!("[{outputs}, {prev}]: layer {} has {prev} outputs", k - 1),
                });
            }
        }
        let (b_shape, b) = weights.tensor(&l.bias)?;
        if b_shape != [outputs] {
            return Err(ImportError::TensorShape {
                name: l.bias.clone(),
                got: b_shape,
                expected: format!("[{outputs}] for layer {k}'s bias"),
            });
        }
        let width =
            |n: usize| u16::try_from(n).map_err(|_| ImportError::Network(format!("layer {k}: width {n}")));
        layers.push(Layer {
            inputs: width(inputs)?,
            outputs: width(outputs)?,
            activation: spec.activation(k)?,
        });
        params.extend_from_slice(&w);
        params.extend_from_slice(&b);
    }
    let shape = Shape::new(&layers).map_err(|e| {
        shape_error(e, |k| {
            let l = &spec.layers[k];
            ImportError::Activation { layer: k, name: l.activation.clone(), param: l.param }
        })
    })?;
    Ok((shape, params))
}

/// Why the firmware cannot run a network's shape; `activation` says what is wrong with layer
/// `k`'s activation (each importer names it in its own terms).
pub(crate) fn shape_error(e: ShapeError, activation: impl FnOnce(usize) -> ImportError) -> ImportError {
    match e {
        ShapeError::Activation(k) => activation(k),
        ShapeError::LayerCount(n) => {
            ImportError::Network(format!("{n} layers: 1 to {} are run", firmware::shaped::MAX_LAYERS))
        }
        ShapeError::Width(k) => {
            ImportError::Network(format!("layer {k}: widths 1 to {} are run", firmware::shaped::MAX_WIDTH))
        }
        other => ImportError::Network(format!("{other:?}")),
    }
}

/// Reads, checks and encodes the policy `spec_path` describes.
pub fn build(spec_path: &Path) -> Result<Imported, ImportError> {
    let spec = ImportSpec::read(spec_path)?;
    let robot = crate::robots::load_named(&spec.robot).map_err(|e| ImportError::Robot(e.to_string()))?;
    let weights_path = spec.weights_path(spec_path);
    let raw = crate::image_io::read_input(&weights_path, crate::image_io::MAX_DATA_BYTES)
        .map_err(|e| ImportError::Io { path: weights_path.clone(), message: e.to_string() })?;
    let file = SafeTensors::deserialize(&raw)
        .map_err(|e| ImportError::Safetensors { path: weights_path.clone(), message: e.to_string() })?;
    let weights = Weights { file };
    let (shape, params) = network(&spec, &weights)?;
    let layout = spec.layout()?;
    if layout.width() != shape.inputs() {
        return Err(ImportError::LayoutWidth { layout: layout.width(), inputs: shape.inputs() });
    }
    let (i, o) = (shape.inputs(), shape.outputs());
    let norm = spec.normaliser.as_ref();
    let mean = Values::resolve(norm.map(|n| &n.mean), "normaliser.mean", i, &vec![0.0; i], &weights)?;
    let var = Values::resolve(norm.map(|n| &n.var), "normaliser.var", i, &vec![1.0; i], &weights)?;
    let a = &spec.action;
    let offset =
        Values::resolve(a.offset.as_ref(), "action.offset", o, &robot.nominal_joint_angles, &weights)?;
    let scale = Values::resolve(a.scale.as_ref(), "action.scale", o, &[robot.action_scale; 12], &weights)?;
    let std = Values::resolve(a.std.as_ref(), "action.std", o, &[0.0; 12], &weights)?;
    Imported::encode(robot.name, shape, layout, [&mean, &var], [&offset, &scale, &std], &params)
}

/// The image of `parts`, parsed back and its policy built by the firmware.
fn encode(robot: RobotId, parts: &ShapedParts<'_>) -> Result<(Vec<u8>, Format), ImportError> {
    let refused = |e: &dyn std::fmt::Display| ImportError::Refused(e.to_string());
    if parts.shape == victim_shape() && parts.layout == Layout::victim() {
        let flat: Vec<f32> =
            [parts.obs_mean, parts.obs_var, parts.out_offset, parts.out_scale, parts.out_std, parts.params]
                .concat();
        let body = Params::<VictimBody>::from_flat(flat).ok_or_else(|| refused(&"victim body length"))?;
        Policy::new(body.get()).map_err(|e| refused(&format!("{e:?}")))?;
        let bytes = crate::image_io::encode(robot, body.get());
        let back = ImageBytes::from_bytes(&bytes, "imported image");
        firmware::image::parse::<VictimBody>(back.bytes()).map_err(|e| refused(&e))?;
        return Ok((bytes, Format::Victim));
    }
    ImportedPolicy::new(parts).map_err(|e| refused(&e))?;
    let mut bytes = vec![0u8; shaped_image::image_len(&parts.shape, &parts.layout)];
    let n = shaped_image::write(robot, parts, &mut bytes).map_err(|e| refused(&e))?;
    bytes.truncate(n);
    let back = ImageBytes::from_bytes(&bytes, "imported image");
    shaped_image::parse(back.bytes()).map_err(|e| refused(&e))?;
    Ok((bytes, Format::Shaped))
}

/// `host-sim import` options.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportOptions {
    /// The import spec (TOML; see `host-sim/lab/src/import/spec.rs` and README "Bring your own
    /// policy"); with --onnx, optional, overriding the defaults.
    pub spec: Option<PathBuf>,
    /// Where to write the weights image; its manifest goes beside it (`NAME.manifest.json`).
    pub out: PathBuf,
    /// An ONNX actor instead of `.safetensors` (`--onnx FILE --robot R --layout legged-gym`).
    pub onnx: onnx::OnnxOptions,
}

impl ImportOptions {
    /// The files read and written: the spec, the weights it names (when it reads), the
    /// image and its manifest.
    pub fn paths(&self) -> crate::paths::Io {
        let mut io = crate::paths::Io::new();
        if let Some(onnx) = &self.onnx.onnx {
            io.input("--onnx (the ONNX actor)", onnx);
            for data in onnx::external_files(onnx) {
                io.input("the ONNX actor's external data", data);
            }
        }
        if let Some(spec) = &self.spec {
            io.input("import spec", spec);
            if let (Ok(s), None) = (ImportSpec::read(spec), &self.onnx.onnx) {
                io.input("the spec's weights", s.weights_path(spec));
            }
        }
        io.output("--out (the weights image)", &self.out);
        io.output("the image manifest (beside --out)", self.manifest());
        io
    }

    /// The file imported: the ONNX file, or the spec.
    pub fn source(&self) -> &Path {
        self.onnx.onnx.as_deref().or(self.spec.as_deref()).unwrap_or(Path::new(""))
    }

    /// The command line that makes the image.
    fn command_line(&self) -> String {
        let mut c = String::from("host-sim import");
        if let Some(spec) = &self.spec {
            c += &format!(" {}", spec.display());
        }
        if let Some(f) = &self.onnx.onnx {
            c += &format!(" --onnx {}", f.display());
        }
        for (flag, v) in [("robot", &self.onnx.robot), ("layout", &self.onnx.layout)] {
            if let Some(v) = v {
                c += &format!(" --{flag} {v}");
            }
        }
        if let Some(order) = &self.onnx.joint_order {
            c += &format!(" --joint-order {}", order.join(","));
        }
        c + &format!(" --out {}", self.out.display())
    }

    /// The manifest's path: `--out` with the extension `manifest.json`.
    pub fn manifest(&self) -> PathBuf {
        self.out.with_extension("manifest.json")
    }
}

/// Runs `host-sim import`; returns what it prints.
pub fn run(opts: &ImportOptions) -> anyhow::Result<String> {
    let imported = match (&opts.onnx.onnx, &opts.spec) {
        (Some(file), spec) => onnx::build(file, &opts.onnx, spec.as_deref())?,
        (None, Some(spec)) => build(spec)?,
        (None, None) => anyhow::bail!("import needs a spec, or --onnx FILE"),
    };
    crate::image_io::write_atomic(&opts.out, &imported.bytes)
        .with_context(|| format!("writing {}", opts.out.display()))?;
    let manifest = opts.manifest();
    let doc = manifest_doc(opts, &imported);
    crate::image_io::write_atomic(&manifest, format!("{doc:#}\n").as_bytes())
        .with_context(|| format!("writing {}", manifest.display()))?;
    Ok(format!(
        "imported {} -> {} ({}, {} values in, {} MACs, {} bytes; manifest {})\n",
        opts.source().display(),
        opts.out.display(),
        match imported.format {
            Format::Victim => "victim image, format 1",
            Format::Shaped => "shaped image, format 2",
        },
        imported.shape.inputs(),
        imported.shape.macs(),
        imported.bytes.len(),
        manifest.display()
    ))
}

fn manifest_doc(opts: &ImportOptions, imported: &Imported) -> serde_json::Value {
    let widths: Vec<u16> = std::iter::once(imported.shape.layers()[0].inputs)
        .chain(imported.shape.layers().iter().map(|l| l.outputs))
        .collect();
    let activations: Vec<String> =
        imported.shape.layers().iter().map(|l| format!("{:?}", l.activation)).collect();
    let layout: Vec<serde_json::Value> = imported
        .layout
        .sources()
        .iter()
        .map(|s| serde_json::json!({"source": s.kind.name(), "scale": s.scale, "offset": s.offset, "value": s.kind.param()}))
        .collect();
    let mut d = firmware::digest::Digest::new();
    d.bytes(&imported.bytes);
    let mut doc = serde_json::json!({
        "artifact": opts.out.display().to_string(),
        "what": format!("imported policy for {}", imported.robot),
        "command": opts.command_line(),
        "spec": opts.spec.as_ref().map(|s| s.display().to_string()),
        "format": match imported.format { Format::Victim => "victim image (format 1, kind 1)", Format::Shaped => "shaped image (format 2, kind 3)" },
        "robot": imported.robot,
        "widths": widths,
        "activations": activations,
        "layout": layout,
        "macs": imported.shape.macs(),
        "image_bytes": imported.bytes.len(),
        "image_fnv1a": format!("{:016x}", d.value()),
        "code_version": env!("CARGO_PKG_VERSION"),
    });
    if let Some(onnx) = &opts.onnx.onnx {
        doc["onnx"] = serde_json::json!(onnx.display().to_string());
    }
    doc
}
