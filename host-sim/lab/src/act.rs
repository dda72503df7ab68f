//! `host-sim act IMG --obs FILE.csv`: a policy image's actions on given network inputs, to
//! compare with the training framework's own forward pass.
//!
//! Each row of the CSV is one network input as the training framework feeds it, in layout
//! order and before the normaliser: for an imported policy the layout's values (legged_gym:
//! the 48 scaled values), for a victim image the 34-value observation (`firmware::obs`). Blank
//! lines and lines starting with `#` are skipped; a first line that is not all numbers is a
//! header. The output is CSV, one row per input row: the 12 actions (network output units,
//! the robot's joint order), with `--targets` the joint targets `offset + scale * action`
//! (rad), with `--grad` the Jacobian `d action_j / d x_k` (row-major: all of action 0's
//! inputs, then action 1's). Every value is the firmware's own (`firmware::policy::Policy`,
//! `firmware::imported::ImportedPolicy`), printed so that it parses back to the same `f32`.

use std::path::{Path, PathBuf};

use anyhow::Context;

use firmware::action::Action;
use firmware::imported::ImportedPolicy;
use firmware::layout::Layout;
use firmware::obs::{Observation, NUM_JOINTS, OBS_DIM};
use firmware::policy::{Policy, VictimTrace};
use firmware::shaped::Workspace;

use crate::victim::{PolicyImage, PolicyRef};

/// `host-sim act` options.
#[derive(Clone, Debug, PartialEq)]
pub struct ActOptions {
    /// The policy image: a victim image or an imported one (`host-sim import`).
    pub image: PathBuf,
    /// The network inputs, one row per line, comma-separated, in layout order (see
    /// `host-sim/lab/src/act.rs`): an imported policy's layout values before its normaliser
    /// (legged_gym: 48), a victim image's 34-value observation.
    pub obs: PathBuf,
    /// Write the CSV here instead of printing it.
    pub out: Option<PathBuf>,
    /// Also the joint targets, `offset + scale * action` (rad).
    pub targets: bool,
    /// Also the Jacobian of the actions with respect to the inputs (12 x width values per row).
    pub grad: bool,
}

impl ActOptions {
    /// The files read and written.
    pub fn paths(&self) -> crate::paths::Io {
        let mut io = crate::paths::Io::new();
        io.input("the policy image", &self.image).input("--obs", &self.obs);
        io.output_opt("--out", self.out.as_ref());
        io
    }
}

/// A bad row of the observations file: the line and what is wrong with it.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum CsvError {
    /// A value that is not a number.
    #[error("line {line}, column {column}: {text:?} is not a number")]
    NotANumber {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The field.
        text: String,
    },
    /// A NaN or an infinity.
    #[error("line {line}, column {column}: {text:?} is not finite")]
    NotFinite {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The field.
        text: String,
    },
    /// A row of another width than the policy's input.
    #[error("line {line}: {got} values, the policy takes {want} ({layout})")]
    Width {
        /// 1-based line.
        line: usize,
        /// Values on the line.
        got: usize,
        /// The policy's input width.
        want: usize,
        /// The layout, source by source.
        layout: String,
    },
    /// No row at all.
    #[error("no rows of numbers")]
    Empty,
}

/// The rows of `text`, each `width` finite numbers; `layout` describes them in errors.
pub fn parse_rows(text: &str, width: usize, layout: &str) -> Result<Vec<Vec<f32>>, CsvError> {
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Vec<Result<f32, _>> = fields.iter().map(|f| f.parse::<f32>()).collect();
        let header =
            rows.is_empty() && parsed.iter().any(Result::is_err) && !fields.iter().any(|f| is_numeric(f));
        if header {
            continue;
        }
        let mut row = Vec::with_capacity(fields.len());
        for (k, (field, value)) in fields.iter().zip(parsed).enumerate() {
            let at = |text: &str| (line_no, k + 1, text.to_string());
            match value {
                Ok(v) if v.is_finite() => row.push(v),
                Ok(_) => {
                    let (line, column, text) = at(field);
                    return Err(CsvError::NotFinite { line, column, text });
                }
                Err(_) => {
                    let (line, column, text) = at(field);
                    return Err(CsvError::NotANumber { line, column, text });
                }
            }
        }
        if row.len() != width {
            return Err(CsvError::Width {
                line: line_no,
                got: row.len(),
                want: width,
                layout: layout.into(),
            });
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(CsvError::Empty);
    }
    Ok(rows)
}

/// Whether a field reads as a number (finite or not): a header has none.
fn is_numeric(field: &str) -> bool {
    field.parse::<f32>().is_ok()
}

/// "lin_vel 3, ang_vel 3, ..., 48 values": a layout for messages and the header.
pub fn describe(layout: &Layout) -> String {
    let parts: Vec<String> =
        layout.sources().iter().map(|s| format!("{} {}", s.kind.name(), s.kind.width())).collect();
    format!("{}: {} values", parts.join(", "), layout.width())
}

/// One input row's results.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// The deterministic (mean) action.
    pub action: Action,
    /// Its joint targets (rad).
    pub targets: [f32; NUM_JOINTS],
    /// `d action_j / d x_k` at `j * width + k`, when asked for.
    pub jacobian: Option<Vec<f32>>,
}

