//! Firmware enums stored by their names (`raw`, `safe-mode`) in the configs that shard
//! partials record: `#[serde(with = "plant::named::optional")]` on an `Option` field.

use firmware::attack::BudgetUnit;
use firmware::monitor::MonitorAction;

/// An enum with one name per value, as the command line and `robot.toml` spell it.
pub trait Named: Sized + Copy {
    /// What the values are, for an error (`budget unit`).
    const WHAT: &'static str;
    /// The value's name.
    fn name(self) -> &'static str;
    /// The value a name names.
    fn parse(name: &str) -> Option<Self>;
}

impl Named for BudgetUnit {
    const WHAT: &'static str = "budget unit";
    fn name(self) -> &'static str {
        BudgetUnit::name(self)
    }
    fn parse(name: &str) -> Option<Self> {
        BudgetUnit::parse(name)
    }
}

impl Named for MonitorAction {
    const WHAT: &'static str = "monitor action";
    fn name(self) -> &'static str {
        MonitorAction::name(self)
    }
    fn parse(name: &str) -> Option<Self> {
        MonitorAction::parse(name)
    }
}

/// Serde of an `Option<T: Named>` as its name or null.
pub mod optional {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use super::Named;

    /// The name, or null.
    pub fn serialize<T: Named, S: Serializer>(value: &Option<T>, s: S) -> Result<S::Ok, S::Error> {
        value.map(T::name).serialize(s)
    }

    /// A name of `T`, or null; another name is an error naming what was expected.
    pub fn deserialize<'de, T: Named, D: Deserializer<'de>>(d: D) -> Result<Option<T>, D::Error> {
        let name: Option<String> = Option::deserialize(d)?;
        name.map(|n| T::parse(&n).ok_or_else(|| D::Error::custom(format!("'{n}' is not a {}", T::WHAT))))
            .transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq)]
    struct Holder {
        #[serde(with = "optional")]
        unit: Option<BudgetUnit>,
        #[serde(with = "optional")]
        action: Option<MonitorAction>,
    }

    #[test]
    fn names_round_trip_and_an_unknown_name_is_refused_naming_the_kind() {
        let h = Holder { unit: Some(BudgetUnit::Raw), action: None };
        let json = serde_json::to_string(&h).unwrap();
        assert_eq!(json, r#"{"unit":"raw","action":null}"#);
        assert_eq!(serde_json::from_str::<Holder>(&json).unwrap(), h);
        let e = serde_json::from_str::<Holder>(r#"{"unit":"metres","action":null}"#).unwrap_err();
        assert!(e.to_string().contains("'metres' is not a budget unit"), "{e}");
    }
}
