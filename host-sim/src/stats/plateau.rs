//! Whether a learning curve has reached a plateau: the change of its least-squares line
//! across the last part of the run, relative to the level there.
//!
//! Contract: over the last `fraction` of the points (at least 2), fit `y = a + b x` by least
//! squares on the point index; the change is `b * (n - 1)`, the line's rise across the
//! window, and the percentage is that change over the mean `|y|` of the window. A trend is
//! robust to the iteration-to-iteration noise that a max - min would count as movement.

/// One column's verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct PlateauCheck {
    /// The curve column.
    pub column: String,
    /// First and last iteration of the window (1-based point positions).
    pub window: (usize, usize),
    /// The line's change across the window, % of the window's mean magnitude.
    pub change_pct: f64,
    /// The largest change allowed, %.
    pub limit_pct: f64,
}

impl PlateauCheck {
    /// The change is within the limit.
    pub fn met(&self) -> bool {
        self.change_pct.abs() < self.limit_pct
    }
}

/// The least-squares change across the last `fraction` of `values`, in % of the window's mean
/// magnitude; `None` with fewer than 2 points in the window, a non-finite value or a zero
/// level. Returns the window's 1-based bounds too.
pub fn trend_change_pct(values: &[f64], fraction: f64) -> Option<((usize, usize), f64)> {
    let n = ((values.len() as f64 * fraction).round() as usize).min(values.len());
    if n < 2 || !(0.0..=1.0).contains(&fraction) {
        return None;
    }
    let w = &values[values.len() - n..];
    if w.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let nf = n as f64;
    let mx = (nf - 1.0) / 2.0;
    let my = w.iter().sum::<f64>() / nf;
    let sxy: f64 = w.iter().enumerate().map(|(i, y)| (i as f64 - mx) * (y - my)).sum();
    let sxx: f64 = (0..n).map(|i| (i as f64 - mx).powi(2)).sum();
    let level = w.iter().map(|v| v.abs()).sum::<f64>() / nf;
    if level == 0.0 {
        return None;
    }
    let change = sxy / sxx * (nf - 1.0);
    Some(((values.len() - n + 1, values.len()), 100.0 * change / level))
}

/// Checks every `(column, limit %)` of `table` over its last `fraction`; a missing column or
/// a window that cannot be judged is an error naming it.
pub fn check_curve(
    table: &crate::plot::curves::CurveTable,
    limits: &[(&str, f64)],
    fraction: f64,
) -> Result<Vec<PlateauCheck>, String> {
    limits
        .iter()
        .map(|(column, limit)| {
            let values = table
                .column(column)
                .ok_or_else(|| format!("{}: no column `{column}`", table.source.display()))?;
            let (window, change_pct) = trend_change_pct(&values, fraction).ok_or_else(|| {
                format!("{}: `{column}` has too few finite, non-zero points to judge", table.source.display())
            })?;
            Ok(PlateauCheck { column: (*column).to_string(), window, change_pct, limit_pct: *limit })
        })
        .collect()
}

/// The options of `host-sim plateau`.
#[derive(Clone, Debug, clap::Args)]
pub struct PlateauOptions {
    /// A trainer's learning-curve CSV (`curve.csv`, `robots/<robot>/training/*_curve.csv`).
    pub curve: std::path::PathBuf,
    /// `COLUMN=PCT`: the largest change allowed in that column (repeatable; default
    /// `victim_reward=1` or `mean_reward=1`, and `mask_entropy_nats=3` or `mean_std=3` where the curve has one).
    #[arg(long = "limit", value_parser = parse_limit)]
    pub limits: Vec<(String, f64)>,
    /// The part of the run judged, from its end, in (0, 1].
    #[arg(long, default_value_t = 0.2, value_parser = parse_fraction)]
    pub last: f64,
}

fn parse_limit(s: &str) -> Result<(String, f64), String> {
    let (c, v) = s.split_once('=').ok_or_else(|| format!("'{s}' is not COLUMN=PCT"))?;
    match v.trim().parse::<f64>() {
        Ok(p) if p.is_finite() && p > 0.0 && !c.is_empty() => Ok((c.to_string(), p)),
        _ => Err(format!("'{s}': PCT must be a positive number")),
    }
}

fn parse_fraction(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(f) if f > 0.0 && f <= 1.0 => Ok(f),
        _ => Err(format!("'{s}' is not in (0, 1]")),
    }
}

impl PlateauOptions {
    /// The files it reads.
    pub fn paths(&self) -> crate::paths::Io {
        let mut io = crate::paths::Io::new();
        io.input("the curve", &self.curve);
        io
    }
}

/// The default limits for a curve with this header.
pub fn default_limits(header: &[String]) -> Vec<(String, f64)> {
    let has = |c: &&&str| header.iter().any(|h| h == **c);
    let mut limits: Vec<(String, f64)> = ["victim_reward", "mean_reward"]
        .iter()
        .find(has)
        .map(|c| ((*c).to_string(), 1.0))
        .into_iter()
        .collect();
    if let Some(c) = ["mask_entropy_nats", "mean_std"].iter().find(has) {
        limits.push(((*c).to_string(), 3.0));
    }
    limits
}

/// Runs `host-sim plateau`: one line per column, then the verdict.
pub fn run(o: &PlateauOptions) -> anyhow::Result<String> {
    let table = crate::plot::curves::CurveTable::read(&o.curve)?;
    let limits = if o.limits.is_empty() { default_limits(&table.header) } else { o.limits.clone() };
    let refs: Vec<(&str, f64)> = limits.iter().map(|(c, p)| (c.as_str(), *p)).collect();
    let checks = check_curve(&table, &refs, o.last).map_err(anyhow::Error::msg)?;
    let mut out = String::new();
    for c in &checks {
        out.push_str(&format!(
            "{}: {:+.2}% over points {}-{} (limit {}%): {}\n",
            c.column,
            c.change_pct,
            c.window.0,
            c.window.1,
            c.limit_pct,
            if c.met() { "flat" } else { "still moving" }
        ));
    }
    let met = checks.iter().all(PlateauCheck::met);
    out.push_str(if met { "plateau: yes\n" } else { "plateau: no\n" });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_noisy_curve_is_a_plateau_and_a_rising_one_is_not() {
        let flat: Vec<f64> = (0..500).map(|i| 1.0 + 0.01 * ((i * 7919 % 13) as f64 - 6.0)).collect();
        let (w, pct) = trend_change_pct(&flat, 0.2).unwrap();
        assert_eq!(w, (401, 500));
        assert!(pct.abs() < 0.5, "{pct}");
        let rising: Vec<f64> = (0..500).map(|i| 1.0 + 0.001 * i as f64).collect();
        // The last 100 points rise by 0.099 on a level of about 1.45: 6.8%.
        let (_, pct) = trend_change_pct(&rising, 0.2).unwrap();
        assert!((pct - 100.0 * 0.099 / 1.4505).abs() < 0.01, "{pct}");
    }

    #[test]
    fn unjudgeable_windows_are_none() {
        assert!(trend_change_pct(&[1.0], 0.2).is_none());
        assert!(trend_change_pct(&[0.0; 20], 0.2).is_none());
        assert!(trend_change_pct(&[1.0, f64::NAN, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], 1.0).is_none());
    }
}
