//! Figures as PNG files: plotters draws into an RGB buffer, the `png` crate encodes it, the
//! file is written atomically. Text uses the bundled DejaVu Sans (`assets/fonts`), so a
//! figure looks the same on every machine and needs no system fonts.
//!
//! One concept a file: [`lines`] (panels of line series: learning curves, eps sweeps),
//! [`boxplot`] (per-episode distributions), [`heatmap`] (values over time x dimension),
//! [`curves`] (a trainer's curve CSV as a figure). The lab's `compare-curves` command is
//! host-sim's `plot::compare`.

pub mod boxplot;
pub mod curves;
pub mod heatmap;
pub mod lines;

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing failed (a plotters error, as text: its type is generic over the backend).
    #[error("drawing {path}: {cause}")]
    Draw {
        /// The figure.
        path: PathBuf,
        /// What plotters said.
        cause: String,
    },
    /// Encoding or writing the PNG failed.
    #[error("writing {path}: {cause}")]
    Write {
        /// The figure.
        path: PathBuf,
        /// The cause.
        cause: String,
    },
    /// The input has nothing to draw, or the wrong shape.
    #[error("{path}: {what}")]
    Input {
        /// The figure (or its source file).
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// The family name figures use for text.
pub const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            // The bundled font parses (tested): an error here would only lose the text.
            let _ = plotters::style::register_font(FONT, style, FONT_BYTES);
        }
    });
}

/// The area a figure is drawn on.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// A drawing error as text (plotters' error types are generic over the backend).
pub fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |cause| PlotError::Draw { path: path.into(), cause }
}

/// Draws a `width` x `height` pixel figure with `draw` on a white background and writes it
/// to `path` as PNG (temp file + rename). `draw` returns drawing errors as text.
pub fn write_png(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&Area) -> Result<(), String>,
) -> Result<(), PlotError> {
    register_fonts();
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string()).map_err(draw_err(path))?;
        draw(&root).map_err(draw_err(path))?;
        root.present().map_err(|e| e.to_string()).map_err(draw_err(path))?;
    }
    let png = encode_png(&rgb, width, height)
        .map_err(|e| PlotError::Write { path: path.into(), cause: e.to_string() })?;
    plant::image_io::write_atomic(path, &png)
        .map_err(|e| PlotError::Write { path: path.into(), cause: e.to_string() })
}

fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Balanced);
    let mut writer = enc.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

/// Series colours: distinguishable, colour-blind-safe (Okabe-Ito), in order of use.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
    RGBColor(0, 0, 0),
];

/// The `i`-th series colour (cycling).
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// A text style of `size` pixels in the bundled font.
pub fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().into()
}

/// A figure title drawn across the top of `area`; returns the area below it.
pub fn titled<'a>(area: &Area<'a>, title: &str) -> Result<Area<'a>, String> {
    area.titled(title, (FONT, 24).into_font()).map_err(|e| e.to_string())
}

/// An axis tick label: integers without decimals, others with 3 significant
/// digits and no trailing zeros (plotters' default prints "20.0" and "0.30000000000000004").
pub fn tick(v: &f64) -> String {
    if v.fract().abs() < 1e-9 || v.abs() >= 100.0 {
        return format!("{v:.0}").replace("-0", "0");
    }
    let decimals = (2 - v.abs().log10().floor() as i32).clamp(1, 6) as usize;
    let s = format!("{v:.decimals$}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// `(min, max)` of finite values, widened so that a flat series still gets a visible range.
pub fn range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return None;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.05 * lo.abs().max(1e-3) };
    Some((lo - pad, hi + pad))
}

/// Helpers for the tests of figures, here and in the crates above: decode a PNG, count its
/// drawn pixels, make a fresh temporary folder. They panic on any error.
pub mod testing {
    use std::path::{Path, PathBuf};

    /// Decodes a PNG file: (width, height, RGB bytes).
    pub fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// Pixels that are neither white nor grey: drawn data.
    pub fn coloured_pixels(rgb: &[u8]) -> usize {
        rgb.chunks(3).filter(|p| p.iter().max().unwrap() - p.iter().min().unwrap() > 40).count()
    }

    /// A fresh folder under the system's temporary directory.
    pub fn tempdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("host-sim-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}

#[cfg(test)]
mod tests {
    use super::testing::{decode, tempdir};
    use super::*;

    #[test]
    fn bundled_font_parses() {
        assert!(plotters::style::register_font("test-font", FontStyle::Normal, FONT_BYTES).is_ok());
    }

    #[test]
    fn a_figure_with_text_round_trips_through_png() {
        let dir = tempdir("plot-roundtrip");
        let path = dir.join("t.png");
        write_png(&path, (200, 80), |area| {
            area.draw_text("Hello 42", &text(30), (10, 20)).map_err(|e| e.to_string())
        })
        .unwrap();
        let (w, h, rgb) = decode(&path);
        assert_eq!((w, h), (200, 80));
        let dark = rgb.chunks(3).filter(|p| p[0] < 128).count();
        assert!(dark > 100, "the text drew {dark} dark pixels");
    }

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(&20.0), "20");
        assert_eq!(tick(&0.30000000000000004), "0.3");
        assert_eq!(tick(&-0.25), "-0.25");
        assert_eq!(tick(&0.0012345), "0.00123");
        assert_eq!(tick(&-0.0), "0");
        assert_eq!(tick(&1234.5), "1234");
    }

    #[test]
    fn range_widens_flat_series_and_skips_nan() {
        assert_eq!(range([f64::NAN]), None);
        let (lo, hi) = range([2.0, 2.0, f64::NAN]).unwrap();
        assert!(lo < 2.0 && hi > 2.0);
        let (lo, hi) = range([0.0, 10.0]).unwrap();
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 10.5).abs() < 1e-12);
    }
}
