//! A shard's record in its run directory (shard.toml): which part K of N of its config's
//! batch the run is. The assignment of worlds to shards is `experiment::shard`'s.

use crate::error::{Error, Result, RunDirError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Part `index` of `count` (0 ≤ index < count).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Writes the shard's record at `path`.
    pub(super) fn write(&self, path: &Path) -> Result<()> {
        let text = format!(
            "# This run is shard {self} of its config's batch: the worlds i (in the batch's order) with\n# i mod {} = {}. `cumulearn merge` joins the {} shards.\n{}",
            self.count,
            self.index,
            self.count,
            toml::to_string(self).expect("shard serializes")
        );
        super::atomic::write(path, text.as_bytes())
    }

    /// Reads the record at `path`; `None` where there is none (the run is not a shard).
    pub(super) fn read(path: &Path) -> Result<Option<Shard>> {
        let path = path.to_path_buf();
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(Error::Read { path, source }),
        };
        let shard: Shard = toml::from_str(&text).map_err(|e| RunDirError::Parse {
            path: path.clone(),
            format: "shard file",
            message: e.message().to_string(),
        })?;
        if shard.count == 0 || shard.index >= shard.count {
            return Err(RunDirError::Parse {
                path,
                format: "shard file",
                message: format!("index {} is not below count {}", shard.index, shard.count),
            }
            .into());
        }
        Ok(Some(shard))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_its_file_and_refuses_an_index_past_the_count() {
        let dir = tempfile::tempdir().unwrap();
        let run = super::super::RunDir::create(dir.path(), false).unwrap();
        assert_eq!(run.shard().unwrap(), None);
        let s = Shard { index: 1, count: 3 };
        run.write_shard(&s).unwrap();
        assert_eq!(run.shard().unwrap(), Some(s));
        std::fs::write(dir.path().join("shard.toml"), "index = 3\ncount = 3\n").unwrap();
        let e = run.shard().unwrap_err().to_string();
        assert!(e.contains("shard.toml") && e.contains("index 3 is not below count 3"), "{e}");
    }
}
