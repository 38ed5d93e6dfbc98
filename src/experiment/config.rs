//! Configs: the embedded `configs/paper.toml` is the default; a user file and `--set`
//! overrides are layered on it key by key (unknown keys and wrong types refused with the key
//! named), then deserialized and validated before any work starts.
//!
//! Over 450 lines with its unit tests of layering and refusals.

use crate::error::{out_of_range, ConfigError, Error, Result};
use crate::experiment::conditions::{self, OwnConditions};
use crate::model::geometry;
use crate::records::{AgentParams, Grids, LearningParams, Params, Terms, WorldParams, CONDITION_INTRINSIC};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The paper's experiment, embedded so `cumulearn train` needs no file.
pub const PAPER_TOML: &str = include_str!("../../configs/paper.toml");

/// The condition of a world: a record of its own (`records`), which the run directory's
/// formats read and write too.
pub use crate::records::Condition;

/// The protocol of a run (paper §3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Conditions to run; each gets `seeds` worlds.
    pub conditions: Vec<Condition>,
    /// Replications per condition.
    pub seeds: u32,
    /// Seeds are first_seed, first_seed + 1, ...
    pub first_seed: u32,
    /// Training trials per world.
    pub trials: u32,
    /// A test block after every this many training trials.
    pub test_every: u32,
    /// Test trials per block (learning off).
    pub test_trials: u32,
}

pub use crate::experiment::sweep::SweepConfig;

/// A whole config as the files and `--set` give it, layered and checked key by key; what a
/// run takes is it resolved for that run (`experiment::resolved::Resolved`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub run: RunConfig,
    pub grids: Grids,
    pub world: WorldParams,
    pub agent: AgentParams,
    pub learning: LearningParams,
    /// Own conditions, `[conditions.NAME]` (crate::experiment::conditions); none in the paper's.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub conditions: OwnConditions,
    #[serde(default, skip_serializing_if = "sweep_is_empty")]
    pub sweep: SweepConfig,
}

fn sweep_is_empty(s: &SweepConfig) -> bool {
    s.axes.is_empty()
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Sets `new` at `key` over the default tree `base`, refusing keys the default lacks and
/// values of another type (an integer is accepted where a number is expected).
fn merge_value(base: &mut toml::Value, key: &str, new: toml::Value, origin: &str) -> Result<()> {
    if key == "conditions" || key.starts_with("conditions.") {
        // Own conditions are free-form too: their names and terms are checked in `validate`.
        let mut cur = base;
        let parts: Vec<&str> = key.split('.').collect();
        for (i, part) in parts.iter().enumerate() {
            let table = cur.as_table_mut().ok_or_else(|| wrong_table(origin, &parts[..i].join(".")))?;
            if i + 1 == parts.len() {
                match (table.get_mut(*part), new) {
                    (Some(toml::Value::Table(old)), toml::Value::Table(t)) => old.extend(t),
                    (_, new) => {
                        table.insert(part.to_string(), new);
                    }
                }
                return Ok(());
            }
            cur = table.entry(part.to_string()).or_insert_with(|| toml::Value::Table(Default::default()));
        }
        return Ok(());
    }
    if key == "sweep" || key.starts_with("sweep.") {
        // Sweep axes are free-form: their keys are checked when the batch is built.
        let table = base.as_table_mut().expect("config root is a table");
        let sweep = table.entry("sweep").or_insert_with(|| toml::Value::Table(Default::default()));
        match key.strip_prefix("sweep.") {
            None => *sweep = new,
            Some(rest) => {
                let mut t = toml::Table::new();
                match rest.strip_prefix("halving.") {
                    // `sweep.halving.rungs=[]`: one field of the halving table.
                    Some(field) => {
                        let sweep = sweep.as_table_mut().ok_or_else(|| wrong_table(origin, "sweep"))?;
                        let halving = sweep.entry("halving").or_insert_with(|| toml::Value::Table(Default::default()));
                        t.insert(field.to_string(), new);
                        merge_tables(halving, toml::Value::Table(t), origin, "sweep.halving")?;
                    }
                    None => {
                        t.insert(rest.to_string(), new);
                        merge_tables(sweep, toml::Value::Table(t), origin, "sweep")?;
                    }
                }
            }
        }
        return Ok(());
    }
    let mut cur = base;
    for part in key.split('.') {
        cur = cur
            .as_table_mut()
            .and_then(|t| t.get_mut(part))
            .ok_or_else(|| ConfigError::UnknownKey { key: key.to_string(), origin: origin.to_string() })?;
    }
    let new = match (&*cur, new) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
        (toml::Value::Table(_), toml::Value::Table(t)) => {
            for (k, v) in t {
                merge_value(cur, &k, v, origin).map_err(|e| rekey(e, key))?;
            }
            return Ok(());
        }
        (old, new) if std::mem::discriminant(old) == std::mem::discriminant(&new) => new,
        (old, new) => {
            return Err(ConfigError::WrongType {
                key: key.to_string(),
                origin: origin.to_string(),
                expected: type_name(old).to_string(),
                got: format!("{} ({new})", type_name(&new)),
            }
            .into())
        }
    };
    *cur = new;
    Ok(())
}

