//! Several learning curves of one trainer on shared axes: a sensitivity study's settings,
//! one line per run, one panel per column, each line smoothed by a trailing moving average.

use std::path::Path;

use super::curves::{Column, CurveTable, STAR};
use super::lines::{panels_png, Panel, Series};
use super::PlotError;

/// The trailing mean of the last `window` values at every point (shorter at the start).
pub fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    (0..values.len())
        .map(|i| {
            let part = &values[i.saturating_sub(w - 1)..=i];
            part.iter().sum::<f64>() / part.len() as f64
        })
        .collect()
}

/// Draws `columns` of every `(label, curve)` against its `iteration` column into `png`,
/// smoothed over `window` iterations, two panels a row.
pub fn compare_png(
    png: &Path,
    title: &str,
    curves: &[(String, CurveTable)],
    columns: &[Column],
    window: usize,
) -> Result<(), PlotError> {
    let panels = columns
        .iter()
        .map(|c| {
            let series = curves
                .iter()
                .map(|(label, t)| {
                    let missing = |name: &str| PlotError::Input {
                        path: t.source.clone(),
                        what: format!("no column `{name}`"),
                    };
                    let x = t.column("iteration").ok_or_else(|| missing("iteration"))?;
                    let y = moving_average(&t.column(c.name).ok_or_else(|| missing(c.name))?, window);
                    let points = x.iter().zip(&y).map(|(&x, &y)| (x, y * c.scale)).collect();
                    Ok(Series { label: label.clone(), points })
                })
                .collect::<Result<Vec<_>, PlotError>>()?;
            Ok(Panel {
                title: format!("{} ({window}-iteration mean)", c.title),
                x_label: "iteration".into(),
                y_label: c.y_label.into(),
                series,
                markers: false,
                marks: Vec::new(),
            })
        })
        .collect::<Result<Vec<_>, PlotError>>()?;
    panels_png(png, title, &panels, 2, (620, 380))
}

/// The STAR trainer's columns to compare: reward under attack, mask entropy, selected
/// fraction, falls.
pub const STAR_COMPARE: [Column; 4] = [
    STAR[0],
    STAR[3],
    Column { name: "mask_selected_fraction", title: "Selected fraction", y_label: "mean M_i", scale: 1.0 },
    STAR[2],
];

/// The options of `host-sim compare-curves`.
#[derive(Clone, Debug)]
pub struct CompareCurvesOptions {
    /// The runs: `LABEL=PATH` of each train-star curve CSV.
    pub runs: Vec<(String, std::path::PathBuf)>,
    /// The figure to write (PNG).
    pub out: std::path::PathBuf,
    /// The figure's title.
    pub title: String,
    /// Moving-average window, in iterations (1..=1000).
    pub smooth: usize,
}

pub fn parse_run(s: &str) -> Result<(String, std::path::PathBuf), String> {
    match s.split_once('=') {
        Some((label, path)) if !label.is_empty() && !path.is_empty() => Ok((label.into(), path.into())),
        _ => Err(format!("'{s}' is not LABEL=PATH")),
    }
}

impl CompareCurvesOptions {
    /// The files it reads and writes.
    pub fn paths(&self) -> crate::paths::Io {
        let mut io = crate::paths::Io::new();
        for (label, path) in &self.runs {
            io.input(format!("run {label}"), path);
        }
        io.output("--out", &self.out);
        io
    }
}

/// Runs `host-sim compare-curves`.
pub fn run(o: &CompareCurvesOptions) -> Result<String, PlotError> {
    let curves = o
        .runs
        .iter()
        .map(|(label, path)| Ok((label.clone(), CurveTable::read(path)?)))
        .collect::<Result<Vec<_>, PlotError>>()?;
    compare_png(&o.out, &o.title, &curves, &STAR_COMPARE, o.smooth)?;
    Ok(format!("wrote {}\n", o.out.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_moving_average_is_trailing_and_shorter_at_the_start() {
        assert_eq!(moving_average(&[1.0, 3.0, 5.0, 7.0], 2), vec![1.0, 2.0, 4.0, 6.0]);
        assert_eq!(moving_average(&[2.0], 0), vec![2.0]);
    }

    #[test]
    fn two_runs_draw_one_figure() {
        let dir = crate::plot::testing::tempdir("compare");
        let csv = "iteration,victim_reward,mask_entropy_nats\n1,0.5,23\n2,0.4,22\n3,0.45,21\n";
        let a = CurveTable::parse(csv, Path::new("a.csv")).unwrap();
        let b = CurveTable::parse(&csv.replace("0.4,", "0.3,"), Path::new("b.csv")).unwrap();
        let cols = [
            Column { name: "victim_reward", title: "Victim reward", y_label: "reward", scale: 1.0 },
            Column { name: "mask_entropy_nats", title: "Mask entropy", y_label: "nats", scale: 1.0 },
        ];
        let png = dir.join("c.png");
        compare_png(&png, "t", &[("a".into(), a.clone()), ("b".into(), b)], &cols, 2).unwrap();
        assert!(png.is_file());
        let missing = [Column { name: "nope", title: "x", y_label: "y", scale: 1.0 }];
        assert!(compare_png(&png, "t", &[("a".into(), a)], &missing, 2).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
