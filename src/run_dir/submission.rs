//! The layout of a Slurm submission's directory, named here and nowhere else: DIR/slurm/
//! holds the resolved config, the two job scripts, their logs and the job ids; DIR/shards/K
//! is shard K's run directory; DIR itself becomes the merged run. `slurm` writes and reads
//! it; `merge` finds the shards in it.

use std::path::{Path, PathBuf};

/// The folder of the scripts, config, logs and job ids.
pub const SLURM: &str = "slurm";
/// The folder of the shards' run directories.
pub const SHARDS: &str = "shards";
/// The job ids (`slurm status` reads them).
pub const JOBS: &str = "jobs.toml";
/// The array job's script and the merge job's.
pub const ARRAY_SCRIPT: &str = "array.sbatch";
pub const MERGE_SCRIPT: &str = "merge.sbatch";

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
}
