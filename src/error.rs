//! Errors of the library, one enum per area where a caller would act on the kind (fix the
//! config, choose another run directory or pass --force, fall back to another backend); each
//! message names the key, flag, file or limit to fix.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Options(#[from] OptionsError),
    #[error(transparent)]
    RunDir(#[from] RunDirError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// An instruction set asked for (CUMULEARN_ISA) that this machine cannot run.
    #[error("CPU: CUMULEARN_ISA={asked}: not an instruction set this machine runs (it has: {})", available.join(", "))]
    Isa { asked: String, available: Vec<&'static str> },
    /// A backend given states and weights that do not fit its batch (`Backend::load`).
    #[error("backend load: {0}")]
    Load(#[from] LoadError),
    #[error("cannot draw {path}: {message}")]
    Plot { path: PathBuf, message: String },
    /// A `plot --point` that names no point of the run.
    #[error("plot: --point {point}: {why}")]
    PlotPoint { point: String, why: String },
    // The three commands below refuse in many ways, each sentence naming its flag or file;
    // a caller acts on them all alike (fix the command line), so each keeps one message.
    /// `render`: a world, block, step or output that the run or the format cannot give.
    #[error("render: {0}")]
    Render(String),
    /// `merge`: inputs that are not parts of one experiment.
    #[error("merge: {0}")]
    Merge(String),
    /// sbatch or squeue failed, or a submission directory is not what `slurm` needs.
    #[error("slurm: {0}")]
    Slurm(String),
    /// A `--shard` that names no world of the batch.
    #[error("shard {shard} holds no worlds: the batch has only {worlds}")]
    EmptyShard { shard: String, worlds: usize },
    /// A job larger than the machine's memory, refused before anything scaled with it was
    /// allocated; `message` names the option, what it needs, what is available and what fits.
    #[error("{message}")]
    Memory { need: u64, available: u64, message: String },
    /// `compare`: a group that does not parse or matches no world.
    #[error(transparent)]
    Compare(#[from] CompareError),
}

/// The GPU backend. `--backend auto` falls back to the CPU on `NoAdapter` only: an adapter
/// that exists and fails is an error naming it, never a silent change of backend.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter at all (no driver, no loader, no device).
    #[error("no GPU adapter ({reason}); on Linux without a GPU, Mesa's software Vulkan driver (package mesa-vulkan-drivers) provides one")]
    NoAdapter { reason: String },
    /// A batch that does not fit the adapter's limits or memory; nothing was run.
    #[error("GPU: {message}")]
    Limit { limit: &'static str, message: String },
    /// The adapter was found but failed: opening it, compiling a shader, running or reading back.
    #[error("GPU adapter {adapter}: {what}: {message}")]
    Failed { adapter: String, what: &'static str, message: String },
}

/// States and weights that a backend cannot continue from.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{states} world states and {weights} weights for a batch of {worlds} worlds with {weights_per_world} weights each")]
    Size { states: usize, weights: usize, worlds: usize, weights_per_world: usize },
    #[error("world {world} is not at the end of a block")]
    MidBlock { world: usize },
}

/// A config file, `--set` or sweep that cannot run: nothing has started.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{origin} is not valid TOML: {message}")]
    Parse { origin: String, message: String },
    #[error("config: {message}")]
    Invalid { message: String },
    #[error("unknown config key `{key}` in {origin}")]
    UnknownKey { key: String, origin: String },
    #[error("config key `{key}` in {origin} must be {expected}, got {got}")]
    WrongType { key: String, origin: String, expected: String, got: String },
    #[error("`{key}` = {value} is out of range: {why}")]
    OutOfRange { key: String, value: String, why: String },
    #[error("--set `{arg}`: expected KEY=VALUE with KEY like `learning.Re`")]
    BadOverride { arg: String },
    #[error("sweep: {0}")]
    Sweep(String),
}

/// A config key's value refused: out of its bound, or not what its neighbours allow.
pub fn out_of_range(key: &str, v: f64, why: &str) -> Error {
    ConfigError::OutOfRange { key: key.into(), value: v.to_string(), why: why.into() }.into()
}

/// A command's options that cannot run together, or with the config: nothing has started.
/// Each message opens with the flag (or the command) to change.
#[derive(Debug, thiserror::Error)]
pub enum OptionsError {
    /// `flag` excludes something else the run was given (another flag, or a config section).
    #[error("{flag}: {why}")]
    Conflict { flag: &'static str, why: String },
    /// `cumulearn sweep` with a config that has no axes to sweep.
    #[error("sweep: the config has no [sweep.axes] table (e.g. \"learning.Re\" = [5.0, 15.0, 30.0]); give one with --config FILE, or run the config with `cumulearn train`")]
    SweepWithoutAxes,
}

/// A run directory or one of its files that is not what the command needs.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("output directory {path} is not empty (it holds {entry}); choose another --out or pass --force")]
    OutputNotEmpty { path: PathBuf, entry: String },
    #[error("output file {path} exists; choose another path or pass --force")]
    OutputExists { path: PathBuf },
    #[error("{dir} is being written by another cumulearn process (its {lock} is locked); wait for it, or choose another --out")]
    Busy { dir: PathBuf, lock: &'static str },
    #[error("{dir} has no summary.json: the run has not finished (stopped by --until, killed, or still running); `cumulearn resume {dir}` continues it, `cumulearn plot {dir}` draws what it has")]
    Unfinished { dir: PathBuf },
    #[error("{path}, line {line}: {message}")]
    Curves { path: PathBuf, line: u64, message: String },
    #[error("checkpoint {path}: {message}")]
    Checkpoint { path: PathBuf, message: String },
    /// A run's file (summary.json, shard.toml, snapshots.bin, a Slurm submission's jobs
    /// file) that does not parse as its format.
    #[error("{path} is not a valid {format}: {message}")]
    Parse { path: PathBuf, format: &'static str, message: String },
    /// `render --from-block` asks for a world or block that snapshots.bin does not keep.
    #[error("{path}: {message}")]
    Snapshots { path: PathBuf, message: String },
}

pub type Result<T> = std::result::Result<T, Error>;

/// A name that is none of a choice's values (a backend, a metric, a curves format, a replay's
/// noise), as `FromStr` refuses it for callers other than the command line (the Python
/// module): the message lists the values.
#[derive(Debug, PartialEq, thiserror::Error)]
#[error("`{given}` is not {what}: choose {}", choices.join(", "))]
pub struct UnknownName {
    pub what: &'static str,
    pub given: String,
    pub choices: Vec<&'static str>,
}

impl UnknownName {
    /// The value that `values` names `given`, or the error listing their names.
    pub fn pick<T: Copy>(
        what: &'static str,
        given: &str,
        values: &[(&'static str, T)],
    ) -> std::result::Result<T, Self> {
        match values.iter().find(|(name, _)| *name == given) {
            Some(&(_, v)) => Ok(v),
            None => {
                Err(UnknownName { what, given: given.to_string(), choices: values.iter().map(|(n, _)| *n).collect() })
            }
        }
    }
}

/// `compare`: a group of seeds that does not parse or matches no world.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error("{spec}: {why} (a group is RUN_DIR, RUN_DIR:CONDITION or RUN_DIR:CONDITION,AXIS=VALUE,...)")]
    BadGroup { spec: String, why: String },
    #[error("{spec}: no worlds match in {dir} (its groups: {have})")]
    NoWorlds { spec: String, dir: PathBuf, have: String },
    #[error("{path}: {why} (a family is `name = \"...\"` and one [[test]] per test: name, a, b, and kind = \"interaction\" with c, d or kind = \"logrank\")")]
    Family { path: PathBuf, why: String },
}
