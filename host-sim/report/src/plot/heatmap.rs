//! Heatmaps of a value over time (x) and labelled rows (y), several side by side on one
//! shared colour scale, with dashed separators between row groups and a colour bar.

use std::path::Path;

use plotters::prelude::*;

use super::{text, tick, titled, write_png, Area, PlotError};

/// One heatmap: `values[row][column]`.
#[derive(Clone, Debug, Default)]
pub struct Heatmap {
    /// Its caption.
    pub title: String,
    /// The x axis label, with unit.
    pub x_label: String,
    /// Row labels, top to bottom.
    pub row_labels: Vec<String>,
    /// Rows before which a dashed separator is drawn (group starts).
    pub separators: Vec<usize>,
    /// The values, one inner vector per row, all the same length.
    pub values: Vec<Vec<f64>>,
}

/// Viridis, sampled at nine points (perceptually uniform, colour-blind safe).
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 45, 123),
    (59, 82, 139),
    (44, 114, 142),
    (33, 145, 140),
    (40, 174, 128),
    (94, 201, 98),
    (170, 220, 50),
    (253, 231, 37),
];

/// The colour of `t` in [0, 1] (clamped; NaN draws as the lowest colour).
pub fn viridis(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) } * (VIRIDIS.len() - 1) as f64;
    let (i, f) = (t.floor() as usize, t.fract());
    let (a, b) = (VIRIDIS[i], VIRIDIS[(i + 1).min(VIRIDIS.len() - 1)]);
    let mix = |x: u8, y: u8| (x as f64 + f * (y as f64 - x as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Draws `maps` side by side under `title`, sharing a colour scale from 0 to the largest
/// value, with a colour bar labelled `scale_label`.
pub fn heatmaps_png(
    path: &Path,
    title: &str,
    maps: &[Heatmap],
    scale_label: &str,
    size: (u32, u32),
) -> Result<(), PlotError> {
    let max = maps
        .iter()
        .flat_map(|m| m.values.iter().flatten())
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    if maps.is_empty() || maps.iter().any(|m| m.values.is_empty() || m.values.len() != m.row_labels.len()) {
        return Err(PlotError::Input {
            path: path.into(),
            what: "each heatmap needs one label per row".into(),
        });
    }
    let max = if max > 0.0 { max } else { 1.0 };
    write_png(path, size, |root| {
        let body = titled(root, title)?;
        let (maps_area, bar_area) = body.split_horizontally(size.0 - 110);
        for (map, area) in maps.iter().zip(maps_area.split_evenly((1, maps.len()))) {
            draw_map(&area, map, max)?;
        }
        draw_bar(&bar_area, max, scale_label)
    })
}

fn draw_map(area: &Area, map: &Heatmap, max: f64) -> Result<(), String> {
    let (rows, cols) = (map.values.len(), map.values.iter().map(Vec::len).max().unwrap_or(0));
    let mut chart = ChartBuilder::on(area)
        .caption(&map.title, text(18))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(110)
        .build_cartesian_2d(0.0..cols as f64, 0.0..rows as f64)
        .map_err(|e| e.to_string())?;
    let labels = map.row_labels.clone();
    // Row r (top to bottom) spans y in [rows - r - 1, rows - r].
    let label_of = move |y: &f64| {
        let r = rows as f64 - y - 0.5;
        let i = r.round();
        if (r - i).abs() < 1e-6 && i >= 0.0 {
            labels.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .y_labels(rows * 2 + 1)
        .y_label_formatter(&label_of)
        .x_label_formatter(&tick)
        .x_desc(&map.x_label)
        .label_style(text(11))
        .axis_desc_style(text(14))
        .draw()
        .map_err(|e| e.to_string())?;
    let cells = map.values.iter().enumerate().flat_map(|(r, row)| {
        let y = (rows - r - 1) as f64;
        row.iter().enumerate().map(move |(c, &v)| {
            Rectangle::new([(c as f64, y), (c as f64 + 1.0, y + 1.0)], viridis(v / max).filled())
        })
    });
    chart.draw_series(cells).map_err(|e| e.to_string())?;
    for &s in &map.separators {
        let y = (rows - s) as f64;
        chart
            .draw_series(DashedLineSeries::new([(0.0, y), (cols as f64, y)], 8, 5, WHITE.stroke_width(2)))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn draw_bar(area: &Area, max: f64, label: &str) -> Result<(), String> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(48)
        .margin_right(8)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..1.0, 0.0..max)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .y_label_formatter(&tick)
        .label_style(text(11))
        .axis_desc_style(text(13))
        .draw()
        .map_err(|e| e.to_string())?;
    let steps = 100;
    let bands = (0..steps).map(|i| {
        let (a, b) = (max * i as f64 / steps as f64, max * (i + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, a), (1.0, b)], viridis((i as f64 + 0.5) / steps as f64).filled())
    });
    chart.draw_series(bands).map_err(|e| e.to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::testing::{decode, tempdir};
    use super::*;

    #[test]
    fn viridis_ends_and_clamps() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
    }

    #[test]
    fn draws_side_by_side_maps() {
        let path = tempdir("heatmap").join("h.png");
        let map = |k: f64| Heatmap {
            title: format!("m{k}"),
            x_label: "control step".into(),
            row_labels: (0..6).map(|r| format!("dim {r}")).collect(),
            separators: vec![2],
            values: (0..6).map(|r| (0..50).map(|c| k * (r * c) as f64).collect()).collect(),
        };
        heatmaps_png(&path, "T", &[map(1.0), map(2.0)], "|eta|", (900, 400)).unwrap();
        let (w, h, rgb) = decode(&path);
        assert_eq!((w, h), (900, 400));
        // The brightest cell of the second map is the top of the scale (yellow).
        assert!(rgb.chunks(3).any(|p| p[0] > 240 && p[1] > 220 && p[2] < 60));
    }

    #[test]
    fn rejects_mislabelled_rows() {
        let path = tempdir("heatmap-bad").join("h.png");
        let bad = Heatmap {
            row_labels: vec!["a".into()],
            values: vec![vec![1.0], vec![2.0]],
            ..Heatmap::default()
        };
        assert!(heatmaps_png(&path, "T", &[bad], "x", (300, 200)).is_err());
    }
}
