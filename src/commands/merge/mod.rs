//! `cumulearn merge`: one run directory from several runs of the same experiment made apart —
//! other seeds (`run.first_seed`), other conditions or other sweep values, on other machines
//! or backends — so that `plot` and `report` see them as one batch. The merged directory holds
//! curves.csv (or what it becomes, as for a finished run: `run_dir::curves::finish`),
//! summary.json and COMMAND; it has no config.toml (no single config made it), so merge the
//! original runs, not a merged one.

use crate::backend::BackendId;
use crate::error::{Error, Result};
use crate::experiment::config::Config;
use crate::run_dir::measures::Group;
use crate::run_dir::summary::{common_reach, groups};
use crate::run_dir::RunDir;
use crate::run_dir::{CurvesFormat, Summary};
use std::collections::HashSet;
use std::path::{Path, PathBuf};

mod input;
mod stream;

use input::{merge_error, Input, Order};
use stream::{block_trials, open_rows, write_rows};

/// The config with what may differ between merged runs cleared: which seeds, which conditions,
/// which values of each sweep axis (the axes themselves must agree).
fn protocol(c: &Config) -> String {
    let mut c = c.clone();
    c.run.first_seed = 0;
    c.run.seeds = 1;
    c.run.conditions.clear();
    // A swept key's own value is overwritten in every world: it may differ too.
    let mut p = c.params(0, 0);
    for key in c.sweep.keys() {
        let _ = p.set(&key, 0.0);
    }
    // How the points were chosen may differ too (a grid run merged with a sampled one).
    c.sweep = crate::experiment::sweep::SweepConfig {
        axes: c.sweep.keys().into_iter().map(|k| (k, Vec::new().into())).collect(),
        ..Default::default()
    };
    (c.world, c.agent, c.learning) = (p.world, p.agent, p.learning);
    c.to_toml()
}

fn read_input(dir: &Path) -> Result<(Input, Config)> {
    let run = RunDir::read(dir);
    let summary = run.summary()?;
    let config = Config::of_run(&run)?.ok_or_else(|| {
        merge_error(format!("{} has no config.toml (a merged directory? merge the runs it came from)", dir.display()))
    })?;
    let reader = open_rows(&run, &summary)?;
    let (axes, kept) = (reader.axes.clone(), reader.kept);
    let trials = block_trials(reader, dir)?;
    Ok((Input { dir: dir.to_path_buf(), run, summary, axes, kept, trials }, config))
}

/// Refuses a merge whose summaries (read whole) and readers (a Parquet slice each) would not
/// fit, judged from the files' sizes before any is read.
fn budget(dirs: &[PathBuf]) -> Result<()> {
    // A summary.json parses into about three times its text; a Parquet reader holds a page
    // of each column and a slice of rows (`parquet::READER_BYTES`).
    let mut need = 0u64;
    for d in dirs {
        let run = RunDir::read(d);
        need = need.saturating_add(3 * run.summary_bytes());
        if crate::run_dir::parquet::is_parquet(&run.curves_path()) {
            need = need.saturating_add(crate::run_dir::parquet::READER_BYTES);
        }
    }
    crate::experiment::memory::refuse_bytes(&format!("merge of {} runs", dirs.len()), need)
}

