//! A sweep's search space and its points: the `[sweep]` section of a config (`method`,
//! `points`, `seed`, `axes`) resolved into the list of parameter points a batch runs.
//!
//! `grid` crosses value lists (the first axis, in key order, outermost). `random` and `sobol`
//! draw `points` points from distributions (uniform, log-uniform, integer, choice; a plain
//! value list is a choice). `list` takes point i from the i-th value of every axis: it is what
//! a sampled sweep is resolved into, so a run's config.toml names its points exactly.
//!
//! Sobol rather than a Latin hypercube: a Sobol sequence is low-discrepancy in every
//! projection, not only each axis alone, and it is extensible: the first N points of a
//! 2N-point sweep with the same seed are the N-point sweep, so a search can be widened and
//! merged with what already ran. The seed is a digital shift (an XOR of each coordinate with
//! seed-derived bits), which keeps those properties.
//!
//! The unit coordinates the sampled methods draw come from `sequence` (Sobol points and
//! counter-based random bits); this file turns them into values within each key's bound,
//! which `axis_key` declares.
//!
//! Over 450 lines with its unit tests of every method's points and refusals; the code before
//! them is under.

use super::axis_key::{axis_bound, held};
use super::sequence::{mix, sobol, SOBOL_DIMS};
use crate::error::{ConfigError, Result};
use crate::records::{Bound, Params};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How a sweep's points are chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Every combination of the axes' value lists.
    #[default]
    Grid,
    /// Independent uniform draws (counter-based: point i does not depend on `points`).
    Random,
    /// The Sobol sequence (Joe–Kuo direction numbers), digitally shifted by the seed.
    Sobol,
    /// Point i is the i-th value of every axis (equal-length lists).
    List,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Grid => "grid",
            Method::Random => "random",
            Method::Sobol => "sobol",
            Method::List => "list",
        }
    }

    pub fn samples(self) -> bool {
        matches!(self, Method::Random | Method::Sobol)
    }
}

/// A distribution an axis is sampled from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Distribution {
    /// Uniform in [lo, hi).
    Uniform([f64; 2]),
    /// Uniform in log between lo > 0 and hi.
    LogUniform([f64; 2]),
    /// An integer in lo..=hi, each equally likely.
    Int([i64; 2]),
    /// One of the values, each equally likely.
    Choice(Vec<f64>),
}

/// The names a distribution is written with, `"learning.Re" = { log_uniform = [1.0, 50.0] }`.
pub const DISTRIBUTIONS: [&str; 4] = ["uniform", "log_uniform", "int", "choice"];

/// One sweep axis as written: a value list or (for `random`, `sobol`) a distribution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Axis {
    Values(Vec<f64>),
    Dist(Distribution),
}

impl From<Vec<f64>> for Axis {
    fn from(v: Vec<f64>) -> Axis {
        Axis::Values(v)
    }
}

/// A sweep: its points are worlds of one batch. `run.conditions` and `run.seeds` stay axes
/// of their own: every point runs each condition with every seed.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    #[serde(default, skip_serializing_if = "is_grid")]
    pub method: Method,
    /// How many points `random` and `sobol` draw.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<u32>,
    /// The sampler's seed (for `random` and `sobol`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Where a `list` sweep's points came from, for people (`sobol, 64 points, seed 1`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampled: Option<String>,
    #[serde(default)]
    pub axes: BTreeMap<String, Axis>,
    /// Successive halving inside the batch (`[sweep.halving]`); `None`: every point runs to
    /// the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub halving: Option<Halving>,
}

