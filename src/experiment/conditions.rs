//! A config's own conditions: `[conditions.NAME]` tables of term weights and sensor gains
//! (docs/model.md §3, docs/commands.md), checked with the key named, and the `Terms` a
//! world of each condition, preset or own, runs with.

use crate::error::{ConfigError, Result};
use crate::records::{Bound, Condition, Terms, TERMS};
use std::collections::BTreeMap;

/// The key of a condition's sensor gains, beside its terms.
pub const GAIN: &str = "gain";

/// A config's own conditions by name, as the config gives them: each key a term of `TERMS`
/// or `gain`, each value a number (for all three sensors) or `[food, distractor, touch]`.
pub type OwnConditions = BTreeMap<String, toml::Table>;

fn invalid(key: String, why: String) -> crate::error::Error {
    ConfigError::Invalid { message: format!("{key}: {why}") }.into()
}

/// A weight or gain's value as three numbers, or why it is none.
fn three(key: &str, v: &toml::Value, bound: Bound) -> Result<[f32; 3]> {
    let number = |v: &toml::Value| match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    let values: Vec<f64> = match v {
        toml::Value::Array(a) => {
            if a.len() != 3 {
                return Err(invalid(
                    key.into(),
                    format!("a list gives the three sensors [food, distractor, touch], got {} values", a.len()),
                ));
            }
            a.iter()
                .map(number)
                .collect::<Option<_>>()
                .ok_or_else(|| invalid(key.into(), "the list's values must be numbers, as [1, 0.5, 0]".into()))?
        }
        v => vec![
            number(v)
                .ok_or_else(|| { invalid(key.into(), format!("must be a number or a list of three, got {v}")) })?;
            3
        ],
    };
    if let Some((v, why)) = values.iter().find_map(|&v| Some((v, bound.violation(v)?))) {
        return Err(ConfigError::OutOfRange { key: key.into(), value: v.to_string(), why }.into());
    }
    Ok([values[0] as f32, values[1] as f32, values[2] as f32])
}

/// The terms of an own condition's table (`key`: its config key, for the messages).
pub fn terms_of_table(key: &str, table: &toml::Table) -> Result<Terms> {
    let mut t = Terms::NONE;
    for (name, v) in table {
        let at = format!("{key}.{name}");
        if name == GAIN {
            t.gain = three(&at, v, Bound::NonNeg)?;
        } else if let Some(i) = TERMS.iter().position(|n| n == name) {
            t.set_weights(i, three(&at, v, Bound::Any)?);
        } else {
            return Err(invalid(at, format!("unknown term; a condition's keys are {} and {GAIN}", TERMS.join(", "))));
        }
    }
    Ok(t)
}

/// Checks the own conditions' names and tables, and that every condition `run` names is a
/// preset or one of them.
pub fn validate(own: &OwnConditions, run: &[Condition]) -> Result<()> {
    let presets = || Condition::ALL.map(|c| c.name()).join(", ");
    for (name, table) in own {
        let key = format!("conditions.{name}");
        let c: Condition = name.parse().map_err(|why| invalid(key.clone(), why))?;
        if c.is_preset() {
            return Err(invalid(
                key,
                format!("`{name}` is a preset ({}); give your own condition another name", presets()),
            ));
        }
        terms_of_table(&key, table)?;
    }
    if let Some(c) = run.iter().find(|c| !c.is_preset() && !own.contains_key(c.name())) {
        return Err(invalid(
            "run.conditions".into(),
            format!("`{c}` is neither a preset ({}) nor defined in [conditions.{c}]", presets()),
        ));
    }
    Ok(())
}

/// The terms a world of condition `c` runs with, before `learning.distractor_gain`.
pub fn terms(own: &OwnConditions, c: Condition) -> Terms {
    match own.get(c.name()) {
        Some(table) if !c.is_preset() => {
            terms_of_table(&format!("conditions.{c}"), table).expect("the config's conditions were validated")
        }
        _ => Terms::preset(c.id()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        text.parse().unwrap()
    }

    fn err(text: &str, run: &[&str]) -> String {
        let own: OwnConditions = table(text).into_iter().map(|(k, v)| (k, v.as_table().unwrap().clone())).collect();
        let run: Vec<Condition> = run.iter().map(|n| Condition::named(n)).collect();
        validate(&own, &run).unwrap_err().to_string()
    }

    #[test]
    fn a_table_gives_scalar_and_per_sensor_weights_and_gains() {
        let t = terms_of_table("conditions.x", &table("unpredicted = [1, 1, 0]\nprogress = 0.5\ngain = [1, 2, 1]"))
            .unwrap();
        assert_eq!(t.unpredicted, [1.0, 1.0, 0.0]);
        assert_eq!(t.progress, [0.5; 3]);
        assert_eq!((t.on, t.error, t.novelty), ([0.0; 3], [0.0; 3], [0.0; 3]));
        assert_eq!(t.gain, [1.0, 2.0, 1.0]);
        assert_eq!(terms_of_table("c", &table("")).unwrap(), Terms::NONE);
    }

    #[test]
    fn bad_tables_are_refused_with_the_key_named() {
        let e = err("[mix]\nunpredict = 1", &[]);
        assert!(e.contains("conditions.mix.unpredict: unknown term") && e.contains("novelty and gain"), "{e}");
        let e = err("[intrinsic]\non = 1", &[]);
        assert!(e.contains("conditions.intrinsic: `intrinsic` is a preset"), "{e}");
        let e = err("[mix]\non = [1, 0]", &[]);
        assert!(e.contains("conditions.mix.on: a list gives the three sensors") && e.contains("got 2"), "{e}");
        let e = err("[mix]\non = nan", &[]);
        assert!(e.contains("conditions.mix.on") && e.contains("finite"), "{e}");
        let e = err("[mix]\ngain = -1", &[]);
        assert!(e.contains("conditions.mix.gain") && e.contains("negative"), "{e}");
        let e = err("[mix]\non = \"all\"", &[]);
        assert!(e.contains("conditions.mix.on: must be a number"), "{e}");
        let e = err("[mix]\non = 1", &["intrinsic", "mixed"]);
        assert!(e.contains("run.conditions: `mixed` is neither a preset"), "{e}");
    }

    #[test]
    fn presets_take_their_own_terms_whatever_the_table() {
        let own: OwnConditions = [("mix".to_string(), table("progress = 0.5"))].into();
        assert_eq!(terms(&own, Condition::Intrinsic), Terms::preset(crate::records::CONDITION_INTRINSIC));
        assert_eq!(terms(&own, Condition::named("mix")).progress, [0.5; 3]);
    }
}
