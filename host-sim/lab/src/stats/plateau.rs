//! Whether a learning curve has reached a plateau: the change of its least-squares line
//! across the last part of the run, relative to the level there.
//!
//! Contract: over the last `fraction` of the points (at least 2), fit `y = a + b x` by least
//! squares on the point index; the change is `b * (n - 1)`, the line's rise across the
//! window, and the percentage is that change over a scale: the mean `|y|` of the window, or a
//! given one (the mask entropy's is its range, 34 ln 2 nats: an entropy that approaches 0
//! would otherwise never count as flat). A trend is robust to the iteration-to-iteration noise
//! that a max - min would count as movement.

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
    /// What the change is a percentage of (`None`: the window's mean magnitude).
    pub scale: Option<f64>,
}

impl PlateauCheck {
    /// The change is within the limit.
    pub fn met(&self) -> bool {
        self.change_pct.abs() < self.limit_pct
    }
}

/// The least-squares change across the last `fraction` of `values`, in % of `scale` (`None`:
/// of the window's mean magnitude); `None` with fewer than 2 points in the window, a
/// non-finite value or a zero scale. Returns the window's 1-based bounds too.
pub fn trend_change_pct(values: &[f64], fraction: f64, scale: Option<f64>) -> Option<((usize, usize), f64)> {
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
    let level = scale.unwrap_or_else(|| w.iter().map(|v| v.abs()).sum::<f64>() / nf);
    if level == 0.0 || !level.is_finite() {
        return None;
    }
    let change = sxy / sxx * (nf - 1.0);
    Some(((values.len() - n + 1, values.len()), 100.0 * change / level))
}

/// One column's limit: the largest change allowed, % of `scale` (None: of the window's mean
/// magnitude).
#[derive(Clone, Debug, PartialEq)]
pub struct Limit {
    /// The curve column.
    pub column: String,
    /// The largest change allowed, %.
    pub pct: f64,
    /// What the change is measured against.
    pub scale: Option<f64>,
}

/// The mask entropy's range, `34 ln 2` nats: its plateau is judged against it.
pub const MASK_ENTROPY_RANGE: f64 = firmware::obs::OBS_DIM as f64 * std::f64::consts::LN_2;

/// Checks every limit of `table` over its last `fraction`; a missing column or a window that
/// cannot be judged is an error naming it.
pub fn check_curve(
    table: &crate::plot::curves::CurveTable,
    limits: &[Limit],
    fraction: f64,
) -> Result<Vec<PlateauCheck>, String> {
    limits
        .iter()
        .map(|Limit { column, pct: limit, scale }| {
            let values = table
                .column(column)
                .ok_or_else(|| format!("{}: no column `{column}`", table.source.display()))?;
            let (window, change_pct) = trend_change_pct(&values, fraction, *scale).ok_or_else(|| {
                format!("{}: `{column}` has too few finite, non-zero points to judge", table.source.display())
            })?;
            Ok(PlateauCheck { column: column.clone(), window, change_pct, limit_pct: *limit, scale: *scale })
        })
        .collect()
}

/// The options of `host-sim plateau`.
#[derive(Clone, Debug)]
pub struct PlateauOptions {
    /// A trainer's learning-curve CSV (`curve.csv`, `robots/<robot>/training/*_curve.csv`).
    pub curve: std::path::PathBuf,
    /// `COLUMN=PCT` or `COLUMN=PCT@SCALE`: the largest change allowed in that column, % of the
    /// window's mean magnitude or of SCALE (repeatable; default `victim_reward=1` or
    /// `mean_reward=1`, and `mask_entropy_nats=3@23.57` (its range) or `mean_std=3`).
    pub limits: Vec<Limit>,
    /// The part of the run judged, from its end, in (0, 1].
    pub last: f64,
}