/// Successive halving (`[sweep.halving]`, `crate::experiment::halving`): at each rung the groups
/// (condition x point) still training are ranked by `metric` over their seeds' curves so far,
/// and only the best `keep` of them (at least one) train on; the others' worlds stop there,
/// their curves ending at the rung.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Halving {
    /// Training trials at which the groups are ranked: increasing, each a multiple of
    /// `run.test_every` and below `run.trials`. None (`rungs = []`, e.g. `--set
    /// sweep.halving.rungs=[]`) turns halving off: the full sweep, for comparison.
    pub rungs: Vec<u32>,
    /// The fraction of the groups still training that go on at each rung, in (0, 1);
    /// 0.5 when left out.
    #[serde(default = "half")]
    pub keep: f64,
    /// What the groups are ranked by: `final` (mean over seeds of the last 10 blocks' mean
    /// performance at the rung), `auc` (of the mean performance over all blocks so far) or
    /// `t50` (the median trials to 50%, fewer first).
    #[serde(default = "final_metric")]
    pub metric: crate::run_dir::metrics::Metric,
}

fn half() -> f64 {
    0.5
}

fn final_metric() -> crate::run_dir::metrics::Metric {
    crate::run_dir::metrics::Metric::Final
}

impl Halving {
    /// Checks the rungs against the protocol (`run.trials`, `run.test_every`) and the
    /// fraction, naming the key.
    pub fn check(&self, trials: u32, test_every: u32) -> Result<()> {
        let bad = |m: String| Err(sweep_error(format!("halving: {m}")));
        if !(self.keep > 0.0 && self.keep < 1.0) {
            return bad(format!(
                "keep = {} must lie strictly between 0 and 1 (the fraction of points kept at each rung)",
                self.keep
            ));
        }
        for (i, &r) in self.rungs.iter().enumerate() {
            if r == 0 || r % test_every != 0 {
                return bad(format!(
                    "rung {r} is not a positive multiple of run.test_every = {test_every}: points are ranked at test blocks"
                ));
            }
            if r >= trials {
                return bad(format!("rung {r} is not below run.trials = {trials}"));
            }
            if i > 0 && r <= self.rungs[i - 1] {
                return bad(format!("rungs must increase: {} then {r}", self.rungs[i - 1]));
            }
        }
        Ok(())
    }

    /// How many of `running` groups go on after a rung: `keep` of them, rounded up, at least 1.
    pub fn kept(&self, running: usize) -> usize {
        ((self.keep * running as f64).ceil() as usize).clamp(1, running.max(1))
    }
}

fn is_grid(m: &Method) -> bool {
    *m == Method::Grid
}

fn sweep_error(message: String) -> crate::Error {
    ConfigError::Sweep(message).into()
}

impl SweepConfig {
    pub fn is_empty(&self) -> bool {
        self.axes.is_empty()
    }

    /// The successive halving the sweep runs: its `[sweep.halving]`, unless that has no rungs
    /// (`rungs = []` runs the sweep in full).
    pub fn halving(&self) -> Option<&Halving> {
        self.halving.as_ref().filter(|h| !h.rungs.is_empty())
    }

    /// The axis keys, in column order.
    pub fn keys(&self) -> Vec<String> {
        self.axes.keys().cloned().collect()
    }

    /// How many points the sweep has (1 without axes), counted without drawing them.
    pub fn count(&self) -> u64 {
        match self.method {
            Method::Grid => {
                self.axes.values().map(|a| if let Axis::Values(v) = a { v.len() as u64 } else { 1 }).product()
            }
            Method::List => {
                self.axes.values().next().map_or(1, |a| if let Axis::Values(v) = a { v.len() as u64 } else { 1 })
            }
            Method::Random | Method::Sobol => self.points.unwrap_or(1) as u64,
        }
    }

    /// The same sweep with its points written out (`list`); a grid, or no sweep, as it is.
    pub fn resolved(&self, base: &Params) -> Result<SweepConfig> {
        if !self.method.samples() {
            return Ok(self.clone());
        }
        let keys = self.keys();
        let points = self.points(base)?;
        let mut axes = BTreeMap::new();
        for (j, k) in keys.iter().enumerate() {
            axes.insert(k.clone(), Axis::Values(points.iter().map(|p| p[j]).collect()));
        }
        let seed = self.seed.unwrap_or(0);
        Ok(SweepConfig {
            method: Method::List,
            points: None,
            seed: None,
            sampled: Some(format!("{}, {} points, seed {seed}", self.method.name(), points.len())),
            axes,
            halving: self.halving.clone(),
        })
    }