/// The firmware policy of an image, on network inputs.
enum Net<'a> {
    Fixed(Policy<'a>),
    Imported(Box<ImportedPolicy<'a>>),
}

impl<'a> Net<'a> {
    fn of(policy: &PolicyRef<'a>) -> anyhow::Result<Self> {
        Ok(match policy {
            PolicyRef::Fixed(body) => Self::Fixed(Policy::new(body).map_err(|e| anyhow::anyhow!("{e:?}"))?),
            PolicyRef::Imported(parts) => Self::Imported(Box::new(ImportedPolicy::new(parts)?)),
        })
    }

    fn layout(&self) -> Layout {
        match self {
            Self::Fixed(_) => Layout::victim(),
            Self::Imported(p) => p.parts().layout,
        }
    }

    /// The action (and its Jacobian) at `x`, which has the input width.
    fn run(&self, x: &[f32], grad: bool) -> anyhow::Result<Output> {
        let unit = |j: usize| Action(std::array::from_fn(|i| if i == j { 1.0 } else { 0.0 }));
        let (action, targets, jacobian) = match self {
            Self::Fixed(p) => {
                let obs: [f32; OBS_DIM] = x.try_into().context("a victim takes 34 values")?;
                let mut trace = VictimTrace::default();
                let a = p.act(&p.normalise(&Observation::from_array(&obs)), &mut trace);
                let jacobian = grad.then(|| {
                    (0..NUM_JOINTS)
                        .flat_map(|j| {
                            let g = p.input_gradient(&trace, &unit(j));
                            g.into_iter().zip(p.obs_std()).map(|(gk, d)| gk / d).collect::<Vec<_>>()
                        })
                        .collect()
                });
                (a, p.targets(&a).0, jacobian)
            }
            Self::Imported(p) => {
                let mut work = Workspace::new();
                let a = p.act_layout(x, &mut work).map_err(|e| anyhow::anyhow!("{e:?}"))?;
                let jacobian = match grad {
                    false => None,
                    true => {
                        let mut jac = vec![0.0f32; NUM_JOINTS * x.len()];
                        for (j, row) in jac.chunks_mut(x.len()).enumerate() {
                            p.layout_gradient(&mut work, &unit(j), row)
                                .map_err(|e| anyhow::anyhow!("{e:?}"))?;
                        }
                        Some(jac)
                    }
                };
                (a, p.targets(&a).0, jacobian)
            }
        };
        Ok(Output { action, targets, jacobian })
    }
}

/// The policy of `image` on every row of `obs` (CSV text); errors name the line.
pub fn evaluate(image: &PolicyImage, obs: &str, grad: bool) -> anyhow::Result<Vec<Output>> {
    let policy = image.as_ref();
    let net = Net::of(&policy)?;
    let layout = net.layout();
    let rows = parse_rows(obs, layout.width(), &describe(&layout))?;
    rows.iter().map(|x| net.run(x, grad)).collect()
}

/// The output CSV: a header, then one line per row.
pub fn csv(outputs: &[Output], targets: bool) -> String {
    let mut names: Vec<String> = (0..NUM_JOINTS).map(|j| format!("action_{j}")).collect();
    if targets {
        names.extend((0..NUM_JOINTS).map(|j| format!("target_{j}")));
    }
    if let Some(jac) = outputs.first().and_then(|o| o.jacobian.as_ref()) {
        let width = jac.len() / NUM_JOINTS;
        names.extend((0..NUM_JOINTS).flat_map(|j| (0..width).map(move |k| format!("d_action_{j}/d_x_{k}"))));
    }
    let mut text = names.join(",") + "\n";
    for o in outputs {
        let mut values: Vec<f32> = o.action.0.to_vec();
        if targets {
            values.extend(o.targets);
        }
        values.extend(o.jacobian.iter().flatten());
        text += &values.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(",");
        text.push('\n');
    }
    text
}

/// Runs `host-sim act`; returns the CSV, or with `--out` a line saying where it went.
pub fn run(opts: &ActOptions) -> anyhow::Result<String> {
    let (image, _robot) = PolicyImage::read(&opts.image)?;
    let obs = read_text(&opts.obs)?;
    let outputs = evaluate(&image, &obs, opts.grad).with_context(|| format!("{}", opts.obs.display()))?;
    let text = csv(&outputs, opts.targets);
    match &opts.out {
        None => Ok(text),
        Some(out) => {
            crate::image_io::write_atomic(out, text.as_bytes())
                .with_context(|| format!("writing {}", out.display()))?;
            Ok(format!("wrote {} ({} rows)\n", out.display(), outputs.len()))
        }
    }
}

/// Reads `--obs`: through the input guard every input takes ([`crate::image_io::read_text`]),
/// so a FIFO or `/dev/zero` is refused at once, not waited on or read without end.
fn read_text(path: &Path) -> anyhow::Result<String> {
    crate::image_io::read_text(path).with_context(|| format!("reading {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_skip_comments_blank_lines_and_one_header() {
        let rows = parse_rows("# note\nx,y\n\n1, 2\n3,4.5\n", 2, "two").unwrap();
        assert_eq!(rows, vec![vec![1.0, 2.0], vec![3.0, 4.5]]);
    }

    #[test]
    fn bad_rows_name_the_line_and_column() {
        let width = |s| parse_rows(s, 3, "a 3: 3 values");
        assert_eq!(
            width("1,2,3\n1,2\n").unwrap_err().to_string(),
            "line 2: 2 values, the policy takes 3 (a 3: 3 values)"
        );
        assert_eq!(width("1,NaN,3\n").unwrap_err().to_string(), "line 1, column 2: \"NaN\" is not finite");
        assert_eq!(width("1,2,inf\n").unwrap_err().to_string(), "line 1, column 3: \"inf\" is not finite");
        assert_eq!(
            width("1,2,3\n1,x,3\n").unwrap_err().to_string(),
            "line 2, column 2: \"x\" is not a number"
        );
        assert_eq!(width("a,1,b\n").unwrap_err().to_string(), "line 1, column 1: \"a\" is not a number");
        assert_eq!(width("# only\n\n").unwrap_err(), CsvError::Empty);
        assert_eq!(width("a,b,c\n").unwrap_err(), CsvError::Empty);
    }
}
