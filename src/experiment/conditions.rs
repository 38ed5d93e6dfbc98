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

/// The sensors by the names a per-sensor sweep key gives them (`conditions.NAME.TERM.SENSOR`),
/// in the order `Terms` holds them and a list weight gives them.
pub const SENSORS: [&str; 3] = ["food", "distractor", "touch"];

/// A sweep axis over one own condition's weight or gain (docs/commands.md, "Sweeping a
/// condition's weights"): `conditions.NAME.TERM` or `conditions.NAME.gain` for all three
/// sensors, `conditions.NAME.TERM.SENSOR` or `conditions.NAME.gain.SENSOR` for one. At each
/// point its value replaces what the condition's table gives there, in the worlds of that
/// condition only.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WeightAxis {
    /// The condition's name.
    pub condition: String,
    /// The term (an index into `TERMS`); `None`: the gain.
    pub term: Option<usize>,
    /// The sensor (an index into `SENSORS`); `None`: all three.
    pub sensor: Option<usize>,
}

impl WeightAxis {
    /// The axis a sweep key names: `None` for a key outside `conditions.`, else the axis or
    /// why the key names none (an unknown term or sensor, a missing or extra part).
    pub fn parse(key: &str) -> Option<Result<WeightAxis>> {
        let rest = key.strip_prefix("conditions.")?;
        let parts: Vec<&str> = rest.split('.').collect();
        let bad = |why: String| Some(Err(ConfigError::Sweep(format!("axis `{key}`: {why}")).into()));
        let form = "a condition's sweep key is conditions.NAME.TERM or conditions.NAME.TERM.SENSOR";
        if parts.len() < 2 || parts.len() > 3 || parts.iter().any(|p| p.is_empty()) {
            return bad(format!("{form}, with TERM one of {} or {GAIN}", TERMS.join(", ")));
        }
        let term = match TERMS.iter().position(|t| *t == parts[1]) {
            Some(i) => Some(i),
            None if parts[1] == GAIN => None,
            None => {
                return bad(format!(
                    "unknown term `{}`; a condition's keys are {} and {GAIN}",
                    parts[1],
                    TERMS.join(", ")
                ))
            }
        };
        let sensor = match parts.get(2) {
            None => None,
            Some(s) => match SENSORS.iter().position(|n| n == s) {
                Some(i) => Some(i),
                None => {
                    return bad(format!(
                        "unknown sensor `{s}`; the sensors are {} (leave it out for all three)",
                        SENSORS.join(", ")
                    ))
                }
            },
        };
        Some(Ok(WeightAxis { condition: parts[0].to_string(), term, sensor }))
    }

    /// The declared bound of the axis's values, as the config's tables bound them: a weight
    /// any finite number (a negative one makes its term a cost), a gain not negative (it
    /// scales the sensor's whole pay, as `learning.distractor_gain` does).
    pub fn bound(&self) -> Bound {
        if self.term.is_some() {
            Bound::Any
        } else {
            Bound::NonNeg
        }
    }

    /// `terms` with the axis's weight or gain set to `v` on its sensors.
    pub fn apply(&self, terms: &mut Terms, v: f32) {
        let mut w = match self.term {
            Some(t) => terms.weights()[t],
            None => terms.gain,
        };
        match self.sensor {
            Some(s) => w[s] = v,
            None => w = [v; 3],
        }
        match self.term {
            Some(t) => terms.set_weights(t, w),
            None => terms.gain = w,
        }
    }
}

/// Checks that each sweep axis over a condition names one the run trains and may vary: an own
/// condition in `run.conditions` (a preset's weights are fixed).
pub fn validate_axes<'a>(
    own: &OwnConditions,
    run: &[Condition],
    keys: impl IntoIterator<Item = &'a String>,
) -> Result<()> {
    for key in keys {
        let Some(axis) = WeightAxis::parse(key) else { continue };
        let axis = axis?;
        let name = &axis.condition;
        let bad = |why: String| Err(ConfigError::Sweep(format!("axis `{key}`: {why}")).into());
        let c: Condition = name.parse().map_err(|why| ConfigError::Sweep(format!("axis `{key}`: {why}")))?;
        if c.is_preset() {
            let term = preset_weights(c);
            return bad(format!(
                "`{name}` is a preset, whose weights are fixed ({term}); to vary them, define your own condition with the same weights (`[conditions.my-{name}]`), run it in run.conditions and sweep conditions.my-{name}.TERM"
            ));
        }
        if !run.contains(&c) {
            let what = if own.contains_key(name) { "is defined but not run" } else { "is not defined" };
            return bad(format!("condition `{name}` {what}: the axis varies the worlds of a condition in run.conditions, as [conditions.{name}] defines it"));
        }
    }
    Ok(())
}

