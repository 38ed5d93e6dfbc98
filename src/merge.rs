//! `cumulearn merge`: one run directory from several runs of the same experiment made apart —
//! other seeds (`run.first_seed`), other conditions or other sweep values, on other machines
//! or backends — so that `plot` and `report` see them as one batch. The merged directory holds
//! curves.csv, summary.json and COMMAND; it has no config.toml (no single config made it), so
//! merge the original runs, not a merged one.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::run_dir::files::{self, CURVES};
use crate::run_dir::summary::{common_reach, groups};
use crate::run_dir::{Curves, CurvesWriter, Row, Summary};
use std::collections::HashSet;
use std::path::{Path, PathBuf};

fn merge_error(message: String) -> Error {
    Error::Merge(message)
}

/// The config with what may differ between merged runs cleared: which seeds, which conditions,
/// which values of each sweep axis (the axes themselves must agree).
fn protocol(c: &Config) -> String {
    let mut c = c.clone();
    c.run.first_seed = 0;
    c.run.seeds = 1;
    c.run.conditions.clear();
    // A swept key's own value is overwritten in every world: it may differ too.
    let mut p = c.params(0, 0);
    for (key, values) in c.sweep.axes.iter_mut() {
        values.clear();
        let _ = p.set(key, 0.0);
    }
    (c.world, c.agent, c.learning) = (p.world, p.agent, p.learning);
    c.to_toml()
}

struct Input {
    dir: PathBuf,
    summary: Summary,
    curves: Curves,
}

fn read_input(dir: &Path) -> Result<(Input, Config)> {
    let summary = Summary::load(dir)?;
    let config = files::read_config(dir)?.ok_or_else(|| {
        merge_error(format!("{} has no config.toml (a merged directory? merge the runs it came from)", dir.display()))
    })?;
    let curves = Curves::read(&dir.join(CURVES))?;
    Ok((Input { dir: dir.to_path_buf(), summary, curves }, config))
}

/// The training trials of a run's test blocks (of its first world).
fn block_trials(c: &Curves) -> &[u32] {
    &c.worlds[0].trials
}

/// Merges finished runs into `out`; returns the merged summary.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool, command: Option<&str>) -> Result<Summary> {
    if dirs.len() < 2 {
        return Err(merge_error("name at least two run directories".into()));
    }
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if let Some(d) = dirs.iter().find(|d| same(d, out)) {
        return Err(merge_error(format!("--out {} is one of the runs to merge; choose a new directory", d.display())));
    }
    let mut inputs = Vec::new();
    let mut first: Option<(String, PathBuf)> = None;
    let mut first_axes: Option<(Vec<String>, PathBuf)> = None;
    for dir in dirs {
        let (input, config) = read_input(dir)?;
        let p = protocol(&config);
        let axes: Vec<String> = config.sweep.axes.keys().cloned().collect();
        if let Some((a0, d0)) = &first_axes {
            if *a0 != axes {
                return Err(merge_error(format!(
                    "{} sweeps {a0:?} and {} sweeps {axes:?}: merged runs sweep the same keys (values may differ)",
                    d0.display(),
                    dir.display()
                )));
            }
        } else {
            first_axes = Some((axes, dir.clone()));
        }
        match &first {
            None => first = Some((p, dir.clone())),
            Some((p0, d0)) if *p0 != p => {
                let (a, b) = p0.lines().zip(p.lines()).find(|(a, b)| a != b).unwrap_or(("", ""));
                return Err(merge_error(format!(
                    "{} and {} are different experiments: `{a}` against `{b}` (only seeds, conditions and sweep values may differ)",
                    d0.display(),
                    dir.display()
                )));
            }
            Some(_) => {}
        }
        if let Some(i0) = inputs.first().filter(|i0: &&Input| i0.curves.axes != input.curves.axes) {
            return Err(merge_error(format!(
                "{} has other curves.csv columns than {}",
                dir.display(),
                i0.dir.display()
            )));
        }
        if let Some(i0) = inputs.first().filter(|i0: &&Input| block_trials(&i0.curves) != block_trials(&input.curves)) {
            return Err(merge_error(format!(
                "{} tested at other trials than {} (a run resumed off the test_every grid?)",
                dir.display(),
                i0.dir.display()
            )));
        }
        if let Some(w) = input.curves.worlds.iter().find(|w| w.trials != input.curves.worlds[0].trials) {
            return Err(merge_error(format!(
                "{}: world {} has other test blocks than world {} (an unfinished run?)",
                dir.display(),
                w.world,
                input.curves.worlds[0].world
            )));
        }
        inputs.push(input);
    }
    let mut seen = HashSet::new();
    for i in &inputs {
        for w in &i.summary.per_world {
            let key = (w.condition, w.seed, w.axes.values().map(|v| v.to_bits()).collect::<Vec<_>>());
            if !seen.insert(key) {
                let axes: String = w.axes.iter().map(|(k, v)| format!(", {k} = {v}")).collect();
                return Err(merge_error(format!(
                    "{} repeats a world of an earlier run ({}, seed {}{axes}): the same world twice is not two seeds",
                    i.dir.display(),
                    w.condition,
                    w.seed
                )));
            }
        }
    }

    files::prepare_dir(out, force)?;
    let _lock = files::lock_dir(out)?;
    files::remove_outputs(out)?;
    if let Some(line) = command {
        files::record_command(out, line, false)?;
    }
    let mut curves = CurvesWriter::create(&out.join(CURVES), &inputs[0].curves.axes)?;
    let mut per_world = Vec::new();
    let mut offset = 0;
    for i in &inputs {
        let rows: Vec<Row> = i.curves.rows().into_iter().map(|r| Row { world: r.world + offset, ..r }).collect();
        curves.write_rows(&rows)?;
        per_world.extend(i.summary.per_world.iter().cloned().map(|mut w| {
            w.world += offset;
            w
        }));
        offset += i.summary.worlds;
    }
    let mut backends: Vec<&str> = Vec::new();
    for i in &inputs {
        if !backends.contains(&i.summary.backend.as_str()) {
            backends.push(&i.summary.backend);
        }
    }
    let summary = Summary {
        backend: backends.join(" + "),
        trials: inputs[0].summary.trials,
        worlds: offset,
        wall_seconds: inputs.iter().map(|i| i.summary.wall_seconds).sum(),
        reachable_fraction: common_reach(&per_world),
        conditions: groups(&per_world),
        per_world,
    };
    summary.write(out)?;
    Ok(summary)
}
