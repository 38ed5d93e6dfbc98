//! What a run directory holds, read through the library as `report`, `plot` and `render`
//! read it: its summary, the groups' scores, its config, figures, a world's weights and
//! states, a replay; and, for `cumulearn.optuna`'s pruning, the scores at the last checkpoint
//! and worlds stopped there as a rung of successive halving stops them.

use crate::config::PyConfig;
use crate::run::metric;
use crate::{invalid, to_py};
use cumulearn::run_dir::metrics::Metric;
use cumulearn::run_dir::summary::{group_members, score_of};
use cumulearn::run_dir::{RunDir, Summary};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

fn summary(run_dir: &Path) -> PyResult<Summary> {
    RunDir::read(run_dir).summary().map_err(to_py)
}

/// The run's summary.json as the library reads it, as JSON text.
#[pyfunction]
pub fn summary_json(run_dir: PathBuf) -> PyResult<String> {
    Ok(serde_json::to_string(&summary(&run_dir)?).expect("a summary serializes"))
}

/// What `cumulearn report RUN_DIR` prints of the run's summary (after its header line).
#[pyfunction]
#[pyo3(signature = (run_dir, top=None, by="final", all=false))]
pub fn report(run_dir: PathBuf, top: Option<usize>, by: &str, all: bool) -> PyResult<String> {
    Ok(cumulearn::commands::report::report(&summary(&run_dir)?, top, metric(by)?, all))
}

/// Every group (condition x sweep point) with its score by `by` as `report --by` ranks it
/// (`t50`: minus the median trials to 50%, so higher is better for every metric), in the
/// summary's order.
#[pyfunction]
#[pyo3(signature = (run_dir, by="final"))]
pub fn scores(py: Python<'_>, run_dir: PathBuf, by: &str) -> PyResult<Vec<PyObject>> {
    let by = metric(by)?;
    group_scores(py, &summary(&run_dir)?, by)
}

/// `s`'s groups, each a dict of its condition, axes, score by `by`, seeds, worlds and rung.
fn group_scores(py: Python<'_>, s: &Summary, by: Metric) -> PyResult<Vec<PyObject>> {
    let members = group_members(&s.per_world);
    let mut out = Vec::with_capacity(s.conditions.len());
    for (g, m) in s.conditions.iter().zip(&members) {
        let d = PyDict::new(py);
        d.set_item("condition", g.condition.name())?;
        d.set_item("axes", g.axes.clone())?;
        d.set_item("score", score_of(m, g, by))?;
        d.set_item("seeds", g.seeds)?;
        d.set_item("stopped_at", g.stopped_at)?;
        d.set_item("worlds", m.iter().map(|w| w.world).collect::<Vec<_>>())?;
        out.push(d.into_any().unbind());
    }
    Ok(out)
}

/// Draws the run's figures into `out` (default: the run directory), as `cumulearn plot`;
/// returns the files written.
#[pyfunction]
#[pyo3(signature = (run_dir, out=None, smooth=1, top=cumulearn::commands::plot::DEFAULT_TOP))]
pub fn plot(
    py: Python<'_>,
    run_dir: PathBuf,
    out: Option<PathBuf>,
    smooth: usize,
    top: usize,
) -> PyResult<Vec<PathBuf>> {
    if smooth == 0 {
        return Err(invalid("smooth", "0", "must be at least 1"));
    }
    let out = out.unwrap_or_else(|| run_dir.clone());
    let opts = cumulearn::commands::plot::PlotOptions { top, ..cumulearn::commands::plot::PlotOptions::new(smooth) };
    py.allow_threads(|| cumulearn::commands::plot::plot_with(&run_dir, &out, &opts)).map_err(to_py)
}

/// The run's config.toml as a `Config` (`None` for a merged run, which has none).
#[pyfunction]
pub fn run_config(run_dir: PathBuf) -> PyResult<Option<PyConfig>> {
    let run = RunDir::read(&run_dir);
    match run.config_text().map_err(to_py)? {
        Some((text, path)) => PyConfig::from_file_text(text, path.display().to_string()).map(Some),
        None => Ok(None),
    }
}

/// A named part of a world's weights: (name, offset, shape).
type Part = (String, usize, Vec<usize>);