fn merge_tables(base: &mut toml::Value, new: toml::Value, origin: &str, prefix: &str) -> Result<()> {
    if let (Some(b), toml::Value::Table(n)) = (base.as_table_mut(), new) {
        for (k, v) in n {
            b.insert(k, v);
        }
        Ok(())
    } else {
        Err(wrong_table(origin, prefix))
    }
}

fn wrong_table(origin: &str, prefix: &str) -> Error {
    ConfigError::WrongType {
        key: prefix.to_string(),
        origin: origin.to_string(),
        expected: "a table".into(),
        got: "something else".into(),
    }
    .into()
}

fn rekey(e: Error, prefix: &str) -> Error {
    match e {
        Error::Config(ConfigError::UnknownKey { key, origin }) => {
            ConfigError::UnknownKey { key: format!("{prefix}.{key}"), origin }.into()
        }
        Error::Config(ConfigError::WrongType { key, origin, expected, got }) => {
            ConfigError::WrongType { key: format!("{prefix}.{key}"), origin, expected, got }.into()
        }
        e => e,
    }
}

/// Parses one `--set KEY=VALUE`; a VALUE that is not TOML is taken as a string.
pub fn parse_override(arg: &str) -> Result<(String, toml::Value)> {
    let (k, v) = arg.split_once('=').ok_or_else(|| ConfigError::BadOverride { arg: arg.to_string() })?;
    let k = k.trim();
    if k.is_empty() {
        return Err(ConfigError::BadOverride { arg: arg.to_string() }.into());
    }
    let value = toml::from_str::<toml::Table>(&format!("v = {}", v.trim()))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(v.trim().to_string()));
    Ok((k.to_string(), value))
}

fn parse_toml(text: &str, origin: &str) -> Result<toml::Value> {
    text.parse::<toml::Table>()
        .map(toml::Value::Table)
        .map_err(|e| ConfigError::Parse { origin: origin.to_string(), message: e.to_string() }.into())
}

impl Config {
    /// The embedded paper config.
    pub fn paper() -> Config {
        Config::load(None, &[]).expect("the embedded configs/paper.toml is valid")
    }

    /// Embedded defaults, then the file (if any), then the overrides; validated.
    pub fn load(file: Option<&Path>, overrides: &[String]) -> Result<Config> {
        let text = match file {
            Some(path) => Some((
                std::fs::read_to_string(path).map_err(|source| Error::Read { path: path.to_path_buf(), source })?,
                path.display().to_string(),
            )),
            None => None,
        };
        let sets = overrides.iter().map(|a| parse_override(a)).collect::<Result<Vec<_>>>()?;
        Config::layered(text.as_ref().map(|(t, o)| (t.as_str(), o.as_str())), &sets)
    }

    /// `file`: (TOML text, where it came from).
    /// The config a run directory holds in its config.toml, `None` where it has none (a
    /// merged run).
    pub fn of_run(run: &crate::run_dir::RunDir) -> Result<Option<Config>> {
        match run.config_text()? {
            Some((text, path)) => Config::layered(Some((&text, &path.display().to_string())), &[]).map(Some),
            None => Ok(None),
        }
    }

