//! The one way a run's whole files are written: into a temporary file beside the target,
//! synced, renamed over it, and the directory synced, so that a crash leaves the old file or
//! the new one, never part of one, and the new name is on disk before anything relies on it.

use crate::error::{Error, Result, RunDirError};
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// `path` with `.tmp` added: where a file is written before it replaces another.
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    PathBuf::from(tmp)
}

/// Writes `contents` as the whole of `path`.
pub fn write(path: &Path, contents: &[u8]) -> Result<()> {
    write_with(path, |w| w.write_all(contents)).map(|_| ())
}

/// Writes the whole of `path` with what `fill` writes (buffered); returns its size.
pub fn write_with(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<u64> {
    let tmp = tmp_path(path);
    let filled = fs::File::create(&tmp).and_then(|f| {
        let mut w = BufWriter::new(f);
        fill(&mut w)?;
        w.into_inner().map_err(|e| e.into_error())?;
        Ok(())
    });
    if let Err(source) = filled {
        let _ = fs::remove_file(&tmp);
        return Err(Error::Write { path: tmp, source });
    }
    commit(&tmp, path)
}

/// Syncs `tmp` (already written, by a writer that streams there itself) and renames it to
/// `to`, then syncs the directory; returns its size. On an error `tmp` is removed.
pub fn commit(tmp: &Path, to: &Path) -> Result<u64> {
    let synced = fs::File::open(tmp).and_then(|f| {
        f.sync_all()?;
        f.metadata()
    });
    let size =
        synced.map(|m| m.len()).map_err(|source| Error::Write { path: tmp.to_path_buf(), source }).and_then(|size| {
            fs::rename(tmp, to)
                .and_then(|_| sync_dir(to))
                .map(|_| size)
                .map_err(|source| Error::Write { path: to.to_path_buf(), source })
        });
    if size.is_err() {
        let _ = fs::remove_file(tmp);
    }
    size
}

/// Syncs the directory holding `path`, so that a rename into it reaches the disk (Unix;
/// elsewhere a directory cannot be opened as a file).
fn sync_dir(path: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        fs::File::open(dir)?.sync_all()?;
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

/// Refuses an existing file unless `force`.
pub fn check_new_file(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        return Err(RunDirError::OutputExists { path: path.to_path_buf() }.into());
    }
    Ok(())
}

/// Removes a file if it is there.
pub fn remove_file(path: &Path) -> Result<()> {
    match fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::Write { path: path.to_path_buf(), source: e }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_replaces_the_whole_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("summary.json");
        fs::write(&path, b"old and longer").unwrap();
        write(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        assert!(!tmp_path(&path).exists());
    }

    #[test]
    fn a_failed_fill_keeps_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.bin");
        fs::write(&path, b"old").unwrap();
        let failed = write_with(&path, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        });
        assert!(matches!(failed, Err(Error::Write { .. })));
        assert_eq!(fs::read(&path).unwrap(), b"old");
        assert!(!tmp_path(&path).exists());
    }
}
