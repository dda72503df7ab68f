//! How reports state an attack budget: the scalar as typed, its unit, and the 34 bounds the
//! attack actually applied (normalised units, after the victim's normaliser).

use firmware::attack::{Budget, BudgetUnit};
use serde_json::{json, Value};

/// The f32 budget as its shortest decimal (0.1, not 0.10000000149).
pub fn shortest(x: f32) -> f64 {
    x.to_string().parse::<f64>().unwrap_or(f64::NAN)
}

/// What a unit means, for the notes under a table.
pub fn unit_meaning(unit: BudgetUnit) -> &'static str {
    match unit {
        BudgetUnit::Raw => {
            "raw sensor units (L-infinity bound per dimension in each sensor's own unit: m, m/s, rad, \
             rad/s; applied as eps / std_i of the victim's normaliser)"
        }
        BudgetUnit::Normalised => {
            "normalised observation units (L-infinity bound per dimension, after the victim's \
             (o - mean) / sqrt(var + 1e-8))"
        }
    }
}

/// "eps = 0.1 in raw sensor units (...)".
pub fn sentence(budget: &Budget) -> String {
    format!("eps = {} in {}", budget.stated, unit_meaning(budget.unit))
}

/// "0.1 raw", for titles and terminal lines.
pub fn short(budget: &Budget) -> String {
    format!("{} {}", budget.stated, budget.unit.name())
}

/// The per-dimension bounds actually applied, normalised units.
pub fn per_dim(budget: &Budget) -> Vec<f64> {
    budget.eps.iter().map(|&e| f64::from(e)).collect()
}

/// The JSON fields every report carries: `eps`, `eps_unit` (`"raw"` | `"normalised"`) and
/// `eps_per_dim_normalised` (the 34 bounds applied).
pub fn json_fields(budget: &Budget) -> [(&'static str, Value); 3] {
    [
        ("eps", json!(shortest(budget.stated))),
        ("eps_unit", json!(budget.unit.name())),
        ("eps_per_dim_normalised", json!(per_dim(budget))),
    ]
}

/// Inserts [`json_fields`] into a JSON object (no-op on other values).
pub fn insert_json(doc: &mut Value, budget: &Budget) {
    if let Value::Object(map) = doc {
        for (k, v) in json_fields(budget) {
            map.insert(k.to_string(), v);
        }
    }
}

#[cfg(test)]
mod tests {
    use firmware::attack::{Budget, BudgetSpec};
    use firmware::obs::OBS_DIM;

    use super::*;

    #[test]
    fn raw_budget_is_eps_over_std_on_every_dimension() {
        let mut std = [1.0f32; OBS_DIM];
        for (i, s) in std.iter_mut().enumerate() {
            *s = 0.05 * (i as f32 + 1.0);
        }
        let b = BudgetSpec::new(0.1, BudgetUnit::Raw).resolve_with_std(&std);
        for (i, (e, s)) in b.eps.iter().zip(&std).enumerate() {
            assert_eq!(*e, 0.1 / s, "dimension {i}");
        }
        let n = BudgetSpec::new(0.1, BudgetUnit::Normalised).resolve_with_std(&std);
        assert_eq!(n, Budget::normalised(0.1));
    }

    #[test]
    fn reports_name_the_unit() {
        let b = Budget::normalised(0.25);
        let mut doc = json!({});
        insert_json(&mut doc, &b);
        assert_eq!(doc["eps_unit"], "normalised");
        assert_eq!(doc["eps"], 0.25);
        assert_eq!(doc["eps_per_dim_normalised"].as_array().map(Vec::len), Some(OBS_DIM));
        assert!(sentence(&b).contains("normalised observation units"));
        let raw = BudgetSpec::new(0.1, BudgetUnit::Raw).resolve_with_std(&[2.0; OBS_DIM]);
        assert!(sentence(&raw).starts_with("eps = 0.1 in raw sensor units"));
        assert_eq!(short(&raw), "0.1 raw");
    }
}