    pub fn layered(file: Option<(&str, &str)>, sets: &[(String, toml::Value)]) -> Result<Config> {
        let mut tree = parse_toml(PAPER_TOML, "configs/paper.toml")?;
        if let Some((text, origin)) = file {
            if let toml::Value::Table(t) = parse_toml(text, origin)? {
                for (k, v) in t {
                    merge_value(&mut tree, &k, v, origin)?;
                }
            }
        }
        for (k, v) in sets {
            merge_value(&mut tree, k, v.clone(), "--set")?;
        }
        if let Some(toml::Value::Table(axes)) = tree.get("sweep").and_then(|s| s.get("axes")) {
            // A distribution is a table too (`{ uniform = [1.0, 5.0] }`): only other tables are dotted names.
            let dist =
                |t: &toml::Table| t.keys().all(|k| crate::experiment::sweep::DISTRIBUTIONS.contains(&k.as_str()));
            if let Some((k, toml::Value::Table(inner))) =
                axes.iter().find(|(_, v)| v.as_table().is_some_and(|t| !dist(t)))
            {
                let sub = inner.keys().next().map_or("KEY", |s| s.as_str());
                return Err(ConfigError::Invalid { message: format!("sweep.axes: a dotted axis name must be quoted, `\"{k}.{sub}\" = [...]`; unquoted, TOML reads `{k}.{sub}` as a table `{k}`") }.into());
            }
        }
        let config: Config = tree.try_into().map_err(|e: toml::de::Error| {
            let text = e.to_string();
            let message = match text.lines().find_map(|l| l.strip_prefix("in ")) {
                Some(key) => format!("{key}: {}", e.message()),
                None => e.message().to_string(),
            };
            ConfigError::Invalid { message }
        })?;
        config.validate()?;
        Ok(config)
    }

    /// The config with a sampled sweep's points written out (`method = "list"`,
    /// crate::experiment::sweep): what a run records, so `--config` on its config.toml reruns them exactly.
    pub fn resolved(&self) -> Result<Config> {
        let sweep = self.sweep.resolved(&self.params(0, 0))?;
        Ok(Config { sweep, ..self.clone() })
    }

    /// The config as TOML, to store beside a run's results.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("config serializes")
    }

    /// The per-world record for a preset condition (`CONDITION_*`) and seed.
    pub fn params(&self, condition: u32, seed: u32) -> Params {
        let terms = Terms::preset(condition).with_distractor_gain(self.learning.distractor_gain);
        Params { condition, seed, world: self.world, agent: self.agent, learning: self.learning, terms }
    }

    /// The terms a world of condition `c` runs with, before `learning.distractor_gain`.
    pub fn terms(&self, c: Condition) -> Terms {
        conditions::terms(&self.conditions, c)
    }

    /// Checks the protocol, the grids and the defaults' per-world parameters.
    pub fn validate(&self) -> Result<()> {
        let r = &self.run;
        let positive = |key: &str, v: u32| -> Result<()> {
            if v == 0 {
                Err(ConfigError::OutOfRange { key: key.into(), value: v.to_string(), why: "must be at least 1".into() }
                    .into())
            } else {
                Ok(())
            }
        };
        positive("run.trials", r.trials)?;
        positive("run.test_every", r.test_every)?;
        positive("run.seeds", r.seeds)?;
        if r.conditions.is_empty() {
            return Err(ConfigError::OutOfRange {
                key: "run.conditions".into(),
                value: "[]".into(),
                why: "name at least one condition".into(),
            }
            .into());
        }
        if let Some(c) = r.conditions.iter().enumerate().find_map(|(i, c)| r.conditions[..i].contains(c).then_some(c)) {
            return Err(ConfigError::OutOfRange {
                key: "run.conditions".into(),
                value: format!("{:?}", r.conditions.iter().map(|c| c.name()).collect::<Vec<_>>()),
                why: format!(
                    "`{c}` is named twice; its copies would be identical worlds, not more seeds (use run.seeds)"
                ),
            }
            .into());
        }
        conditions::validate(&self.conditions, &r.conditions)?;
        conditions::validate_axes(&self.conditions, &r.conditions, self.sweep.axes.keys())?;
        if let Some(h) = self.sweep.halving() {
            if self.sweep.axes.is_empty() {
                return Err(ConfigError::Sweep("halving ranks sweep points: give [sweep.axes] too".into()).into());
            }
            h.check(r.trials, r.test_every)?;
        }
        if let Some((field, v, why)) = self.grids.check() {
            return Err(out_of_range(&format!("grids.{field}"), v, &why));
        }
        let p = self.params(CONDITION_INTRINSIC, 0);
        validate_params(&p)?;
        check_onsets(&p, r.trials)
    }
}