/// A preset's weights in words, for the refusal of a preset's axis.
fn preset_weights(c: Condition) -> String {
    let t = Terms::preset(c.id());
    let named: Vec<String> = TERMS
        .iter()
        .zip(t.weights())
        .filter(|(_, w)| w.iter().any(|&x| x != 0.0))
        .map(|(n, _)| format!("{n} = 1"))
        .collect();
    if named.is_empty() {
        "no term, only the task's reward".into()
    } else {
        named.join(", ") + " on every sensor"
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

    #[test]
    fn sweep_keys_name_a_term_or_the_gain_and_maybe_one_sensor() {
        let axis = |k: &str| WeightAxis::parse(k).expect("a condition key").unwrap();
        assert_eq!(
            axis("conditions.mix.progress"),
            WeightAxis { condition: "mix".into(), term: Some(3), sensor: None }
        );
        assert_eq!(
            axis("conditions.a-b.on.touch"),
            WeightAxis { condition: "a-b".into(), term: Some(0), sensor: Some(2) }
        );
        let gain = axis("conditions.mix.gain.distractor");
        assert_eq!((gain.term, gain.sensor, gain.bound()), (None, Some(1), Bound::NonNeg));
        assert_eq!(axis("conditions.mix.error").bound(), Bound::Any);
        assert!(WeightAxis::parse("learning.Re").is_none());
        let err = |k: &str| WeightAxis::parse(k).unwrap().unwrap_err().to_string();
        assert!(err("conditions.mix.progres").contains("axis `conditions.mix.progres`: unknown term `progres`"));
        let e = err("conditions.mix.on.hand");
        assert!(e.contains("unknown sensor `hand`; the sensors are food, distractor, touch"), "{e}");
        for k in ["conditions.mix", "conditions.mix.on.touch.x", "conditions..on"] {
            assert!(err(k).contains("conditions.NAME.TERM or conditions.NAME.TERM.SENSOR"), "{k}");
        }
    }

    #[test]
    fn an_axis_replaces_the_tables_value_on_its_sensors_only() {
        let mut t =
            terms_of_table("c", &table("unpredicted = [1, 0.5, 0]\nprogress = 0.25\ngain = [1, 2, 1]")).unwrap();
        let axis = |k: &str| WeightAxis::parse(k).unwrap().unwrap();
        axis("conditions.c.unpredicted.touch").apply(&mut t, 0.75);
        axis("conditions.c.progress").apply(&mut t, 0.5);
        axis("conditions.c.gain.food").apply(&mut t, 3.0);
        assert_eq!((t.unpredicted, t.progress, t.gain), ([1.0, 0.5, 0.75], [0.5; 3], [3.0, 2.0, 1.0]));
        assert_eq!((t.on, t.error, t.novelty), ([0.0; 3], [0.0; 3], [0.0; 3]));
    }

    #[test]
    fn an_axis_over_a_preset_or_a_condition_not_run_is_refused() {
        let own: OwnConditions = [("mix".to_string(), table("progress = 0.5")), ("idle".to_string(), table(""))].into();
        let run = [Condition::Intrinsic, Condition::named("mix")];
        let err = |k: &str| validate_axes(&own, &run, [&k.to_string()]).unwrap_err().to_string();
        let e = err("conditions.intrinsic.progress");
        assert!(
            e.contains("axis `conditions.intrinsic.progress`: `intrinsic` is a preset, whose weights are fixed (unpredicted = 1 on every sensor)")
                && e.contains("[conditions.my-intrinsic]"),
            "{e}"
        );
        assert!(err("conditions.extrinsic.gain").contains("(no term, only the task's reward)"));
        assert!(err("conditions.idle.on").contains("condition `idle` is defined but not run"));
        assert!(err("conditions.other.on").contains("condition `other` is not defined"));
        assert!(err("conditions.mix.gain.hand").contains("unknown sensor `hand`"));
        let keys = ["conditions.mix.progress", "conditions.mix.gain.touch", "learning.Re"].map(String::from);
        assert!(validate_axes(&own, &run, &keys).is_ok());
    }
}
