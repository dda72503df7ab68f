//! Box plots of per-episode values: one slot per category (e.g. an attack), one box per
//! group inside it (e.g. original vs defended victim). Box = quartiles (linear
//! interpolation), line = median, whiskers = the furthest values within 1.5 IQR, dots =
//! values beyond.

use std::path::Path;

use plotters::prelude::*;

use super::{colour, range, text, tick, titled, write_png, PlotError};

/// Five-number summary of a sample, with its outliers.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxStats {
    /// First quartile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// Lowest value within 1.5 IQR below Q1.
    pub low: f64,
    /// Highest value within 1.5 IQR above Q3.
    pub high: f64,
    /// Values beyond the whiskers.
    pub outliers: Vec<f64>,
}

/// The `q`-quantile of sorted `v` (linear interpolation between order statistics).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos.fract());
    let next = sorted[(i + 1).min(sorted.len() - 1)];
    sorted[i] + frac * (next - sorted[i])
}

impl BoxStats {
    /// The summary of the finite values of `sample`, or `None` if there are none.
    pub fn of(sample: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = sample.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let (q1, median, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
        let (lo_fence, hi_fence) = (q1 - 1.5 * (q3 - q1), q3 + 1.5 * (q3 - q1));
        let inside = || v.iter().copied().filter(|x| (lo_fence..=hi_fence).contains(x));
        Some(Self {
            q1,
            median,
            q3,
            low: inside().fold(f64::INFINITY, f64::min),
            high: inside().fold(f64::NEG_INFINITY, f64::max),
            outliers: v.iter().copied().filter(|x| !(lo_fence..=hi_fence).contains(x)).collect(),
        })
    }
}

/// The data of a grouped box plot.
#[derive(Clone, Debug)]
pub struct BoxPlot {
    /// Figure title.
    pub title: String,
    /// Y axis label, with unit.
    pub y_label: String,
    /// Category names, along the x axis.
    pub categories: Vec<String>,
    /// Group names (legend), one box per group in every category.
    pub groups: Vec<String>,
    /// `values[category][group]` = the sample.
    pub values: Vec<Vec<Vec<f64>>>,
}

/// Draws `plot` as a PNG of `size` pixels.
pub fn boxplot_png(path: &Path, plot: &BoxPlot, size: (u32, u32)) -> Result<(), PlotError> {
    let all = plot.values.iter().flatten().flatten().copied();
    let yr = range(all).ok_or_else(|| PlotError::Input { path: path.into(), what: "no values".into() })?;
    // Headroom above the data for the legend.
    let yr = (yr.0, yr.1 + 0.2 * (yr.1 - yr.0));
    let n = plot.categories.len();
    let g = plot.groups.len().max(1);
    write_png(path, size, |root| {
        let area = titled(root, &plot.title)?;
        let mut chart = ChartBuilder::on(&area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..n as f64 - 0.5, yr.0..yr.1)
            .map_err(|e| e.to_string())?;
        let names = plot.categories.clone();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    names.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .x_label_style(text(12))
            .y_label_formatter(&tick)
            .y_desc(&plot.y_label)
            .label_style(text(13))
            .axis_desc_style(text(15))
            .draw()
            .map_err(|e| e.to_string())?;
        let width = 0.8 / g as f64;
        for gi in 0..g {
            let c = colour(gi);
            let mut first = true;
            for (ci, groups) in plot.values.iter().enumerate() {
                let Some(b) = groups.get(gi).and_then(|s| BoxStats::of(s)) else { continue };
                let x0 = ci as f64 - 0.4 + gi as f64 * width + 0.1 * width;
                let (x1, xm) = (x0 + 0.8 * width, x0 + 0.4 * width);
                let shapes: Vec<PathElement<(f64, f64)>> = vec![
                    PathElement::new([(xm, b.low), (xm, b.q1)], c.stroke_width(1)),
                    PathElement::new([(xm, b.q3), (xm, b.high)], c.stroke_width(1)),
                    PathElement::new(
                        [(x0 + 0.2 * width, b.low), (x1 - 0.2 * width, b.low)],
                        c.stroke_width(1),
                    ),
                    PathElement::new(
                        [(x0 + 0.2 * width, b.high), (x1 - 0.2 * width, b.high)],
                        c.stroke_width(1),
                    ),
                    PathElement::new([(x0, b.median), (x1, b.median)], BLACK.stroke_width(2)),
                ];
                let rect = Rectangle::new([(x0, b.q1), (x1, b.q3)], c.mix(0.35).filled());
                let drawn = chart.draw_series([rect]).map_err(|e| e.to_string())?;
                if first && plot.groups.len() > 1 {
                    let name = plot.groups[gi].clone();
                    drawn.label(name).legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.mix(0.6).filled())
                    });
                    first = false;
                }
                chart
                    .draw_series([Rectangle::new([(x0, b.q1), (x1, b.q3)], c.stroke_width(1))])
                    .map_err(|e| e.to_string())?;
                chart.draw_series(shapes).map_err(|e| e.to_string())?;
                chart
                    .draw_series(b.outliers.iter().map(|&y| Circle::new((xm, y), 2, c.filled())))
                    .map_err(|e| e.to_string())?;
            }
        }
        if plot.groups.len() > 1 {
            chart
                .configure_series_labels()
                .label_font(text(14))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(180, 180, 180))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::super::testing::{coloured_pixels, decode, tempdir};
    use super::*;

    #[test]
    fn quartiles_match_hand_computed_values() {
        // 1..=9: Q1 = 3, median 5, Q3 = 7 (linear interpolation, numpy's default); 100 is
        // beyond Q3 + 1.5 IQR = 13.
        let mut v: Vec<f64> = (1..=9).map(f64::from).collect();
        v.push(100.0);
        let b = BoxStats::of(&v).unwrap();
        assert_eq!((b.q1, b.median, b.q3), (3.25, 5.5, 7.75));
        assert_eq!((b.low, b.high), (1.0, 9.0));
        assert_eq!(b.outliers, vec![100.0]);
        assert_eq!(BoxStats::of(&[f64::NAN]), None);
        assert_eq!(quantile(&[2.0], 0.5), 2.0);
    }

    #[test]
    fn draws_grouped_boxes() {
        let path = tempdir("boxplot").join("b.png");
        let sample = |k: f64| (0..20).map(|i| k + (i as f64 * 0.37).sin()).collect::<Vec<_>>();
        let plot = BoxPlot {
            title: "t".into(),
            y_label: "reward".into(),
            categories: vec!["No Attack".into(), "FGSM".into(), "STAR".into()],
            groups: vec!["original".into(), "defended".into()],
            values: (0..3).map(|c| vec![sample(c as f64), sample(c as f64 + 0.5)]).collect(),
        };
        boxplot_png(&path, &plot, (700, 450)).unwrap();
        let (w, _, rgb) = decode(&path);
        assert_eq!(w, 700);
        assert!(coloured_pixels(&rgb) > 1000);
    }
}
