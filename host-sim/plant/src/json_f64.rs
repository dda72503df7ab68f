//! Floats in JSON, non-finite ones included: serde_json writes NaN and infinities as `null`
//! and cannot read `null` back as a float, so an episode whose figures went non-finite
//! could not cross a shard's partial. With `#[serde(with = "crate::json_f64")]` a finite
//! value is a JSON number as before, and NaN, `inf` and `-inf` are the strings `"NaN"`,
//! `"inf"` and `"-inf"`; both read back to the same value (NaN as NaN).

use serde::{Deserialize, Deserializer, Serializer};

/// Writes `v`: a number when finite, else its name.
pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    match *v {
        x if x.is_finite() => s.serialize_f64(x),
        x if x.is_nan() => s.serialize_str("NaN"),
        x if x > 0.0 => s.serialize_str("inf"),
        _ => s.serialize_str("-inf"),
    }
}

/// A number, or one of the names [`serialize`] writes.
#[derive(Deserialize)]
#[serde(untagged)]
enum Repr {
    Number(f64),
    // Owned: a `serde_json::Value` (what merge reads partials into) lends no strings.
    Name(String),
}

/// Reads what [`serialize`] writes.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    match Repr::deserialize(d)? {
        Repr::Number(x) => Ok(x),
        Repr::Name(name) => match name.as_str() {
            "NaN" => Ok(f64::NAN),
            "inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            other => Err(serde::de::Error::custom(format!("{other:?} is not a number"))),
        },
    }
}

#[cfg(test)]
mod tests {
    #[derive(Debug, serde::Serialize, serde::Deserialize)]
    struct Figure(#[serde(with = "super")] f64);

    /// Through text, and through a `serde_json::Value` (as merge reads partials).
    fn round_trip(x: f64) -> f64 {
        let text = serde_json::to_string(&Figure(x)).unwrap();
        let direct = serde_json::from_str::<Figure>(&text).unwrap().0;
        let value: serde_json::Value = serde_json::from_str(&text).unwrap();
        let via_value = serde_json::from_value::<Figure>(value).unwrap().0;
        assert!(direct.to_bits() == via_value.to_bits() || (direct.is_nan() && via_value.is_nan()));
        direct
    }

    #[test]
    fn non_finite_figures_cross_json_and_finite_ones_keep_their_bits() {
        assert!(round_trip(f64::NAN).is_nan());
        assert_eq!(round_trip(f64::INFINITY), f64::INFINITY);
        assert_eq!(round_trip(f64::NEG_INFINITY), f64::NEG_INFINITY);
        for x in [0.0, -0.0, 0.1, -1.0e-300, 0.5948172364, f64::MAX] {
            assert_eq!(round_trip(x).to_bits(), x.to_bits(), "{x}");
        }
        assert_eq!(serde_json::to_string(&Figure(1.5)).unwrap(), "1.5");
        assert!(serde_json::from_str::<Figure>("\"huge\"").is_err());
    }
}