/// One world's weights from the run's checkpoint.bin (its last checkpoint; a world stopped
/// by halving keeps those of its rung): (the trials they were saved at, their f32 bytes, each
/// named part as (name, offset, shape)). A network's part is unit-major, one row per input
/// unit and a column per output; its bias, the row after, is a part of its own.
#[pyfunction]
pub fn world_weights(
    py: Python<'_>,
    run_dir: PathBuf,
    world: i64,
) -> PyResult<(u32, Py<pyo3::types::PyBytes>, Vec<Part>)> {
    use cumulearn::model::agent::{ARM_OUT, EYE_OUT, N_PRED, PRED_DISTR, PRED_FOOD, PRED_OUT, PRED_TOUCH};
    let config = made_by(&run_dir)?;
    let ckpt = RunDir::read(&run_dir).checkpoint().map_err(to_py)?;
    let g = config.grids;
    let worlds = ckpt.states.len();
    // An i64, so that a negative index is a ValueError like a large one, not an OverflowError.
    let Some(world) = usize::try_from(world).ok().filter(|&w| w < worlds) else {
        return Err(invalid(
            "world",
            &world.to_string(),
            &format!("the run has {worlds} worlds (0 to {})", worlds.saturating_sub(1)),
        ));
    };
    let per = g.weights_per_world();
    let w = &ckpt.weights[world * per..(world + 1) * per];
    let bytes: Vec<u8> = w.iter().flat_map(|x| x.to_ne_bytes()).collect();
    let mut parts = Vec::new();
    let mut net = |name: &str, offset: usize, units: usize, outputs: usize| {
        parts.push((name.to_string(), offset, vec![units, outputs]));
        parts.push((format!("{name}_bias"), offset + units * outputs, vec![outputs]));
    };
    net("eye", 0, g.eye_units(), EYE_OUT);
    net("arm", g.arm_offset(), g.arm_units(), ARM_OUT);
    let predictors = [(PRED_FOOD, "predictor_food"), (PRED_DISTR, "predictor_distr"), (PRED_TOUCH, "predictor_touch")];
    debug_assert_eq!(predictors.len(), N_PRED);
    for (p, name) in predictors {
        net(name, g.pred_offset(p), g.pred_units(), PRED_OUT);
    }
    Ok((ckpt.trials(), pyo3::types::PyBytes::new(py, &bytes).unbind(), parts))
}

/// Whether the run has its summary.json: it trained all its trials.
#[pyfunction]
pub fn finished(run_dir: PathBuf) -> bool {
    RunDir::read(&run_dir).has_summary()
}

/// Whether `path` is a run directory (`RunDir::is_run`), and the files that make one.
#[pyfunction]
pub fn is_run(path: PathBuf) -> (bool, String) {
    (RunDir::is_run(&path), RunDir::run_files())
}

/// The training trials of the run's last checkpoint, read from its first sections: where an
/// unfinished run stopped (`until`, Ctrl-C, a kill). `None` where it has no checkpoint.
#[pyfunction]
pub fn checkpoint_trials(run_dir: PathBuf) -> PyResult<Option<u32>> {
    RunDir::read(&run_dir).checkpoint_trials().map_err(to_py)
}

/// The config the run in `run_dir` was made by; a merged run, which has none, is refused.
fn made_by(run_dir: &Path) -> PyResult<cumulearn::experiment::config::Config> {
    let run = RunDir::read(run_dir);
    cumulearn::experiment::config::Config::of_run(&run).map_err(to_py)?.ok_or_else(|| {
        invalid(
            "run_dir",
            &run_dir.display().to_string(),
            "has no config.toml (a merged run): open the runs it came from",
        )
    })
}

/// The config and the checkpoint of the run in `run_dir`, with the batch they run.
fn checkpointed(run_dir: &Path) -> PyResult<(cumulearn::experiment::batch::Batch, cumulearn::run_dir::Checkpoint)> {
    let config = made_by(run_dir)?;
    let run = RunDir::read(run_dir);
    let shard = run.shard().map_err(to_py)?.unwrap_or(cumulearn::experiment::shard::Shard::WHOLE);
    let batch = cumulearn::experiment::batch::Batch::shard(&config, shard).map_err(to_py)?;
    Ok((batch, run.checkpoint().map_err(to_py)?))
}

/// The groups still training at the run's last checkpoint with their scores by `by` there, as
/// a rung of successive halving ranks them (`Batch::summarize` over the checkpoint): (the
/// checkpoint's trials, the groups as `scores` gives them).
#[pyfunction]
#[pyo3(signature = (run_dir, by="final"))]
pub fn checkpoint_scores(py: Python<'_>, run_dir: PathBuf, by: &str) -> PyResult<(u32, Vec<PyObject>)> {
    let by = metric(by)?;
    let (batch, at) = checkpointed(&run_dir)?;
    let mut s = batch.summarize(&at, at.wall_seconds);
    let running: Vec<usize> = (0..batch.worlds.len()).filter(|&i| at.stopped[i].is_none()).collect();
    s.per_world = running.iter().map(|&i| s.per_world[i].clone()).collect();
    s.conditions = cumulearn::run_dir::summary::groups(&s.per_world);
    Ok((at.trials(), group_scores(py, &s, by)?))
}