    /// The sweep's points: per point, one value per axis in key order, each the value the
    /// world holds (an f32 parameter's shortest decimal). Checks the spec and, before any
    /// point is drawn, each axis's range against its key's declared bound.
    pub fn points(&self, base: &Params) -> Result<Vec<Vec<f64>>> {
        let m = self.method.name();
        for (key, axis) in &self.axes {
            let bound = axis_bound(key)?;
            match (self.method, axis) {
                (Method::Grid | Method::List, Axis::Dist(_)) => {
                    return Err(sweep_error(format!("axis `{key}` is a distribution, which method = \"{m}\" cannot take: set method = \"random\" or \"sobol\" and points, or list the values")));
                }
                (_, Axis::Values(v)) if v.is_empty() => return Err(sweep_error(format!("axis `{key}` has no values"))),
                (_, Axis::Dist(Distribution::Choice(v))) if v.is_empty() => {
                    return Err(sweep_error(format!("axis `{key}`: choice has no values")))
                }
                _ => {}
            }
            check_range(key, axis, bound, base)?;
            if let (Method::Grid, Axis::Values(values)) = (self.method, axis) {
                let f32s: Vec<f32> = values.iter().map(|&v| v as f32).collect();
                if let Some(v) = f32s.iter().enumerate().find_map(|(i, v)| f32s[..i].contains(v).then_some(v)) {
                    return Err(sweep_error(format!("axis `{key}` lists {v} twice; its points would be identical worlds, not more seeds (use run.seeds)")));
                }
            }
        }
        match (self.method, self.points) {
            (Method::Grid | Method::List, Some(_)) => {
                return Err(sweep_error(format!(
                    "points is for method = \"random\" or \"sobol\"; a {m} sweep's points are its axes' values"
                )))
            }
            (Method::Random | Method::Sobol, None) => {
                return Err(sweep_error(format!("method = \"{m}\" needs points = N, how many points to draw")))
            }
            (Method::Random | Method::Sobol, Some(0)) => return Err(sweep_error("points must be at least 1".into())),
            _ => {}
        }
        if self.seed.is_some() && !self.method.samples() {
            return Err(sweep_error(format!(
                "seed is the sampler's, for method = \"random\" or \"sobol\", not \"{m}\""
            )));
        }
        if self.method == Method::Sobol && self.axes.len() > SOBOL_DIMS {
            return Err(sweep_error(format!(
                "method = \"sobol\" takes at most {SOBOL_DIMS} axes, this sweep has {}; use method = \"random\"",
                self.axes.len()
            )));
        }
        let keys = self.keys();
        let raw: Vec<Vec<f64>> = match self.method {
            Method::Grid => {
                let mut points = vec![Vec::new()];
                for axis in self.axes.values() {
                    let Axis::Values(values) = axis else { unreachable!("checked above") };
                    points = points
                        .iter()
                        .flat_map(|p: &Vec<f64>| {
                            values.iter().map(move |&v| p.iter().copied().chain([v]).collect::<Vec<f64>>())
                        })
                        .collect();
                }
                points
            }
            Method::List => {
                let lens: Vec<usize> =
                    self.axes.values().map(|a| if let Axis::Values(v) = a { v.len() } else { 0 }).collect();
                if let Some(j) = lens.iter().position(|&l| l != lens[0]) {
                    return Err(sweep_error(format!(
                        "method = \"list\" takes point i from the i-th value of every axis: `{}` has {} values, `{}` {}",
                        keys[0], lens[0], keys[j], lens[j]
                    )));
                }
                let n = lens.first().copied().unwrap_or(1);
                (0..n)
                    .map(|i| self.axes.values().map(|a| if let Axis::Values(v) = a { v[i] } else { 0.0 }).collect())
                    .collect()
            }
            Method::Random | Method::Sobol => {
                let n = self.points.expect("checked above") as u64;
                let seed = self.seed.unwrap_or(0);
                let shift: Vec<u32> = (0..keys.len()).map(|j| (mix(seed, u64::MAX, j as u64) >> 32) as u32).collect();
                (0..n)
                    .map(|i| {
                        self.axes
                            .values()
                            .enumerate()
                            .map(|(j, axis)| {
                                let u = match self.method {
                                    Method::Sobol => (sobol(i as u32, j) ^ shift[j]) as f64 / 4294967296.0,
                                    _ => (mix(seed, i, j as u64) >> 11) as f64 / (1u64 << 53) as f64,
                                };
                                draw(axis, u)
                            })
                            .collect()
                    })
                    .collect()
            }
        };
        // Each value as the world holds it, so config.toml, curves.csv and summary.json agree.
        let mut points = Vec::with_capacity(raw.len());
        for p in raw {
            let mut values = Vec::with_capacity(p.len());
            for (key, &v) in keys.iter().zip(&p) {
                values.push(
                    held(key, v, base)
                        .map_err(|expected| sweep_error(format!("axis `{key}`: {v} is not {expected}")))?,
                );
            }
            points.push(values);
        }
        if !self.axes.is_empty() {
            let mut seen = std::collections::HashMap::new();
            for (i, p) in points.iter().enumerate() {
                let bits: Vec<u64> = p.iter().map(|v| v.to_bits()).collect();
                if let Some(first) = seen.insert(bits, i) {
                    let at: String = keys.iter().zip(p).map(|(k, v)| format!(" {k} = {v}")).collect();
                    let why = match self.method {
                        Method::Grid => format!("an axis lists a value twice ({at})"),
                        _ => format!("points {first} and {i} are the same ({at}); with few distinct values use method = \"grid\", or draw fewer points"),
                    };
                    return Err(sweep_error(format!(
                        "{why}: identical points are identical worlds, not more seeds (use run.seeds)"
                    )));
                }
            }
        }
        Ok(points)
    }
}

