//! The assist's settings by key, as the scene files name them (`[assist] safety_distance_m`):
//! the table of every setting, one setting changed, and the one check a new set of settings
//! must pass before it flies. The console's assist panel, the live view's parameters and
//! what-if all change settings through here, so a value one of them refuses, each refuses, for
//! the same reason.

use anyhow::{bail, Context as _};
use assist::{AssistConfig, AssistError};

/// Every setting, by key (an unset optional setting has no entry).
pub fn table(config: &AssistConfig) -> anyhow::Result<toml::Table> {
    match toml::Value::try_from(config).context("the assist settings as a table")? {
        toml::Value::Table(t) => Ok(t),
        other => bail!("the assist settings are not a table but {}", other.type_str()),
    }
}

/// Every key a setting can have, unset optional ones included.
pub fn keys() -> Vec<String> {
    // The JSON schema names every field, where the table omits an unset optional one.
    let schema = schemars::schema_for!(AssistConfig);
    let properties = schema.get("properties").and_then(serde_json::Value::as_object);
    properties.map(|p| p.keys().cloned().collect()).unwrap_or_default()
}

/// `config` with `key` set to `value`, checked ([`check`]); an unknown key, a value of the
/// wrong type or one the assist refuses is an error naming the key and the reason.
pub fn with(config: &AssistConfig, key: &str, value: toml::Value) -> anyhow::Result<AssistConfig> {
    with_all(config, [(key.to_owned(), value)])
}

/// `config` with every `(key, value)` set, then checked once (settings that depend on each
/// other change together).
pub fn with_all(
    config: &AssistConfig,
    changes: impl IntoIterator<Item = (String, toml::Value)>,
) -> anyhow::Result<AssistConfig> {
    let known = keys();
    let mut table = table(config)?;
    let mut named = Vec::new();
    for (key, value) in changes {
        if !known.contains(&key) {
            bail!("{key}: no such assist setting (known: {})", known.join(", "));
        }
        table.insert(key.clone(), value);
        named.push(key);
    }
    let changed: AssistConfig = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| anyhow::anyhow!("{}: {}", named.join(", "), e.message().trim()))?;
    check(&changed)?;
    Ok(changed)
}

/// Whether `config` can fly: the check [`super::FlightCycle::reconfigure`] makes (building the
/// assist), made without changing anything.
pub fn check(config: &AssistConfig) -> Result<(), AssistError> {
    assist::build_avoidance(config.clone()).map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_setting_changes_by_key_and_bad_ones_are_refused_with_the_reason() {
        let base = AssistConfig::default();
        let changed = with(&base, "safety_distance_m", toml::Value::Float(0.5)).unwrap();
        assert_eq!(changed.safety_distance_m, 0.5);
        // An integer where a number is meant is that number.
        assert_eq!(with(&base, "moving_mu", toml::Value::Integer(2)).unwrap().moving_mu, 2.0);
        // A change another setting forbids is refused with the rule that forbids it.
        let e = with(&base, "safety_distance_m", toml::Value::Float(1.0)).unwrap_err().to_string();
        assert!(e.contains("inner_height_m") && e.contains("outer_height_m"), "{e}");
        let e = with(&base, "safety_distance_m", toml::Value::Float(-1.0)).unwrap_err().to_string();
        assert!(e.contains("safety_distance_m") && e.contains("-1"), "{e}");
        let e = with(&base, "no_such_key", toml::Value::Float(1.0)).unwrap_err().to_string();
        assert!(e.contains("no_such_key: no such assist setting"), "{e}");
        let e = with(&base, "hazard_memory", toml::Value::String("yes".into())).unwrap_err().to_string();
        assert!(e.contains("hazard_memory"), "{e}");
        // An optional setting that is unset still has a key.
        assert!(keys().iter().any(|k| k == "inner_width_m"));
        assert!(!table(&base).unwrap().contains_key("inner_width_m"));
        assert_eq!(with(&base, "inner_width_m", toml::Value::Float(0.9)).unwrap().inner_width_m, Some(0.9));
    }
}