/// The causal tests' keys (docs/model.md): a pretraining length where a pretrained predictor
/// reads it, and none where nothing does.
fn check_causal(l: &LearningParams) -> Result<()> {
    let (predictor, trials) = (l.distractor_predictor, l.distractor_pretrain_trials);
    let key = "learning.distractor_pretrain_trials";
    if predictor.is_learned() && trials != 0 {
        let why = "only a pretrained or frozen distractor predictor (learning.distractor_predictor) is pretrained: set it to 0, or name one";
        return Err(out_of_range(key, trials as f64, why));
    }
    if !predictor.is_learned() && !(PRETRAIN_TRIALS.0..=PRETRAIN_TRIALS.1).contains(&trials) {
        let why = format!(
            "learning.distractor_predictor = \"{}\" needs a pretraining run of {} to {} training trials",
            predictor.name(),
            PRETRAIN_TRIALS.0,
            PRETRAIN_TRIALS.1
        );
        return Err(out_of_range(key, trials as f64, &why));
    }
    Ok(())
}

/// The bound of `learning.distractor_pretrain_trials` where it is read.
pub const PRETRAIN_TRIALS: (u32, u32) = (1_000, 200_000);

/// The keys whose bound is the run's length: `learning.arrival_pay_from` and
/// `learning.held_pay_from` (0, off, or 1 to `run.trials`).
pub fn check_onsets(p: &Params, trials: u32) -> Result<()> {
    for (key, v) in [
        ("learning.arrival_pay_from", p.learning.arrival_pay_from),
        ("learning.held_pay_from", p.learning.held_pay_from),
    ] {
        if v > trials {
            let why =
                format!("an onset in training trials lies within the run (at most run.trials, {trials}; 0 is off)");
            return Err(out_of_range(key, v as f64, &why));
        }
    }
    Ok(())
}

