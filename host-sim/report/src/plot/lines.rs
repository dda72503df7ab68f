//! A grid of line-chart panels: learning curves (one panel per metric) and eps sweeps (one
//! panel per metric, one series per attack).

use std::path::Path;

use plotters::prelude::*;

use super::{colour, range, text, tick, titled, write_png, Area, PlotError};

/// One line: `(x, y)` points in drawing order.
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// The legend entry (no legend when a panel has one series).
    pub label: String,
    /// The points; non-finite values are skipped.
    pub points: Vec<(f64, f64)>,
}

/// One chart of the grid.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Its caption.
    pub title: String,
    /// The x axis label, with unit.
    pub x_label: String,
    /// The y axis label, with unit.
    pub y_label: String,
    /// Its lines.
    pub series: Vec<Series>,
    /// Draw a dot at every point (for short series such as sweeps).
    pub markers: bool,
    /// Vertical dashed markers at these x values, with a note (e.g. "attack on").
    pub marks: Vec<(f64, String)>,
}

/// Draws `panels` in a grid of `cols` columns, each `panel_px` pixels, under `title`.
pub fn panels_png(
    path: &Path,
    title: &str,
    panels: &[Panel],
    cols: usize,
    panel_px: (u32, u32),
) -> Result<(), PlotError> {
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    if panels.iter().all(|p| p.series.iter().all(|s| s.points.is_empty())) {
        return Err(PlotError::Input { path: path.into(), what: "no points to draw".into() });
    }
    let size = (panel_px.0 * cols as u32, panel_px.1 * rows as u32 + 40);
    write_png(path, size, |root| {
        let body = titled(root, title)?;
        for (panel, area) in panels.iter().zip(body.split_evenly((rows, cols))) {
            draw_panel(&area, panel)?;
        }
        Ok(())
    })
}

fn draw_panel(area: &Area, panel: &Panel) -> Result<(), String> {
    let pts = || panel.series.iter().flat_map(|s| s.points.iter());
    let (Some(xr), Some(yr)) = (range(pts().map(|p| p.0)), range(pts().map(|p| p.1))) else {
        return Ok(());
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, text(18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .label_style(text(13))
        .axis_desc_style(text(15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    for (x, note) in &panel.marks {
        let dash = DashedLineSeries::new([(*x, yr.0), (*x, yr.1)], 6, 4, BLACK.stroke_width(1));
        chart.draw_series(dash).map_err(|e| e.to_string())?;
        chart.draw_series([Text::new(note.clone(), (*x, yr.1), text(13))]).map_err(|e| e.to_string())?;
    }
    for (i, s) in panel.series.iter().enumerate() {
        let c = colour(i);
        let finite: Vec<(f64, f64)> =
            s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
        let drawn = chart
            .draw_series(LineSeries::new(finite.clone(), c.stroke_width(2)))
            .map_err(|e| e.to_string())?;
        if panel.series.len() > 1 {
            drawn
                .label(&s.label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c.stroke_width(3)));
        }
        if panel.markers {
            chart
                .draw_series(finite.iter().map(|&p| Circle::new(p, 3, c.filled())))
                .map_err(|e| e.to_string())?;
        }
    }
    if panel.series.len() > 1 {
        chart
            .configure_series_labels()
            .label_font(text(13))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::testing::{coloured_pixels, decode, tempdir};
    use super::*;

    fn panel(n: usize) -> Panel {
        Panel {
            title: "reward".into(),
            x_label: "iteration".into(),
            y_label: "reward per step".into(),
            series: (0..n)
                .map(|k| Series {
                    label: format!("s{k}"),
                    points: (0..20).map(|i| (i as f64, (i * (k + 1)) as f64)).collect(),
                })
                .collect(),
            markers: true,
            marks: vec![(5.0, "attack on".into())],
        }
    }

    #[test]
    fn draws_a_grid_with_coloured_lines() {
        let path = tempdir("lines").join("grid.png");
        panels_png(&path, "Test", &[panel(1), panel(3), panel(2)], 2, (300, 200)).unwrap();
        let (w, h, rgb) = decode(&path);
        assert_eq!((w, h), (600, 440));
        assert!(coloured_pixels(&rgb) > 500);
    }

    #[test]
    fn refuses_an_empty_figure() {
        let path = tempdir("lines-empty").join("e.png");
        let empty = Panel { title: "x".into(), ..Panel::default() };
        assert!(matches!(panels_png(&path, "T", &[empty], 1, (100, 100)), Err(PlotError::Input { .. })));
        assert!(!path.exists());
    }
}