/// Refuses an axis whose range leaves its key's declared bound, or whose spec is malformed.
fn check_range(key: &str, axis: &Axis, bound: Bound, base: &Params) -> Result<()> {
    let (what, ends): (String, Vec<f64>) = match axis {
        Axis::Values(v) | Axis::Dist(Distribution::Choice(v)) => ("a value".into(), v.clone()),
        Axis::Dist(Distribution::Uniform([lo, hi])) => {
            if lo.partial_cmp(hi) != Some(std::cmp::Ordering::Less) {
                return Err(sweep_error(format!("axis `{key}`: uniform [{lo}, {hi}] needs lo < hi")));
            }
            (format!("uniform [{lo}, {hi}]"), vec![*lo, *hi])
        }
        Axis::Dist(Distribution::LogUniform([lo, hi])) => {
            if !(*lo > 0.0 && lo < hi) {
                return Err(sweep_error(format!("axis `{key}`: log_uniform [{lo}, {hi}] needs 0 < lo < hi")));
            }
            (format!("log_uniform [{lo}, {hi}]"), vec![*lo, *hi])
        }
        Axis::Dist(Distribution::Int([lo, hi])) => {
            if lo > hi {
                return Err(sweep_error(format!("axis `{key}`: int [{lo}, {hi}] needs lo <= hi")));
            }
            (format!("int [{lo}, {hi}]"), vec![*lo as f64, *hi as f64])
        }
    };
    for v in ends {
        if let Some(why) = bound.violation(v) {
            return Err(ConfigError::OutOfRange {
                key: key.into(),
                value: v.to_string(),
                why: format!("{why} (sweep axis `{key}`, {what})"),
            }
            .into());
        }
        held(key, v, base).map_err(|expected| match axis {
            Axis::Values(_) => sweep_error(format!("axis `{key}`: {v} is not {expected}")),
            _ => sweep_error(format!("axis `{key}`: {what} reaches {v}, which is not {expected}")),
        })?;
    }
    Ok(())
}

