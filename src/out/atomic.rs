//! All-or-nothing output: files are written under temporary names in the target folder and renamed
//! into place together at the end. Dropping a [`Staging`] without committing removes its temporary
//! files and the folders it created, so an error, an interrupt (or a panic) part-way leaves the
//! folder as it was. Temporary files left by a process that was killed outright (SIGKILL) are
//! removed by the next run into the same folder ([`remove_stale_temporaries`]).

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use super::interrupt;

/// A set of files being written into one folder.
pub struct Staging {
    dir: PathBuf,
    /// (temporary path, final path), in the order written.
    files: Vec<(PathBuf, PathBuf)>,
    /// The folders [`Staging::new`] created, innermost first.
    created: Vec<PathBuf>,
    committed: bool,
}

/// The name of the temporary file that becomes `name` (`.traces.csv.tmp-<pid>`).
fn temporary_name(name: &str, pid: u32) -> String {
    format!(".{name}.tmp-{pid}")
}

/// The name of the file [`check_output_folder`] creates and removes at once.
fn probe_name(pid: u32) -> String {
    format!(".sinew-write-check-{pid}")
}

/// The process id in `file_name` if it is one of sinew's own temporary names in an output folder
/// (`.<output>.tmp-<pid>` for an output of a run, `.sinew-write-check-<pid>`).
fn temporary_pid(file_name: &str) -> Option<u32> {
    let pid = |digits: &str| {
        let ok = !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit());
        ok.then(|| digits.parse::<u32>().ok()).flatten()
    };
    if let Some(digits) = file_name.strip_prefix(".sinew-write-check-") {
        return pid(digits);
    }
    let rest = file_name.strip_prefix('.')?;
    super::RUN_FILES.iter().find_map(|name| {
        let digits = rest.strip_prefix(name)?.strip_prefix(".tmp-")?;
        pid(digits)
    })
}

/// Whether a process with id `pid` exists (when that cannot be known: yes).
fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        unsafe extern "C" {
            // POSIX kill(2); signal 0 only checks that the process exists
            fn kill(pid: i32, sig: i32) -> i32;
        }
        const EPERM: i32 = 1;
        // pid 0 or one beyond i32 would name a process group, not a process
        let Ok(p) = i32::try_from(pid) else {
            return true;
        };
        if p <= 0 {
            return true;
        }
        // SAFETY: signal 0 sends nothing.
        if unsafe { kill(p, 0) } == 0 {
            return true;
        }
        // EPERM: it exists but belongs to someone else
        io::Error::last_os_error().raw_os_error() == Some(EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// A temporary file modified more recently than this may belong to a run on another machine (a
/// folder shared over NFS, a container's bind mount), whose pid means nothing here: it is left.
const STALE_AFTER: std::time::Duration = std::time::Duration::from_secs(3600);

/// Removes, from the output folder `dir`, the temporary files of sinew runs that were killed
/// before they could clean up: files named as sinew names its temporaries
/// (`.traces.csv.tmp-<pid>`, …, `.sinew-write-check-<pid>`) whose process no longer exists and
/// that have not been modified for [`STALE_AFTER`]. Nothing else is touched. Returns the files
/// removed.
pub fn remove_stale_temporaries(dir: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let Ok(entries) = fs::read_dir(dir) else {
        return removed;
    };
    let own = std::process::id();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temporary_pid) else {
            continue;
        };
        if pid == own || process_alive(pid) || !entry.file_type().is_ok_and(|t| t.is_file()) {
            continue;
        }
        let age = entry
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok());
        if age.is_none_or(|a| a < STALE_AFTER) {
            continue;
        }
        if fs::remove_file(entry.path()).is_ok() {
            removed.push(entry.path());
        }
    }
    removed.sort();
    removed
}

/// The outputs of a run (`names`, such as [`super::RUN_FILES`]) that are already in `dir`.
pub fn existing_outputs<'a>(dir: &Path, names: &[&'a str]) -> Vec<&'a str> {
    (names.iter().copied())
        .filter(|n| fs::symlink_metadata(dir.join(n)).is_ok())
        .collect()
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
    let probe = existing.join(probe_name(std::process::id()));
    fs::File::create(&probe).map_err(|e| cannot(format!("{}: {e}", existing.display())))?;
    let _ = fs::remove_file(&probe);
    Ok(())
}

impl Staging {
    /// Creates `dir` (and its parents) if needed; the folders it creates are removed again if the
    /// files are not committed (and the folders are then empty).
    pub fn new(dir: &Path) -> io::Result<Staging> {
        let mut created = Vec::new();
        let mut missing = dir;
        while !missing.as_os_str().is_empty() && fs::symlink_metadata(missing).is_err() {
            created.push(missing.to_path_buf());
            missing = missing.parent().unwrap_or(Path::new(""));
        }
        fs::create_dir_all(dir).map_err(|e| {
            io::Error::new(
                e.kind(),
                format!("cannot create output folder {}: {e}", dir.display()),
            )
        })?;
        Ok(Staging {
            dir: dir.to_path_buf(),
            files: Vec::new(),
            created,
            committed: false,
        })
    }

    /// Writes `bytes` to a temporary file that becomes `dir/name` on [`Staging::commit`]. Once an
    /// interrupt was requested nothing more is written (an `Interrupted` error).
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> io::Result<()> {
        if interrupt::requested() {
            return Err(interrupted());
        }
        // A hidden name in the same folder: rename() is then atomic (same file system), and a
        // left-over from a killed process is easy to recognise.
        let tmp = self.dir.join(temporary_name(name, std::process::id()));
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
            return Err(interrupted());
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
            // innermost first; remove_dir leaves a folder that is not empty
            for dir in &self.created {
                let _ = fs::remove_dir(dir);
            }
        }
    }
}

/// The error of a write stopped by an interrupt.
pub fn interrupted() -> io::Error {
    io::Error::new(
        io::ErrorKind::Interrupted,
        format!("{}: no output was written", interrupt::what()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recognises_only_its_own_temporary_names() {
        assert_eq!(temporary_pid(".traces.csv.tmp-1234"), Some(1234));
        assert_eq!(temporary_pid(".figure.png.tmp-7"), Some(7));
        assert_eq!(temporary_pid(".sinew-write-check-42"), Some(42));
        for other in [
            "traces.csv.tmp-1234",
            ".traces.csv.tmp-",
            ".traces.csv.tmp-12a",
            ".notes.txt.tmp-1234",
            ".traces.csv.tmp-+12",
            ".traces.csv.tmp-99999999999",
        ] {
            assert_eq!(temporary_pid(other), None, "{other}");
        }
        assert_eq!(temporary_name("traces.csv", 5), ".traces.csv.tmp-5");
        assert_eq!(temporary_pid(&probe_name(9)), Some(9));
    }
}