/// Stops `worlds` of the unfinished run in `run_dir` at its last checkpoint, as a rung of
/// successive halving stops them: their curves end there, `resume` trains the others only,
/// and the summary gives them `stopped_at`. Returns how many worlds still train.
#[pyfunction]
pub fn stop_worlds(run_dir: PathBuf, worlds: Vec<usize>) -> PyResult<usize> {
    let locked = RunDir::open(&run_dir).map_err(to_py)?;
    if locked.has_summary() {
        return Err(invalid("run_dir", &run_dir.display().to_string(), "the run has finished: no world trains on"));
    }
    let (_, mut at) = checkpointed(&run_dir)?;
    let trials = at.trials();
    for &w in &worlds {
        if w >= at.stopped.len() {
            return Err(invalid("world", &w.to_string(), &format!("the run has {} worlds", at.stopped.len())));
        }
        at.stopped[w].get_or_insert(trials);
    }
    locked.write_checkpoint(&at).map_err(to_py)?;
    Ok(at.stopped.iter().filter(|s| s.is_none()).count())
}

/// One stage of a rendering: its training trials and each replayed trial as (its random key,
/// how it ended, its steps).
type Stage = (u32, Vec<(u32, String, usize)>);

/// Replays test trials of one world of the run from its checkpoint (or its snapshots from
/// `from_block` on) and draws them, as `cumulearn render`: the world by its index, or by
/// `condition` and `seed`. Returns the file written and, per stage (training trials), each
/// replayed trial as (its random key, how it ended, its steps).
#[pyfunction]
#[pyo3(signature = (run_dir, world=None, *, condition=None, seed=None, out=None, trials=1, first_trial=0, noise="test", from_block=None, step=None, force=false))]
#[allow(clippy::too_many_arguments)]
pub fn render(
    py: Python<'_>,
    run_dir: PathBuf,
    world: Option<i64>,
    condition: Option<&str>,
    seed: Option<u32>,
    out: Option<PathBuf>,
    trials: u32,
    first_trial: u32,
    noise: &str,
    from_block: Option<u32>,
    step: Option<usize>,
    force: bool,
) -> PyResult<(PathBuf, Vec<Stage>)> {
    use cumulearn::commands::render::{Noise, RenderOptions, WorldChoice};
    let world = match (world, condition, seed) {
        (Some(i), None, None) => WorldChoice::Index(
            // A negative index is a ValueError like a large one, not an OverflowError.
            usize::try_from(i).map_err(|_| invalid("world", &i.to_string(), "a world's index is 0 or more"))?,
        ),
        (None, Some(c), Some(seed)) => {
            let condition: cumulearn::records::Condition =
                c.parse().map_err(|why: String| invalid("condition", &format!("\"{c}\""), &why))?;
            WorldChoice::Seed { condition, seed }
        }
        _ => return Err(invalid("world", "?", "give the world's index, or its condition and seed")),
    };
    if trials == 0 {
        return Err(invalid("trials", "0", "must be at least 1"));
    }
    let noise =
        noise.parse::<Noise>().map_err(|_| invalid("noise", &format!("\"{noise}\""), "choose \"test\" or \"off\""))?;
    let opts = RenderOptions { world, trials, first_trial, noise, from_block, step, out, force };
    let r = py.allow_threads(|| cumulearn::commands::render::render(&run_dir, &opts)).map_err(to_py)?;
    let stages = r
        .stages
        .iter()
        .map(|(t, traces)| (*t, traces.iter().map(|x| (x.trial, x.outcome.name().to_string(), x.steps())).collect()))
        .collect();
    Ok((r.out, stages))
}

/// A field of the world state: (name, "f32" or "u32", how many: 0 for a scalar).
type StateField = (String, String, usize);

/// Every world's state from the run's checkpoint.bin: (the trials it was saved at, the
/// states' bytes, world after world, and the fields of one, in order). The fields are the
/// library's declaration of `WorldState` (`WorldState::wgsl_struct`, the layout the GPU
/// shares), all 4 bytes wide, so a state is their values back to back.
#[pyfunction]
pub fn world_states(py: Python<'_>, run_dir: PathBuf) -> PyResult<(u32, Py<pyo3::types::PyBytes>, Vec<StateField>)> {
    use cumulearn::records::WorldState;
    let at = RunDir::read(&run_dir).checkpoint().map_err(to_py)?;
    let declared = WorldState::wgsl_struct();
    let mut fields = Vec::new();
    for line in declared.lines().filter_map(|l| l.trim().strip_suffix(',')) {
        let (name, ty) = line.split_once(": ").expect("a WGSL field is `name: type`");
        let (kind, count) = match ty.strip_prefix("array<").and_then(|t| t.strip_suffix('>')) {
            Some(inner) => {
                let (kind, n) = inner.split_once(", ").expect("an array is `array<T, N>`");
                (kind, n.parse::<usize>().expect("an array's length is a number"))
            }
            None => (ty, 0),
        };
        assert!(kind == "f32" || kind == "u32", "WorldState field {name}: {kind}");
        fields.push((name.to_string(), kind.to_string(), count));
    }
    let bytes: usize = fields.iter().map(|f| 4 * f.2.max(1)).sum();
    assert_eq!(bytes, std::mem::size_of::<WorldState>(), "WorldState's fields are 4 bytes wide, unpadded");
    let data: &[u8] = bytemuck::cast_slice(&at.states);
    Ok((at.trials(), pyo3::types::PyBytes::new(py, data).unbind(), fields))
}
