//! All-or-nothing output: files are written under temporary names in the target folder and renamed
//! into place together at the end. Dropping a [`Staging`] without committing removes its temporary
//! files, so an error (or a panic) part-way leaves the folder as it was.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use super::interrupt;

/// A set of files being written into one folder.
pub struct Staging {
    dir: PathBuf,
    /// (temporary path, final path), in the order written.
    files: Vec<(PathBuf, PathBuf)>,
    committed: bool,
}

/// Checks, before a run, that its output can be written to `dir`: `dir` is a folder (or does not
/// exist yet and its nearest existing ancestor is a folder) in which a file can be created. Creates
/// nothing that stays: a run refused here, or one that fails later, leaves no new folder behind.
pub fn check_output_folder(dir: &Path) -> io::Result<()> {
    let cannot = |why: String| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("cannot write output to {}: {why}", dir.display()),
        )
    };
    // the folder itself, or the nearest ancestor that exists (`a/b/c` with only `a` there: `a`)
    let mut existing = dir;
    while !existing.as_os_str().is_empty() && fs::symlink_metadata(existing).is_err() {
        existing = existing.parent().unwrap_or(Path::new(""));
    }
    let existing = if existing.as_os_str().is_empty() {
        Path::new(".")
    } else {
        existing
    };
    if !fs::metadata(existing).is_ok_and(|m| m.is_dir()) {
        return Err(cannot(format!("{} is not a folder", existing.display())));
    }
    let probe = existing.join(format!(".sinew-write-check-{}", std::process::id()));
    fs::File::create(&probe).map_err(|e| cannot(format!("{}: {e}", existing.display())))?;
    let _ = fs::remove_file(&probe);
    Ok(())
}

impl Staging {
    /// Creates `dir` (and its parents) if needed.
    pub fn new(dir: &Path) -> io::Result<Staging> {
        fs::create_dir_all(dir).map_err(|e| {
            io::Error::new(
                e.kind(),
                format!("cannot create output folder {}: {e}", dir.display()),
            )
        })?;
        Ok(Staging {
            dir: dir.to_path_buf(),
            files: Vec::new(),
            committed: false,
        })
    }

    /// Writes `bytes` to a temporary file that becomes `dir/name` on [`Staging::commit`].
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> io::Result<()> {
        // A hidden name in the same folder: rename() is then atomic (same file system), and a
        // left-over from a killed process is easy to recognise.
        let tmp = self.dir.join(format!(".{name}.tmp-{}", std::process::id()));
        let target = self.dir.join(name);
        // Registered before writing so that a failed write is cleaned up too.
        self.files.push((tmp.clone(), target));
        let mut f = fs::File::create(&tmp).map_err(|e| {
            io::Error::new(e.kind(), format!("cannot write {}: {e}", tmp.display()))
        })?;
        f.write_all(bytes)?;
        f.sync_all()?;
        Ok(())
    }

    /// Renames every staged file into place, unless an interrupt was requested (then nothing is
    /// renamed, the temporaries are removed and an `Interrupted` error is returned).
    pub fn commit(mut self) -> io::Result<()> {
        if interrupt::requested() {
            return Err(io::Error::new(
                io::ErrorKind::Interrupted,
                "interrupted: no output was written",
            ));
        }
        for (tmp, target) in &self.files {
            fs::rename(tmp, target).map_err(|e| {
                io::Error::new(
                    e.kind(),
                    format!("cannot move output into {}: {e}", target.display()),
                )
            })?;
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            for (tmp, _) in &self.files {
                let _ = fs::remove_file(tmp);
            }
        }
    }
}