/// Merges finished runs into `out`, its curves.csv left as `curves` says
/// (`run_dir::curves::finish`; `None`: Parquet from `run_dir::curves::PARQUET_AT` on); returns
/// the merged summary. The shards of one batch (`--shard`), given as their directories or the
/// one that holds them, are joined into the run the batch would have been at once.
pub fn merge_with(
    dirs: &[PathBuf],
    out: &Path,
    force: bool,
    command: Option<&str>,
    curves: Option<CurvesFormat>,
) -> Result<Summary> {
    let dirs = &shard_dirs(dirs)?;
    budget(dirs)?;
    let shards = dirs.iter().map(|d| RunDir::read(d).shard()).collect::<Result<Vec<_>>>()?;
    if let Some(k) = shards.iter().position(Option::is_some) {
        return merge_shards(dirs, &shards, k, out, force, command, curves);
    }
    if dirs.len() < 2 {
        return Err(merge_error("name at least two run directories".into()));
    }
    if let Some(d) = dirs.iter().find(|d| same_dir(d, out)) {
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
        if let Some(i0) = inputs.first().filter(|i0: &&Input| i0.axes != input.axes) {
            return Err(merge_error(format!(
                "{} has other curves.csv columns than {}",
                dir.display(),
                i0.dir.display()
            )));
        }
        if let Some(i0) = inputs.first().filter(|i0: &&Input| i0.trials != input.trials) {
            return Err(merge_error(format!(
                "{} tested at other trials than {} (a run resumed off the test_every grid?)",
                dir.display(),
                i0.dir.display()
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
    // Each run's worlds after the last's: renumbered, rows in the runs' order.
    let (mut per_world, mut offset) = (Vec::new(), 0);
    for i in &inputs {
        per_world.extend(i.summary.per_world.iter().cloned().map(|mut w| {
            w.world += offset;
            w
        }));
        offset += i.summary.worlds;
    }
    // Separate runs may differ in seeds, conditions and sweep values: no one config made them.
    write(&inputs, Merged { rows: Order::RunByRun, per_world, config: None }, out, force, command, curves)
}

/// What a merge writes, the same for runs and for shards: the rows in the order curves.csv
/// holds them, every world's summary in world order, and the config that made them all
/// (shards only).
struct Merged {
    rows: Order,
    per_world: Vec<crate::run_dir::WorldSummary>,
    config: Option<String>,
}

/// Writes the merged run: one RunDir (created and locked, an earlier run's outputs cleared),
/// its COMMAND, config, curves (the measures every input carries), summary.json, and the
/// curves in their final form. The one path both kinds of merge take.
fn write(
    inputs: &[Input],
    merged: Merged,
    out: &Path,
    force: bool,
    command: Option<&str>,
    format: Option<CurvesFormat>,
) -> Result<Summary> {
    let Merged { rows, per_world, config } = merged;
    let summary = Summary {
        backend: backends(inputs.iter().map(|i| &i.summary)),
        backend_ids: backend_ids(inputs.iter().map(|i| &i.summary)),
        trials: inputs[0].summary.trials,
        worlds: per_world.len(),
        wall_seconds: inputs.iter().map(|i| i.summary.wall_seconds).sum(),
        reachable_fraction: common_reach(&per_world),
        conditions: groups(&per_world),
        per_world,
    };
    let run = RunDir::create(out, force)?;
    run.clear()?;
    if let Some(line) = command {
        run.record_command(line, false)?;
    }
    if let Some(text) = &config {
        run.write_config(text)?;
    }
    let dirs: Vec<&Path> = inputs.iter().map(|i| i.dir.as_path()).collect();
    crate::run_dir::provenance::record_merge(&run, &dirs, config.as_deref(), summary.backend.clone())?;
    let kept = inputs.iter().map(|i| i.kept).min().unwrap_or(Group::Paper);
    let mut curves = run.create_curves(&inputs[0].axes, kept)?;
    write_rows(inputs, rows, &mut curves)?;
    run.write_summary(&summary)?;
    drop(curves);
    finish_curves(&run, format)?;
    Ok(summary)
}

/// The merged curves.csv left as `format` says, said on stderr where it changes.
fn finish_curves(run: &RunDir, format: Option<CurvesFormat>) -> Result<()> {
    if let Some(f) = run.finish_curves(format)? {
        if f.format != CurvesFormat::Csv || f.note.is_some() {
            eprintln!("{f}");
        }
    }
    Ok(())
}

/// The run directories named, each directory that holds shards (a `slurm submit` DIR, its
/// `shards/`, or any parent of shard directories) replaced by its shards in order.
fn shard_dirs(dirs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for dir in dirs {
        if RunDir::is_run(dir) {
            out.push(dir.clone());
            continue;
        }
        let sub = crate::run_dir::submission::Layout::at(dir);
        let parent = if sub.is_submission() { sub.shards() } else { dir.clone() };
        let mut shards: Vec<PathBuf> = std::fs::read_dir(&parent)
            .map_err(|source| Error::Read { path: parent.clone(), source })?
            .flatten()
            .map(|e| e.path())
            .filter(|p| RunDir::read(p).shard().is_ok_and(|s| s.is_some()))
            .collect();
        // Numbered directories in numeric order (2 before 10), others by name.
        shards.sort_by_key(|p| {
            let name = p.file_name().unwrap_or_default().to_string_lossy().into_owned();
            (name.parse::<u64>().unwrap_or(u64::MAX), name)
        });
        if shards.is_empty() {
            return Err(merge_error(format!(
                "{} is neither a run directory nor holds shard directories",
                dir.display()
            )));
        }
        out.extend(shards);
    }
    Ok(out)
}

/// Joins the shards of one batch: all N parts, each once, of one config. Rows and worlds keep
/// the whole batch's numbers, so ordering them by test block and world gives the one-batch
/// curves.csv and summary.json (its wall time the shards' sum).
fn merge_shards(
    dirs: &[PathBuf],
    shards: &[Option<crate::experiment::shard::Shard>],
    k: usize,
    out: &Path,
    force: bool,
    command: Option<&str>,
    format: Option<CurvesFormat>,
) -> Result<Summary> {
    let text = |dir: &Path| match RunDir::read(dir).config_text()? {
        Some((text, _)) => Ok(text),
        None => {
            Err(merge_error(format!("{} is a shard without its config.toml: train the shard again", dir.display())))
        }
    };
    if let Some(d) = dirs.iter().find(|d| same_dir(d, out)) {
        return Err(merge_error(format!(
            "--out {} is one of the shards to merge; choose another directory",
            d.display()
        )));
    }
    let first = &dirs[k];
    let config_text = text(first)?;
    let first_shard = shards[k].expect("is a shard");
    let n = first_shard.count;
    let mut by_index: Vec<Option<&PathBuf>> = vec![None; n as usize];
    for (i, dir) in dirs.iter().enumerate() {
        if dirs[..i].iter().any(|d| same_dir(d, dir)) {
            return Err(merge_error(format!("{} is named twice", dir.display())));
        }
        let Some(shard) = shards[i] else {
            return Err(merge_error(format!(
                "{} is not a shard (it has no shard.toml) but {} is: merge the shards of one batch by themselves, then that with other runs",
                dir.display(),
                first.display()
            )));
        };
        if shard.count != n {
            return Err(merge_error(format!(
                "{} is shard {shard} but {} is shard {first_shard}: shards of another split of the batch",
                dir.display(),
                first.display()
            )));
        }
        let theirs = text(dir)?;
        if theirs != config_text {
            let (a, b) = config_text.lines().zip(theirs.lines()).find(|(a, b)| a != b).unwrap_or(("", ""));
            return Err(merge_error(format!(
                "{} is a shard of another config than {}: `{b}` against `{a}`",
                dir.display(),
                first.display()
            )));
        }
        if let Some(earlier) = by_index[shard.index as usize].replace(dir) {
            return Err(merge_error(format!("{} and {} are both shard {shard}", earlier.display(), dir.display())));
        }
    }
    let missing: Vec<String> = (0..n).filter(|&k| by_index[k as usize].is_none()).map(|k| format!("{k}/{n}")).collect();
    if !missing.is_empty() {
        let given: Vec<String> =
            by_index.iter().enumerate().filter_map(|(k, d)| d.map(|d| format!("{k}/{n} ({})", d.display()))).collect();
        return Err(merge_error(format!(
            "shard {} {} missing: all {n} are needed (each `--shard K/{n}` run makes one), given {}",
            missing.join(", "),
            if missing.len() == 1 { "is" } else { "are" },
            given.join(", ")
        )));
    }
    let mut inputs = Vec::new();
    for (k, dir) in by_index.iter().enumerate() {
        let (input, config) = read_input(dir.expect("every shard is there"))?;
        if let Some(w) = input.summary.per_world.iter().find(|w| w.world % n as usize != k) {
            return Err(merge_error(format!(
                "{} holds world {}, which is not in shard {k}/{n}: its files are not that shard's",
                input.dir.display(),
                w.world
            )));
        }
        inputs.push((input, config));
    }
    let mut per_world: Vec<_> = inputs.iter().flat_map(|(i, _)| i.summary.per_world.iter().cloned()).collect();
    per_world.sort_by_key(|w| w.world);
    let expected = crate::experiment::batch::Batch::count(&inputs[0].1);
    if per_world.len() as u64 != expected {
        return Err(merge_error(format!(
            "the shards hold {} worlds, their config's batch {expected}",
            per_world.len()
        )));
    }
    // One config made every shard: the merged run has it, like the batch run at once.
    let inputs: Vec<Input> = inputs.into_iter().map(|(i, _)| i).collect();
    write(
        &inputs,
        Merged { rows: Order::ByBlockThenWorld, per_world, config: Some(config_text) },
        out,
        force,
        command,
        format,
    )
}

/// The backends that ran the runs, each once, in order, joined by " + ".
fn backends<'a>(summaries: impl Iterator<Item = &'a Summary>) -> String {
    let mut names: Vec<&str> = Vec::new();
    for s in summaries {
        if !names.contains(&s.backend.as_str()) {
            names.push(&s.backend);
        }
    }
    names.join(" + ")
}

/// The backends that ran the runs, as data, each once, in order.
fn backend_ids<'a>(summaries: impl Iterator<Item = &'a Summary>) -> Vec<BackendId> {
    let mut ids: Vec<BackendId> = Vec::new();
    for id in summaries.flat_map(|s| &s.backend_ids) {
        if !ids.contains(id) {
            ids.push(id.clone());
        }
    }
    ids
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}
