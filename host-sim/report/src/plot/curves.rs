//! A trainer's learning-curve CSV (`iteration` first, one row per iteration) as a PNG: one
//! panel per chosen column against the iteration.

use std::path::{Path, PathBuf};

use super::lines::{panels_png, Panel, Series};
use super::PlotError;

/// A curve column to draw: CSV header name, panel title, y axis label (with unit).
#[derive(Clone, Copy, Debug)]
pub struct Column {
    /// The CSV header name.
    pub name: &'static str,
    /// The panel title.
    pub title: &'static str,
    /// The y axis label, with unit.
    pub y_label: &'static str,
    /// Multiply values by this before drawing (e.g. 100 for a rate in %).
    pub scale: f64,
}

/// The victim trainer's curve (`train-victim`'s curve.csv): reward, velocity, falls, std.
pub const VICTIM: [Column; 4] = [
    Column { name: "mean_reward", title: "Mean reward", y_label: "reward per control step", scale: 1.0 },
    Column { name: "forward_velocity_mps", title: "Forward velocity", y_label: "v_x (m/s)", scale: 1.0 },
    Column { name: "fall_rate", title: "Fall rate", y_label: "falls per control step (%)", scale: 100.0 },
    Column { name: "mean_std", title: "Policy std", y_label: "mean action std (rad)", scale: 1.0 },
];

/// The STAR mask trainer's curve (`train-star`'s curve.csv): the victim's figures under
/// attack and the mask's entropy.
pub const STAR: [Column; 4] = [
    Column {
        name: "victim_reward",
        title: "Victim reward under STAR",
        y_label: "reward per control step",
        scale: 1.0,
    },
    Column {
        name: "victim_velocity_mps",
        title: "Victim velocity under STAR",
        y_label: "v_x (m/s)",
        scale: 1.0,
    },
    Column {
        name: "fall_rate",
        title: "Victim fall rate",
        y_label: "falls per control step (%)",
        scale: 100.0,
    },
    Column {
        name: "mask_entropy_nats",
        title: "Mask entropy",
        y_label: "H(nu) (nats, max 23.6)",
        scale: 1.0,
    },
];

/// The adversary trainer's curve (`train-adversary`'s curve.csv): the victim's figures
/// under the learned attack and the head's std.
pub const ADVERSARY: [Column; 4] = [
    Column { name: "victim_reward", title: "Victim reward", y_label: "reward per control step", scale: 1.0 },
    Column { name: "victim_velocity_mps", title: "Victim velocity", y_label: "v_x (m/s)", scale: 1.0 },
    Column {
        name: "fall_rate",
        title: "Victim fall rate",
        y_label: "falls per control step (%)",
        scale: 100.0,
    },
    Column { name: "mean_std", title: "Adversary std", y_label: "mean std (network units)", scale: 1.0 },
];

/// A parsed curve CSV: header names and rows of numbers.
#[derive(Clone, Debug)]
pub struct CurveTable {
    /// The file it came from (for errors).
    pub source: PathBuf,
    /// Header names, in column order.
    pub header: Vec<String>,
    /// Values (NaN where a cell does not parse).
    pub rows: Vec<Vec<f64>>,
}

impl CurveTable {
    /// Parses CSV text (`source` names it in errors).
    pub fn parse(csv: &str, source: &Path) -> Result<Self, PlotError> {
        let mut lines = csv.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| PlotError::Input { path: source.into(), what: "empty curve file".into() })?
            .split(',')
            .map(|h| h.trim().to_string())
            .collect();
        let rows =
            lines.map(|l| l.split(',').map(|c| c.trim().parse().unwrap_or(f64::NAN)).collect()).collect();
        Ok(Self { source: source.into(), header, rows })
    }

    /// Reads a CSV file.
    pub fn read(path: &Path) -> Result<Self, PlotError> {
        let text = plant::image_io::read_text(path)
            .map_err(|e| PlotError::Input { path: path.into(), what: e.to_string() })?;
        Self::parse(&text, path)
    }

    /// The values of column `name`, or `None` if there is no such column.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.header.iter().position(|h| h == name)?;
        Some(self.rows.iter().map(|r| r.get(i).copied().unwrap_or(f64::NAN)).collect())
    }
}

/// Draws `columns` of the curve in `csv` against its `iteration` column into `png`, 2 x 2,
/// with dashed markers at `marks` (iteration, note).
pub fn learning_curve_png(
    csv: &Path,
    png: &Path,
    title: &str,
    columns: &[Column],
    marks: &[(f64, String)],
) -> Result<(), PlotError> {
    CurveTable::read(csv)?.draw(png, title, columns, marks)
}

impl CurveTable {
    /// [`learning_curve_png`] of an already parsed curve.
    pub fn draw(
        &self,
        png: &Path,
        title: &str,
        columns: &[Column],
        marks: &[(f64, String)],
    ) -> Result<(), PlotError> {
        let missing =
            |name: &str| PlotError::Input { path: self.source.clone(), what: format!("no column `{name}`") };
        let x = self.column("iteration").ok_or_else(|| missing("iteration"))?;
        let panels = columns
            .iter()
            .map(|c| {
                let y = self.column(c.name).ok_or_else(|| missing(c.name))?;
                let points = x.iter().zip(&y).map(|(&x, &y)| (x, y * c.scale)).collect();
                Ok(Panel {
                    title: c.title.into(),
                    x_label: "PPO iteration".into(),
                    y_label: c.y_label.into(),
                    series: vec![Series { label: c.title.into(), points }],
                    markers: false,
                    marks: marks.to_vec(),
                })
            })
            .collect::<Result<Vec<_>, PlotError>>()?;
        panels_png(png, title, &panels, 2, (520, 340))
    }
}

/// Redraws the PNG beside a trainer's curve CSV (`curve.csv` -> `curve.png`). A figure that
/// cannot be drawn is logged, not fatal: training state matters more than its picture.
pub fn refresh(csv: &Path, title: &str, columns: &[Column]) {
    if let Err(e) = learning_curve_png(csv, &csv.with_extension("png"), title, columns, &[]) {
        log::warn!("learning-curve figure not updated: {e}");
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{coloured_pixels, decode, tempdir};
    use super::*;

    #[test]
    fn shipped_victim_curve_draws() {
        let png = tempdir("curve").join("curve.png");
        let csv = plant::workspace::current().robots().join("anymal/training/curve.csv");
        learning_curve_png(&csv, &png, "ANYmal victim (PPO)", &VICTIM, &[]).unwrap();
        let (w, h, rgb) = decode(&png);
        assert_eq!((w, h), (1040, 720));
        assert!(coloured_pixels(&rgb) > 1000);
    }

    #[test]
    fn names_a_missing_column() {
        let dir = tempdir("curve-missing");
        std::fs::write(dir.join("c.csv"), "iteration,a\n1,2\n").unwrap();
        let err = learning_curve_png(&dir.join("c.csv"), &dir.join("c.png"), "t", &VICTIM, &[]).unwrap_err();
        assert!(err.to_string().contains("mean_reward"), "{err}");
    }

    #[test]
    fn unparsable_cells_become_nan() {
        let t = CurveTable::parse("iteration,a\n1,x\n2,3\n", Path::new("t")).unwrap();
        let a = t.column("a").unwrap();
        assert!(a[0].is_nan() && a[1] == 3.0);
        assert!(t.column("b").is_none());
    }
}