/// Range checks of one world's parameters; a sweep runs them on every point.
pub fn validate_params(p: &Params) -> Result<()> {
    // Every field's own bound, declared with it in `records`; finiteness first.
    let checks = [("world", p.world.check()), ("agent", p.agent.check()), ("learning", p.learning.check())];
    if let Some(k) = Params::keys().find(|k| !p.get(k).expect("known key").is_finite()) {
        return Err(out_of_range(&k, p.get(&k).expect("known key"), "must be a finite number"));
    }
    if let Some((section, (field, v, why))) = checks.into_iter().find_map(|(s, c)| Some((s, c?))) {
        return Err(out_of_range(&format!("{section}.{field}"), v, &why));
    }
    // Bounds that relate fields to each other.
    let w = &p.world;
    if w.table_x_min >= w.table_x_max {
        return Err(out_of_range("world.table_x_max", w.table_x_max as f64, "must exceed world.table_x_min"));
    }
    if w.table_y_min >= w.table_y_max {
        return Err(out_of_range("world.table_y_max", w.table_y_max as f64, "must exceed world.table_y_min"));
    }
    if w.joint_min >= w.joint_max {
        return Err(out_of_range("world.joint_max", w.joint_max as f64, "must exceed world.joint_min"));
    }
    let l = &p.learning;
    if l.progress_slow <= l.progress_fast {
        return Err(out_of_range(
            "learning.progress_slow",
            l.progress_slow as f64,
            &format!("must exceed learning.progress_fast ({})", l.progress_fast),
        ));
    }
    check_causal(l)?;
    if w.fovea > w.retina {
        return Err(out_of_range(
            "world.fovea",
            w.fovea as f64,
            &format!("the fovea cannot be larger than the retina ({})", w.retina),
        ));
    }
    if !geometry::on_table(w, [w.distractor_x, w.distractor_y]) {
        return Err(out_of_range("world.distractor_x", w.distractor_x as f64, "the distractor must lie on the table"));
    }
    let reach = geometry::reachable_fraction(w);
    if reach < 0.5 {
        return Err(out_of_range(
            "world.table_y_min",
            w.table_y_min as f64,
            &format!(
                "only {:.0}% of the table is within the arm's reach from the shoulder ({}, {}); at least 50% must be",
                100.0 * reach,
                w.shoulder_x,
                w.shoulder_y
            ),
        ));
    }
    let mouth_reachable = (0..16).any(|i| {
        let a = i as f32 * std::f32::consts::TAU / 16.0;
        let r = if i == 0 { 0.0 } else { 0.9 * w.eat_radius };
        geometry::inverse_kinematics(w, [w.mouth_x + r * a.cos(), w.mouth_y + r * a.sin()]).is_some()
    });
    if !mouth_reachable {
        return Err(out_of_range(
            "world.mouth_x",
            w.mouth_x as f64,
            "the hand cannot bring food within world.eat_radius of the mouth",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(args: &[&str]) -> Result<Config> {
        Config::load(None, &args.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    #[test]
    fn paper_defaults() {
        let c = Config::paper();
        assert_eq!(c.run.trials, 500_000);
        assert_eq!(c.learning.Re, 15.0);
        assert_eq!(c.learning.eta_p, 0.00008);
        assert_eq!(c.run.conditions, Condition::PAPER.to_vec());
        assert_eq!(c.world.distractor_flicker, 0.0, "the paper's distractor never flickers");
    }

    #[test]
    fn overrides_apply_and_integers_widen() {
        let c = set(&["learning.Re=10", "run.trials=1000", "run.conditions=[\"intrinsic\"]"]).unwrap();
        assert_eq!(c.learning.Re, 10.0);
        assert_eq!(c.run.trials, 1000);
        assert_eq!(c.run.conditions, vec![Condition::Intrinsic]);
    }

    #[test]
    fn bad_input_names_the_key() {
        let msg = |r: Result<Config>| r.unwrap_err().to_string();
        assert!(msg(set(&["learning.Rx=1"])).contains("learning.Rx"));
        assert!(msg(set(&["world.eat_radius=\"far\""])).contains("world.eat_radius"));
        assert!(msg(set(&["learning.eta_p=-0.1"])).contains("learning.eta_p"));
        assert!(msg(set(&["run.trials=0"])).contains("run.trials"));
        assert!(msg(set(&["world.fovea=20"])).contains("world.fovea"));
        assert!(msg(set(&["world.table_y_min=12", "world.table_y_max=14", "world.distractor_y=13"])).contains("reach"));
        assert!(msg(set(&["run.trials=-5"])).contains("run.trials"));
        assert!(msg(set(&["nonsense"])).contains("KEY=VALUE"));
        let e = Config::layered(Some(("[world]\nfood_diameter = 0.3\nbogus = 1\n", "my.toml")), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("world.bogus") && e.contains("my.toml"), "{e}");
        let e = Config::layered(Some(("[world\n", "broken.toml")), &[]).unwrap_err().to_string();
        assert!(e.contains("broken.toml"), "{e}");
        let e = Config::load(Some(Path::new("/no/such/file.toml")), &[]).unwrap_err().to_string();
        assert!(e.contains("/no/such/file.toml"), "{e}");
    }

    #[test]
    fn every_declared_bound_is_enforced_under_its_key() {
        // Known answers of the declared bounds, through the whole config path (--set).
        let msg = |a: &str| set(&[a]).err().map(|e| e.to_string());
        for (arg, why) in [
            ("learning.eta_a_arm=-0.01", "must not be negative"),
            ("agent.test_noise=-1", "must not be negative"),
            ("world.eat_radius=0", "must be positive"),
            ("world.max_steps=0", "must be positive"),
            ("learning.gamma_p=1.5", "a discount factor lies in [0, 1]"),
            ("grids.arm_grid=4", "a grid needs 5 to 1024 preferred values per dimension"),
            ("grids.predictor_grid=2000", "a grid needs 5 to 1024"),
            ("world.distractor_flicker=1.5", "a probability lies in [0, 1]"),
            ("world.distractor_flicker=-0.1", "a probability lies in [0, 1]"),
            ("learning.progress_fast=0.5", "a time constant in events is at least 1"),
            ("learning.progress_slow=10", "must exceed learning.progress_fast"),
            ("learning.progress_rising=1.5", "a probability lies in [0, 1]"),
        ] {
            let key = arg.split('=').next().unwrap();
            let e = msg(arg).unwrap_or_else(|| panic!("{arg} was accepted"));
            assert!(e.contains(&format!("`{key}`")) && e.contains(why), "{arg}: {e}");
        }
        // In range, or unbounded: accepted.
        for arg in [
            "learning.Re=-3",
            "learning.gamma_p=1",
            "agent.grasp_threshold=-2",
            "grids.arm_grid=5",
            "world.distractor_flicker=1",
            "run.conditions=[\"progress\"]",
        ] {
            assert_eq!(msg(arg), None, "{arg}");
        }
    }

    #[test]
    fn the_causal_keys_are_refused_out_of_their_bounds_and_left_out_of_config_toml_when_off() {
        let e = |args: &[&str]| set(args).err().map(|e| e.to_string()).unwrap_or_default();
        let pre = "learning.distractor_predictor=\"pretrained\"";
        let refused = [
            (vec![pre], "learning.distractor_pretrain_trials", "1000 to 200000"),
            (vec![pre, "learning.distractor_pretrain_trials=999"], "learning.distractor_pretrain_trials", "needs"),
            (vec!["learning.distractor_pretrain_trials=5000"], "learning.distractor_pretrain_trials", "set it to 0"),
            (vec!["learning.distractor_predictor=\"thawed\""], "learning.distractor_predictor", "\"frozen\""),
            (
                vec!["run.trials=1000", "learning.arrival_pay_from=1001"],
                "learning.arrival_pay_from",
                "at most run.trials, 1000",
            ),
            (vec!["run.trials=1000", "learning.held_pay_from=2000"], "learning.held_pay_from", "0 is off"),
        ];
        for (args, key, why) in refused {
            let m = e(&args);
            assert!(m.contains(key) && m.contains(why), "{args:?}: {m}");
        }
        // A sweep's value is checked against the run's length too (`batch::tests`).
        let c = set(&[
            pre,
            "learning.distractor_pretrain_trials=50000",
            "learning.arrival_pay_from=20000",
            "run.trials=200000",
        ])
        .unwrap();
        assert_eq!(c.learning.distractor_predictor, crate::records::DistractorPredictor::PRETRAINED);
        let text = c.to_toml();
        for line in
            ["distractor_predictor = \"pretrained\"", "distractor_pretrain_trials = 50000", "arrival_pay_from = 20000"]
        {
            assert!(text.contains(line), "{text}");
        }
        assert!(!text.contains("held_pay_from"), "{text}");
        // Off, config.toml is as before the keys existed.
        let paper = Config::paper().to_toml();
        assert!(!paper.contains("distractor_predictor") && !paper.contains("pay_from") && !paper.contains("pretrain"));
    }

    #[test]
    fn resolved_config_round_trips() {
        let c = set(&["learning.Re=7.5"]).unwrap();
        let again = Config::layered(Some((&c.to_toml(), "resolved")), &[]).unwrap();
        assert_eq!(c, again);
        // f32 values are written as they read, not widened.
        let text = c.to_toml();
        assert!(
            text.contains("gamma_eye = 0.9\n")
                && text.contains("eta_p = 0.00008\n")
                && text.contains("max_steps = 40\n"),
            "{text}"
        );
    }
}
