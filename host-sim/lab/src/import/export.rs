//! `host-sim export-policy`: a weights image (a shipped victim, or an imported policy) back
//! to a `.safetensors` file and an import spec, so that `host-sim import` of the pair gives
//! the same image byte for byte.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use safetensors::tensor::{Dtype, View};

use firmware::image::RobotId;
use firmware::layout::SourceKind;
use firmware::pod::F32Pod;
use firmware::policy::victim_shape;
use firmware::shaped::{Activation, Shape};

use crate::image_io::ImageBytes;

/// One f32 tensor to write.
struct Tensor {
    shape: Vec<usize>,
    bytes: Vec<u8>,
}

impl Tensor {
    fn new(shape: Vec<usize>, values: &[f32]) -> Self {
        Self { shape, bytes: values.iter().flat_map(|v| v.to_le_bytes()).collect() }
    }
}

impl View for &Tensor {
    fn dtype(&self) -> Dtype {
        Dtype::F32
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        Cow::Borrowed(&self.bytes)
    }
    fn data_len(&self) -> usize {
        self.bytes.len()
    }
}

/// The parts of a policy image, owned, as they are exported.
struct Exported {
    robot: RobotId,
    shape: Shape,
    /// `None`: the victims' 34-value layout (the `victim` preset).
    layout: Option<firmware::layout::Layout>,
    stats: [Vec<f32>; 5],
    params: Vec<f32>,
}

fn read(path: &Path) -> anyhow::Result<Exported> {
    let image = ImageBytes::read(path)?;
    match image.parse_policy()? {
        crate::image_io::PolicyImage::Victim(img) => {
            let b = img.body;
            let stats =
                [&b.obs_mean[..], &b.obs_var, &b.out_offset, &b.out_scale, &b.out_std].map(<[f32]>::to_vec);
            Ok(Exported {
                robot: img.robot,
                shape: victim_shape(),
                layout: None,
                stats,
                params: b.net.as_flat().to_vec(),
            })
        }
        crate::image_io::PolicyImage::Shaped(img) => {
            let p = img.parts;
            Ok(Exported {
                robot: img.robot,
                shape: p.shape,
                layout: Some(p.layout),
                stats: [p.obs_mean, p.obs_var, p.out_offset, p.out_scale, p.out_std].map(<[f32]>::to_vec),
                params: p.params.to_vec(),
            })
        }
    }
}

const STAT_NAMES: [&str; 5] = ["obs_mean", "obs_var", "action_offset", "action_scale", "action_std"];

fn tensors(p: &Exported) -> Vec<(String, Tensor)> {
    let mut out = Vec::new();
    let mut at = 0;
    for (k, l) in p.shape.layers().iter().enumerate() {
        let (i, o) = (usize::from(l.inputs), usize::from(l.outputs));
        out.push((format!("layers.{k}.weight"), Tensor::new(vec![o, i], &p.params[at..at + i * o])));
        out.push((format!("layers.{k}.bias"), Tensor::new(vec![o], &p.params[at + i * o..at + i * o + o])));
        at += l.param_len();
    }
    for (name, values) in STAT_NAMES.iter().zip(&p.stats) {
        out.push((name.to_string(), Tensor::new(vec![values.len()], values)));
    }
    out
}

fn robot_name(id: RobotId) -> anyhow::Result<&'static str> {
    match id {
        RobotId::Anymal => Ok("anymal"),
        RobotId::Aliengo => Ok("aliengo"),
        RobotId::Unspecified => bail!("the image names no robot; an import spec needs one"),
    }
}

fn spec_text(p: &Exported, weights: &str) -> anyhow::Result<String> {
    let mut s = String::new();
    writeln!(s, "# Written by `host-sim export-policy`; `host-sim import` of it gives the image back.")?;
    writeln!(s, "robot = \"{}\"\nweights = \"{weights}\"", robot_name(p.robot)?)?;
    // A top-level key: before the first table.
    if p.layout.is_none() {
        writeln!(s, "layout = \"victim\"")?;
    }
    writeln!(s)?;
    for (k, l) in p.shape.layers().iter().enumerate() {
        let (name, param) = match l.activation {
            Activation::Identity => ("identity", None),
            Activation::Relu => ("relu", None),
            Activation::Tanh => ("tanh", None),
            Activation::LeakyRelu(s) => ("leaky_relu", Some(s)),
            Activation::Elu(a) => ("elu", Some(a)),
        };
        writeln!(
            s,
            "[[layers]]\nweight = \"layers.{k}.weight\"\nbias = \"layers.{k}.bias\"\nactivation = \"{name}\""
        )?;
        if let Some(v) = param {
            writeln!(s, "param = {v:?}")?;
        }
        writeln!(s)?;
    }
    writeln!(s, "[normaliser]\nmean = \"obs_mean\"\nvar = \"obs_var\"\n")?;
    writeln!(s, "[action]\noffset = \"action_offset\"\nscale = \"action_scale\"\nstd = \"action_std\"\n")?;
    for src in p.layout.iter().flat_map(|l| l.sources()) {
        writeln!(
            s,
            "[[layout]]\nsource = \"{}\"\nscale = {:?}\noffset = {:?}",
            src.kind.name(),
            src.scale,
            src.offset
        )?;
        if let SourceKind::Command(v) = src.kind {
            writeln!(s, "value = {v:?}")?;
        }
        writeln!(s)?;
    }
    Ok(s)
}

/// `host-sim export-policy` options.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportOptions {
    /// A victim or shaped policy weights image.
    pub image: PathBuf,
    /// The folder to write `policy.safetensors` and `policy.import.toml` into.
    pub out: PathBuf,
}

impl ExportOptions {
    /// The files read and written.
    pub fn paths(&self) -> crate::paths::Io {
        let mut io = crate::paths::Io::new();
        io.input("weights image", &self.image).outputs_in("export", &self.out, &[WEIGHTS, SPEC]);
        io
    }
}

const WEIGHTS: &str = "policy.safetensors";
const SPEC: &str = "policy.import.toml";

/// Runs `host-sim export-policy`; returns what it prints.
pub fn run(opts: &ExportOptions) -> anyhow::Result<String> {
    let policy = read(&opts.image)?;
    let spec = spec_text(&policy, WEIGHTS)?;
    let named = tensors(&policy);
    let bytes = safetensors::serialize(named.iter().map(|(n, t)| (n.as_str(), t)), None)
        .map_err(|e| anyhow::anyhow!("encoding safetensors: {e}"))?;
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    let (weights, spec_path) = (opts.out.join(WEIGHTS), opts.out.join(SPEC));
    crate::image_io::write_atomic(&weights, &bytes)
        .with_context(|| format!("writing {}", weights.display()))?;
    crate::image_io::write_atomic(&spec_path, spec.as_bytes())
        .with_context(|| format!("writing {}", spec_path.display()))?;
    Ok(format!("exported {} -> {} and {}\n", opts.image.display(), weights.display(), spec_path.display()))
}
