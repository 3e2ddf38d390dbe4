//! The output folder of an export. Everything is written into a hidden sibling folder and
//! moved into place at the end, so a failed export leaves nothing half-written, and an
//! existing folder is replaced only with `force` and only when it is a dataset itself
//! (`--force` on the wrong folder must not delete someone's files).

use std::path::{Path, PathBuf};

use crate::error::{DatasetError, Result, io};

/// A folder being written aside from its destination.
pub(crate) struct Staged {
    pub dir: PathBuf,
    dest: PathBuf,
    done: bool,
}

fn is_dataset(dir: &Path) -> bool {
    dir.join(crate::mantis_format::MANIFEST_FILE).is_file() || dir.join("meta/info.json").is_file()
}

/// Checks `dest` and creates the staging folder beside it; nothing is written to `dest`.
pub(crate) fn stage(dest: &Path, force: bool) -> Result<Staged> {
    let bad = |message: String| DatasetError::BadTarget {
        path: dest.to_path_buf(),
        message,
    };
    let Some(name) = dest.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return Err(bad("not a folder name".into()));
    };
    let parent = match dest.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !parent.is_dir() {
        return Err(bad(format!(
            "the folder {} does not exist",
            parent.display()
        )));
    }
    if dest.exists() {
        if !dest.is_dir() {
            return Err(bad("exists and is not a folder".into()));
        }
        let empty = std::fs::read_dir(dest).map_err(io(dest))?.next().is_none();
        if !empty && !force {
            return Err(DatasetError::Exists {
                path: dest.to_path_buf(),
            });
        }
        if !empty && !is_dataset(dest) {
            return Err(DatasetError::NotADataset {
                path: dest.to_path_buf(),
            });
        }
    }
    let dir = parent.join(format!(".{name}.partial-{}", std::process::id()));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
    }
    std::fs::create_dir(&dir).map_err(io(&dir))?;
    Ok(Staged {
        dir,
        dest: dest.to_path_buf(),
        done: false,
    })
}

impl Staged {
    /// Creates `rel`'s parent folders inside the staging folder; returns the full path.
    pub fn file(&self, rel: &str) -> Result<PathBuf> {
        let path = self.dir.join(rel);
        if let Some(p) = path.parent() {
            std::fs::create_dir_all(p).map_err(io(p))?;
        }
        Ok(path)
    }

    /// Moves the staged folder to its destination (replacing what `stage` allowed).
    pub fn finish(mut self) -> Result<PathBuf> {
        let old = self.dir.with_file_name(format!(
            ".{}.old-{}",
            self.dest.file_name().unwrap_or_default().to_string_lossy(),
            std::process::id()
        ));
        let replaced = self.dest.exists();
        if replaced {
            std::fs::rename(&self.dest, &old).map_err(io(&self.dest))?;
        }
        if let Err(e) = std::fs::rename(&self.dir, &self.dest) {
            if replaced {
                let _ = std::fs::rename(&old, &self.dest);
            }
            return Err(io(&self.dest)(e));
        }
        self.done = true;
        if replaced {
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        Ok(self.dest.clone())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