/// The value of `axis` at the unit coordinate `u` in [0, 1).
fn draw(axis: &Axis, u: f64) -> f64 {
    let pick = |v: &[f64]| v[((u * v.len() as f64) as usize).min(v.len() - 1)];
    match axis {
        Axis::Values(v) | Axis::Dist(Distribution::Choice(v)) => pick(v),
        Axis::Dist(Distribution::Uniform([lo, hi])) => lo + u * (hi - lo),
        Axis::Dist(Distribution::LogUniform([lo, hi])) => (lo.ln() + u * (hi.ln() - lo.ln())).exp().clamp(*lo, *hi),
        Axis::Dist(Distribution::Int([lo, hi])) => {
            let n = (hi - lo + 1) as f64;
            (*lo as f64 + (u * n).floor()).min(*hi as f64)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::records::{AgentParams, LearningParams, WorldParams};

    /// The `[sweep]` table of `text`, read as the config reads it (here, not through
    /// `experiment::config`, which imports this file).
    fn sweep(text: &str) -> Result<SweepConfig> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct File {
            #[serde(default)]
            sweep: SweepConfig,
        }
        let file: File = toml::from_str(text).map_err(|e| ConfigError::Invalid { message: e.to_string() })?;
        Ok(file.sweep)
    }

    /// The paper's per-world parameters, configs/paper.toml's `[world]`, `[agent]` and
    /// `[learning]` (condition 0, seed 0).
    fn base() -> Params {
        #[derive(Deserialize)]
        struct Paper {
            world: WorldParams,
            agent: AgentParams,
            learning: LearningParams,
        }
        let p: Paper = toml::from_str(include_str!("../../configs/paper.toml")).expect("configs/paper.toml");
        let terms = crate::records::Terms::preset(0);
        Params { condition: 0, seed: 0, world: p.world, agent: p.agent, learning: p.learning, terms }
    }

    const SPACE: &str = "[sweep]\nmethod = \"METHOD\"\npoints = 256\nseed = 7\n[sweep.axes]\n\
        \"learning.Re\" = { log_uniform = [1.0, 50.0] }\n\
        \"learning.eta_a_arm\" = { uniform = [0.001, 0.1] }\n\
        \"world.max_steps\" = { int = [20, 60] }\n\
        \"learning.eta_c_arm\" = { choice = [0.01, 0.02, 0.05] }\n";

    #[test]
    fn sampled_points_are_reproducible_in_bounds_and_distributed() {
        for method in ["random", "sobol"] {
            let s = sweep(&SPACE.replace("METHOD", method)).unwrap();
            let a = s.points(&base()).unwrap();
            assert_eq!(a, s.points(&base()).unwrap(), "{method}: same seed, same points");
            let other = sweep(&SPACE.replace("METHOD", method).replace("seed = 7", "seed = 8")).unwrap();
            assert_ne!(a, other.points(&base()).unwrap(), "{method}: another seed, other points");
            assert_eq!(a.len(), 256);
            // Keys in order: learning.Re, learning.eta_a_arm, learning.eta_c_arm, world.max_steps.
            for p in &a {
                assert!((1.0..=50.0).contains(&p[0]) && (0.001..=0.1).contains(&p[1]), "{p:?}");
                assert!([0.01, 0.02, 0.05].contains(&p[2]), "{p:?}");
                assert!((20.0..=60.0).contains(&p[3]) && p[3].fract() == 0.0, "{p:?}");
            }
            // log-uniform: the log is uniform, so a quarter of the points in each quarter of
            // [ln 1, ln 50] (exactly, for Sobol's 256 = 2^8 points; within 4 sd for random).
            let (lo, hi) = (1f64.ln(), 50f64.ln());
            let mut quarters = [0usize; 4];
            for p in &a {
                quarters[(((p[0].ln() - lo) / (hi - lo) * 4.0) as usize).min(3)] += 1;
            }
            let tol = if method == "sobol" { 1 } else { 28 };
            assert!(quarters.iter().all(|&q| q.abs_diff(64) <= tol), "{method}: {quarters:?}");
            // Every integer and every choice is drawn.
            for k in 20..=60 {
                assert!(a.iter().any(|p| p[3] == k as f64), "{method}: max_steps {k} never drawn");
            }
        }
    }

    #[test]
    fn the_first_points_of_a_longer_sweep_are_the_shorter_sweep() {
        for method in ["random", "sobol"] {
            let long = sweep(&SPACE.replace("METHOD", method)).unwrap().points(&base()).unwrap();
            let short = sweep(&SPACE.replace("METHOD", method).replace("256", "64")).unwrap().points(&base()).unwrap();
            assert_eq!(short[..], long[..64], "{method}");
        }
    }

    #[test]
    fn a_grid_crosses_its_axes_first_key_outermost() {
        let s = sweep("[sweep.axes]\n\"learning.Re\" = [5.0, 30.0]\n\"world.eat_radius\" = [0.5, 1.0, 2.0]\n").unwrap();
        assert_eq!(s.count(), 6);
        let p = s.points(&base()).unwrap();
        assert_eq!(
            p,
            vec![vec![5.0, 0.5], vec![5.0, 1.0], vec![5.0, 2.0], vec![30.0, 0.5], vec![30.0, 1.0], vec![30.0, 2.0]]
        );
    }

    #[test]
    fn a_resolved_sweep_lists_the_same_points() {
        let s = sweep(&SPACE.replace("METHOD", "sobol")).unwrap();
        let r = s.resolved(&base()).unwrap();
        assert_eq!(r.method, Method::List);
        assert_eq!(r.sampled.as_deref(), Some("sobol, 256 points, seed 7"));
        assert_eq!(r.points(&base()).unwrap(), s.points(&base()).unwrap());
        assert_eq!(r.count(), 256);
    }

    #[test]
    fn bad_specs_say_what_to_fix() {
        let err = |t: &str| sweep(t).and_then(|s| s.points(&base())).unwrap_err().to_string();
        let axes = "[sweep.axes]\n\"learning.Re\" = { uniform = [1.0, 5.0] }\n";
        for (text, want) in [
            (axes.to_string(), "cannot take: set method = \"random\" or \"sobol\""),
            (format!("[sweep]\nmethod = \"random\"\n{axes}"), "needs points = N"),
            ("[sweep]\npoints = 4\n[sweep.axes]\n\"learning.Re\" = [1.0]\n".to_string(), "points is for method"),
            (format!("[sweep]\nmethod = \"sobol\"\npoints = 0\n{axes}"), "at least 1"),
            (
                "[sweep]\nmethod = \"random\"\npoints = 4\n[sweep.axes]\n\"learning.eta_p\" = { log_uniform = [0.0, 1.0] }\n".into(),
                "`learning.eta_p`: log_uniform [0, 1] needs 0 < lo < hi",
            ),
            (
                "[sweep]\nmethod = \"random\"\npoints = 4\n[sweep.axes]\n\"learning.gamma_p\" = { uniform = [0.5, 1.5] }\n".into(),
                "`learning.gamma_p` = 1.5 is out of range: a discount factor lies in [0, 1] (sweep axis `learning.gamma_p`, uniform [0.5, 1.5])",
            ),
            (
                "[sweep]\nmethod = \"random\"\npoints = 4\n[sweep.axes]\n\"world.max_steps\" = { uniform = [20.0, 60.0] }\n".into(),
                "is not a non-negative integer",
            ),
            (
                "[sweep]\nmethod = \"random\"\npoints = 40\n[sweep.axes]\n\"world.max_steps\" = { int = [20, 22] }\n".into(),
                "are the same",
            ),
            (
                "[sweep]\nmethod = \"list\"\n[sweep.axes]\n\"learning.Re\" = [1.0, 2.0]\n\"learning.eta_p\" = [0.1]\n".into(),
                "`learning.Re` has 2 values, `learning.eta_p` 1",
            ),
            ("[sweep]\nseed = 3\n[sweep.axes]\n\"learning.Re\" = [1.0]\n".into(), "seed is the sampler's"),
            ("[sweep]\nmethod = \"sobol\"\npoints = 4\n[sweep.axes]\n\"learning.nope\" = [1.0]\n".to_string(), "unknown axis `learning.nope`"),
        ] {
            let e = err(&text);
            assert!(e.contains(want), "{text}\n{e}");
        }
        // A misspelt distribution is refused when the config is read.
        let e = sweep(
            "[sweep]\nmethod = \"random\"\npoints = 4\n[sweep.axes]\n\"learning.Re\" = { loguniform = [1.0, 5.0] }\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("learning.Re") || e.contains("sweep"), "{e}");
    }

    #[test]
    fn a_conditions_weights_and_gains_are_axes_of_every_method_within_their_bounds() {
        // A list along the simplex unpredicted + progress = 1, held as f32s (0.1 as 0.1).
        let s = sweep(
            "[sweep]\nmethod = \"list\"\n[sweep.axes]\n\"conditions.mix.unpredicted\" = [1.0, 0.9, 0.0]\n\"conditions.mix.progress\" = [0.0, 0.1, 1.0]\n",
        )
        .unwrap();
        // Keys in order: progress, then unpredicted.
        assert_eq!(s.points(&base()).unwrap(), vec![vec![0.0, 1.0], vec![0.1, 0.9], vec![1.0, 0.0]]);
        let grid =
            sweep("[sweep.axes]\n\"conditions.mix.on.touch\" = [0.0, -1.0]\n\"learning.Re\" = [5.0, 15.0]\n").unwrap();
        assert_eq!(grid.points(&base()).unwrap().len(), 4, "a weight may be negative: a cost");
        for method in ["random", "sobol"] {
            let text = format!("[sweep]\nmethod = \"{method}\"\npoints = 64\nseed = 2\n[sweep.axes]\n\"conditions.mix.gain.distractor\" = {{ uniform = [0.0, 2.0] }}\n\"conditions.mix.progress\" = {{ log_uniform = [0.01, 1.0] }}\n");
            let points = sweep(&text).unwrap().points(&base()).unwrap();
            assert_eq!(points.len(), 64);
            for p in &points {
                assert!((0.0..=2.0).contains(&p[0]) && (0.01..=1.0).contains(&p[1]), "{method}: {p:?}");
                assert_eq!(p[1], (p[1] as f32).to_string().parse::<f64>().unwrap(), "held as the f32 the world runs");
            }
        }
        let err = |t: &str| sweep(t).and_then(|s| s.points(&base())).unwrap_err().to_string();
        let e = err("[sweep.axes]\n\"conditions.mix.gain\" = [1.0, -0.5]\n");
        assert!(
            e.contains(
                "`conditions.mix.gain` = -0.5 is out of range: must not be negative (sweep axis `conditions.mix.gain`"
            ),
            "{e}"
        );
        let e = err("[sweep]\nmethod = \"random\"\npoints = 4\n[sweep.axes]\n\"conditions.mix.gain.touch\" = { uniform = [-1.0, 1.0] }\n");
        assert!(e.contains("`conditions.mix.gain.touch` = -1 is out of range: must not be negative"), "{e}");
        let e = err("[sweep.axes]\n\"conditions.mix.on\" = [nan]\n");
        assert!(e.contains("`conditions.mix.on` = NaN is out of range: must be a finite number"), "{e}");
        assert!(err("[sweep.axes]\n\"conditions.mix.on\" = [1e39]\n").contains(
            "axis `conditions.mix.on`: 1000000000000000000000000000000000000000 is not a number an f32 holds"
        ));
        assert!(err("[sweep.axes]\n\"conditions.mix.onn\" = [1.0]\n").contains("unknown term `onn`"));
        assert!(err("[sweep.axes]\n\"conditions.mix.on.eye\" = [1.0]\n").contains("unknown sensor `eye`"));
        assert!(err("[sweep.axes]\n\"world.nope\" = [1.0]\n").contains("conditions.NAME.TERM.SENSOR"));
    }
}
