//! The layout of a Slurm submission's directory, named here and nowhere else: DIR/slurm/
//! holds the resolved config, the two job scripts, their logs and the job ids; DIR/shards/K
//! is shard K's run directory; DIR itself becomes the merged run. `slurm` writes and reads
//! it; `merge` finds the shards in it. jobs.toml (`Jobs`) is read and written here too.

use crate::error::{Error, Result, RunDirError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The folder of the scripts, config, logs and job ids.
pub const SLURM: &str = "slurm";
/// The folder of the shards' run directories.
pub const SHARDS: &str = "shards";
/// The job ids (`slurm status` reads them).
const JOBS: &str = "jobs.toml";
/// The names a job script tests and passes in a shard's run directory and in DIR/slurm/ (the
/// script is shell text, so it names them; nothing joins them in Rust outside `run_dir`).
pub const SCRIPT_SUMMARY: &str = super::names::SUMMARY;
pub const SCRIPT_CHECKPOINT: &str = super::names::CHECKPOINT;
pub const SCRIPT_CONFIG: &str = super::names::CONFIG;
/// The array job's script and the merge job's.
pub const ARRAY_SCRIPT: &str = "array.sbatch";
pub const MERGE_SCRIPT: &str = "merge.sbatch";

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// A submission's shard count and job ids, in DIR/slurm/jobs.toml.
pub struct Jobs {
    /// Shards of the batch (array tasks 0 to shards - 1).
    pub shards: u32,
    /// The array's job id, once submitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub array: Option<String>,
    /// The merge job's id, once submitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merge: Option<String>,
}

/// A submission directory's layout.
#[derive(Clone, Debug)]
pub struct Layout {
    dir: PathBuf,
}

impl Layout {
    pub fn at(dir: &Path) -> Layout {
        Layout { dir: dir.to_path_buf() }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// DIR/slurm/.
    pub fn slurm(&self) -> PathBuf {
        self.dir.join(SLURM)
    }

    /// DIR/slurm/NAME (one of this module's names, or the config's).
    pub fn slurm_file(&self, name: &str) -> PathBuf {
        self.slurm().join(name)
    }

    /// DIR/shards/.
    pub fn shards(&self) -> PathBuf {
        self.dir.join(SHARDS)
    }

    /// Shard `k`'s run directory.
    pub fn shard(&self, k: u32) -> PathBuf {
        self.shards().join(k.to_string())
    }

    /// Whether DIR is a submission (it has the shards' folder).
    pub fn is_submission(&self) -> bool {
        self.shards().is_dir()
    }

    /// DIR/slurm/config.toml: the resolved config every shard runs.
    pub fn config_path(&self) -> PathBuf {
        self.slurm_file(super::names::CONFIG)
    }

    /// Writes DIR/slurm/config.toml.
    pub fn write_config(&self, toml: &str) -> Result<()> {
        super::atomic::write(&self.config_path(), toml.as_bytes())
    }

    /// Writes DIR/slurm/jobs.toml.
    pub fn write_jobs(&self, jobs: &Jobs) -> Result<()> {
        let text = toml::to_string(jobs).expect("jobs serialize");
        super::atomic::write(&self.slurm_file(JOBS), text.as_bytes())
    }

    /// Reads DIR/slurm/jobs.toml.
    pub fn jobs(&self) -> Result<Jobs> {
        let path = self.slurm_file(JOBS);
        let text = std::fs::read_to_string(&path).map_err(|source| Error::Read { path: path.clone(), source })?;
        toml::from_str(&text).map_err(|e| {
            RunDirError::Parse { path: path.clone(), format: "Slurm jobs file", message: e.message().to_string() }
                .into()
        })
    }
}
