//! The run folder: where a learning run keeps everything, written so that a crash loses at most
//! the trial in progress.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// A run folder on disk.
#[derive(Debug, Clone)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// Creates `root` for a new run. A missing or empty folder is fine; a non-empty one is
    /// refused, never written into (continuing a run is [`crate::runs::open_or_continue`]).
    pub fn create(root: &Path) -> Result<Self> {
        if root.exists() {
            if !root.is_dir() {
                return Err(Error::invalid(format!(
                    "{} exists and is not a folder",
                    root.display()
                )));
            }
            let mut entries = fs::read_dir(root).map_err(|e| Error::io(root, e))?;
            if entries.next().is_some() {
                return Err(Error::invalid(format!(
                    "{} is not empty and holds no p2t run: choose a new folder",
                    root.display()
                )));
            }
        }
        fs::create_dir_all(root).map_err(|e| Error::io(root, e))?;
        Ok(RunDir {
            root: root.to_path_buf(),
        })
    }

    /// Opens the folder of an earlier run, which must hold `marker` (its saved configuration).
    pub fn open(root: &Path, marker: &str) -> Result<Self> {
        if !root.is_dir() {
            return Err(Error::invalid(format!(
                "cannot resume {}: no such folder",
                root.display()
            )));
        }
        if !root.join(marker).is_file() {
            return Err(Error::invalid(format!(
                "cannot resume {}: it holds no {marker}, so it is not a p2t run folder",
                root.display()
            )));
        }
        Ok(RunDir {
            root: root.to_path_buf(),
        })
    }

    /// The folder itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// A path inside the folder.
    pub fn join(&self, relative: impl AsRef<Path>) -> PathBuf {
        self.root.join(relative)
    }

    /// Creates a sub-folder (and its parents) if missing.
    pub(crate) fn ensure_dir(&self, relative: impl AsRef<Path>) -> Result<PathBuf> {
        let path = self.join(relative);
        fs::create_dir_all(&path).map_err(|e| Error::io(&path, e))?;
        Ok(path)
    }

    /// Writes a file inside the folder atomically.
    pub fn write(&self, relative: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
        write_atomic(&self.join(relative), bytes)
    }
}

/// Writes `bytes` to `path` so that readers see the old content or the new, never a part: the
/// data go to a temporary file beside it, are flushed to disk, and the file is renamed over
/// `path` (a rename within a folder is atomic on POSIX file systems).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let file_name = path
        .file_name()
        .ok_or_else(|| Error::invalid(format!("{} is not a file path", path.display())))?;
    let mut tmp_name = file_name.to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let mut file = fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    file.write_all(bytes).map_err(|e| Error::io(&tmp, e))?;
    file.sync_all().map_err(|e| Error::io(&tmp, e))?;
    drop(file);
    fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_empty_folder_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("x"), b"1").unwrap();
        let err = RunDir::create(dir.path()).unwrap_err().to_string();
        assert!(err.contains("not empty"), "{err}");
        let empty = tempfile::tempdir().unwrap();
        assert!(RunDir::create(empty.path()).is_ok());
    }
}