pub fn parse_limit(s: &str) -> Result<Limit, String> {
    let (c, v) = s.split_once('=').ok_or_else(|| format!("'{s}' is not COLUMN=PCT[@SCALE]"))?;
    let (pct, scale) = match v.split_once('@') {
        Some((p, sc)) => (p, Some(sc)),
        None => (v, None),
    };
    let positive = |x: &str| x.trim().parse::<f64>().ok().filter(|p| p.is_finite() && *p > 0.0);
    match (positive(pct), scale.map(positive)) {
        (Some(p), None) if !c.is_empty() => Ok(Limit { column: c.into(), pct: p, scale: None }),
        (Some(p), Some(Some(sc))) if !c.is_empty() => Ok(Limit { column: c.into(), pct: p, scale: Some(sc) }),
        _ => Err(format!("'{s}': PCT and SCALE must be positive numbers")),
    }
}

pub fn parse_fraction(s: &str) -> Result<f64, String> {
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
pub fn default_limits(header: &[String]) -> Vec<Limit> {
    let has = |c: &&&str| header.iter().any(|h| h == **c);
    let mut limits: Vec<Limit> = ["victim_reward", "mean_reward"]
        .iter()
        .find(has)
        .map(|c| Limit { column: (*c).into(), pct: 1.0, scale: None })
        .into_iter()
        .collect();
    if has(&&"mask_entropy_nats") {
        limits.push(Limit { column: "mask_entropy_nats".into(), pct: 3.0, scale: Some(MASK_ENTROPY_RANGE) });
    } else if has(&&"mean_std") {
        limits.push(Limit { column: "mean_std".into(), pct: 3.0, scale: None });
    }
    limits
}

/// Runs `host-sim plateau`: one line per column, then the verdict.
pub fn run(o: &PlateauOptions) -> anyhow::Result<String> {
    let table = crate::plot::curves::CurveTable::read(&o.curve)?;
    let limits = if o.limits.is_empty() { default_limits(&table.header) } else { o.limits.clone() };
    let checks = check_curve(&table, &limits, o.last).map_err(anyhow::Error::msg)?;
    let mut out = String::new();
    for c in &checks {
        out.push_str(&format!(
            "{}: {:+.2}% of {} over points {}-{} (limit {}%): {}\n",
            c.column,
            c.change_pct,
            c.scale.map_or_else(|| "its level".to_string(), |s| format!("{s:.2}")),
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
    fn an_entropy_near_zero_is_judged_against_its_range() {
        // 0.8 -> 0.4 nats over the window: -67% of its level, -1.7% of 34 ln 2.
        let h: Vec<f64> = (0..100).map(|i| 0.8 - 0.4 * i as f64 / 99.0).collect();
        let (_, own) = trend_change_pct(&h, 1.0, None).unwrap();
        let (_, ranged) = trend_change_pct(&h, 1.0, Some(MASK_ENTROPY_RANGE)).unwrap();
        assert!((own + 66.7).abs() < 0.5 && (ranged + 1.70).abs() < 0.05, "{own} {ranged}");
        assert_eq!(parse_limit("h=3@23.57"), Ok(Limit { column: "h".into(), pct: 3.0, scale: Some(23.57) }));
        assert!(parse_limit("h=3@0").is_err() && parse_limit("h=-1").is_err() && parse_limit("=1").is_err());
    }

    #[test]
    fn a_flat_noisy_curve_is_a_plateau_and_a_rising_one_is_not() {
        let flat: Vec<f64> = (0..500).map(|i| 1.0 + 0.01 * ((i * 7919 % 13) as f64 - 6.0)).collect();
        let (w, pct) = trend_change_pct(&flat, 0.2, None).unwrap();
        assert_eq!(w, (401, 500));
        assert!(pct.abs() < 0.5, "{pct}");
        let rising: Vec<f64> = (0..500).map(|i| 1.0 + 0.001 * i as f64).collect();
        // The last 100 points rise by 0.099 on a level of about 1.45: 6.8%.
        let (_, pct) = trend_change_pct(&rising, 0.2, None).unwrap();
        assert!((pct - 100.0 * 0.099 / 1.4505).abs() < 0.01, "{pct}");
    }

    #[test]
    fn unjudgeable_windows_are_none() {
        assert!(trend_change_pct(&[1.0], 0.2, None).is_none());
        assert!(trend_change_pct(&[0.0; 20], 0.2, None).is_none());
        assert!(
            trend_change_pct(&[1.0, f64::NAN, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], 1.0, None).is_none()
        );
    }
}
