//! Writing a run's output folder so that it is never half-written: after any failure or
//! interruption the folder holds exactly its old contents, after success the complete new
//! set (plus the old files of other names, untouched).
//!
//! The scheme ([`Staging`]):
//!
//! 1. Everything is written into a hidden staging folder beside the destination,
//!    `.NAME.pvfc-PID.new` (same parent, so the same file system): the streamed CSV during
//!    the run, the figures and the summary after it.
//! 2. [`Staging::commit`] completes the staging folder with the destination's entries whose
//!    names are not being replaced: hard links for files (no data copied; the old folder's
//!    names still point at the same data), copies for anything else (folders, symlinks).
//!    The destination is not touched by this.
//! 3. It then swaps the two folders in one step: `renameat2(RENAME_EXCHANGE)` on Linux,
//!    atomic on the file systems that have it (ext4, xfs, btrfs, tmpfs). Where the exchange
//!    is not available, two renames (old aside as `.NAME.pvfc-PID.old`, new into place) with
//!    the old folder renamed back if the second fails; only a crash between those two
//!    renames can leave the destination missing (the old folder then sits beside it). A
//!    destination that does not exist yet is a single rename either way.
//! 4. The old folder, now at the staging name, is removed.
//!
//! The destination is replaced by a new folder of the same name (a new inode): a shell whose
//! current folder is the destination stays in the removed old one until it changes folder
//! (`cd .` reaches the new one).
//!
//! A `Staging` that is dropped without a commit (an error, an early return, a panic)
//! removes its folder. Signals are not handled here: the program turns SIGINT and SIGTERM
//! into a flag that stops the run ([`crate::simulator::Recording::stop`]), so the staging
//! folder is removed by the same drop on the way out.

use std::collections::HashSet;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// Files to write: `(name inside the folder, contents)`.
pub type Files = Vec<(String, Vec<u8>)>;

/// Checks that `out` can be an output folder: it is a folder or does not exist, and no
/// existing ancestor is a file. Returns the message otherwise, `PATH: ...` without the
/// name of any option (the caller adds one, e.g. `--out `).
pub fn check_destination(out: &Path) -> Result<(), String> {
    for p in out.ancestors() {
        if p.as_os_str().is_empty() {
            continue;
        }
        match fs::metadata(p) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) if p == out => {
                return Err(format!("{}: exists and is not a folder", out.display()));
            }
            Ok(_) => {
                return Err(format!(
                    "{}: {} is not a folder",
                    out.display(),
                    p.display()
                ));
            }
            Err(_) => continue,
        }
    }
    Ok(())
}

/// A hidden folder beside the destination that becomes the destination on
/// [`Staging::commit`], and is removed if it never does.
#[derive(Debug)]
pub struct Staging {
    dest: PathBuf,
    dir: PathBuf,
    done: bool,
}

/// `.NAME.pvfc-PID.SUFFIX` beside `dest`.
fn beside(dest: &Path, suffix: &str) -> io::Result<PathBuf> {
    let name = dest.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{}: not a folder name", dest.display()),
        )
    })?;
    let hidden = format!(
        ".{}.pvfc-{}.{suffix}",
        name.to_string_lossy(),
        std::process::id()
    );
    Ok(dest.with_file_name(hidden))
}

fn context(path: &Path, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

impl Staging {
    /// Creates the staging folder for `dest` (and `dest`'s parent folders if missing).
    pub fn new(dest: &Path) -> io::Result<Self> {
        let dest = std::path::absolute(dest)?;
        if let Some(parent) = dest.parent() {
            fs::create_dir_all(parent).map_err(|e| context(parent, e))?;
        }
        let dir = beside(&dest, "new")?;
        if dir.exists() {
            // Left by a process with this id that was killed outright (SIGKILL).
            fs::remove_dir_all(&dir).map_err(|e| context(&dir, e))?;
        }
        fs::create_dir(&dir).map_err(|e| context(&dir, e))?;
        Ok(Self {
            dest,
            dir,
            done: false,
        })
    }

    /// Path of a file inside the staging folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Writes one file into the staging folder.
    pub fn write(&self, name: &str, data: &[u8]) -> io::Result<()> {
        let p = self.path(name);
        fs::write(&p, data).map_err(|e| context(&p, e))
    }

    /// Writes several files into the staging folder.
    pub fn write_all(&self, files: &Files) -> io::Result<()> {
        files.iter().try_for_each(|(n, d)| self.write(n, d))
    }

    /// Moves the staged set into place (see the module documentation). Returns the number
    /// of files written by this run.
    pub fn commit(mut self) -> io::Result<usize> {
        let new: HashSet<_> = fs::read_dir(&self.dir)
            .map_err(|e| context(&self.dir, e))?
            .map(|e| e.map(|e| e.file_name()))
            .collect::<io::Result<_>>()?;
        for f in fs::read_dir(&self.dir)? {
            fs::File::open(f?.path())?.sync_all()?;
        }
        match fs::symlink_metadata(&self.dest) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                fs::rename(&self.dir, &self.dest).map_err(|e| context(&self.dest, e))?;
            }
            Err(e) => return Err(context(&self.dest, e)),
            Ok(m) if !m.is_dir() => {
                return Err(io::Error::new(
                    io::ErrorKind::AlreadyExists,
                    format!("{}: exists and is not a folder", self.dest.display()),
                ));
            }
            Ok(_) => {
                for entry in fs::read_dir(&self.dest).map_err(|e| context(&self.dest, e))? {
                    let entry = entry?;
                    if !new.contains(&entry.file_name()) {
                        carry_over(&entry.path(), &self.dir.join(entry.file_name()))?;
                    }
                }
                swap(&self.dir, &self.dest)?;
                // The staging name now holds the old folder.
                fs::remove_dir_all(&self.dir).map_err(|e| context(&self.dir, e))?;
            }
        }
        self.done = true;
        Ok(new.len())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_dir_all(&self.dir);
        }
    }
}

/// Puts an old entry into the new folder without touching the old one: a hard link for a
/// file, a copy of the link for a symlink, a recursive carry-over for a folder.
fn carry_over(from: &Path, to: &Path) -> io::Result<()> {
    let m = fs::symlink_metadata(from)?;
    let result = if m.is_dir() {
        fs::create_dir(to).and_then(|()| {
            for e in fs::read_dir(from)? {
                let e = e?;
                carry_over(&e.path(), &to.join(e.file_name()))?;
            }
            Ok(())
        })
    } else if m.file_type().is_symlink() {
        copy_symlink(from, to)
    } else {
        fs::hard_link(from, to).or_else(|_| fs::copy(from, to).map(|_| ()))
    };
    result.map_err(|e| context(from, e))
}

#[cfg(unix)]
fn copy_symlink(from: &Path, to: &Path) -> io::Result<()> {
    std::os::unix::fs::symlink(fs::read_link(from)?, to)
}

#[cfg(not(unix))]
fn copy_symlink(from: &Path, to: &Path) -> io::Result<()> {
    fs::copy(from, to).map(|_| ())
}

/// Exchanges two folders' names: afterwards `dest` holds what was `staged` and `staged` what
/// was `dest`.
fn swap(staged: &Path, dest: &Path) -> io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        match renameat_with(CWD, staged, CWD, dest, RenameFlags::EXCHANGE) {
            Ok(()) => return Ok(()),
            Err(e) if e == rustix::io::Errno::INVAL || e == rustix::io::Errno::NOSYS => {}
            Err(e) => return Err(context(dest, e.into())),
        }
    }
    let old = beside(dest, "old")?;
    fs::rename(dest, &old).map_err(|e| context(dest, e))?;
    if let Err(e) = fs::rename(staged, dest) {
        let _ = fs::rename(&old, dest);
        return Err(context(dest, e));
    }
    fs::rename(&old, staged).map_err(|e| context(&old, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pvfc-output-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn listing(dir: &Path) -> Vec<(String, String)> {
        let mut v: Vec<(String, String)> = fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                let body = fs::read_to_string(e.path()).unwrap_or_else(|_| "<dir>".into());
                (e.file_name().to_string_lossy().into_owned(), body)
            })
            .collect();
        v.sort();
        v
    }

    #[test]
    fn commit_replaces_named_files_and_keeps_the_others() {
        let root = scratch("commit");
        let out = root.join("out");
        let s = Staging::new(&out).unwrap();
        s.write("a.txt", b"one").unwrap();
        s.write("b.txt", b"one").unwrap();
        assert_eq!(s.commit().unwrap(), 2);
        fs::create_dir(out.join("sub")).unwrap();
        fs::write(out.join("sub/c.txt"), "mine").unwrap();
        let s = Staging::new(&out).unwrap();
        s.write("a.txt", b"two").unwrap();
        s.commit().unwrap();
        assert_eq!(
            listing(&out),
            [
                ("a.txt".into(), "two".into()),
                ("b.txt".into(), "one".into()),
                ("sub".into(), "<dir>".into())
            ]
        );
        assert_eq!(fs::read_to_string(out.join("sub/c.txt")).unwrap(), "mine");
        // Nothing is left beside the folder.
        assert_eq!(listing(&root).len(), 1);
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn an_uncommitted_or_failed_set_leaves_the_old_contents() {
        let root = scratch("abort");
        let out = root.join("out");
        fs::create_dir(&out).unwrap();
        fs::write(out.join("a.txt"), "old").unwrap();
        {
            let s = Staging::new(&out).unwrap();
            s.write("a.txt", b"new").unwrap();
            // Dropped: an error or an interruption before the commit.
        }
        assert_eq!(listing(&out), [("a.txt".into(), "old".into())]);
        // A name the new set cannot be written under (a folder named like a new file).
        fs::create_dir(out.join("summary.json")).unwrap();
        let s = Staging::new(&out).unwrap();
        s.write("a.txt", b"new").unwrap();
        fs::create_dir(s.path("summary.json")).unwrap();
        assert!(s.write("summary.json", b"{}").is_err());
        drop(s);
        assert_eq!(
            listing(&out),
            [
                ("a.txt".into(), "old".into()),
                ("summary.json".into(), "<dir>".into())
            ]
        );
        assert_eq!(listing(&root).len(), 1, "{:?}", listing(&root));
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn destinations_below_a_file_are_refused() {
        let root = scratch("dest");
        let file = root.join("f");
        fs::write(&file, "x").unwrap();
        assert!(
            check_destination(&file)
                .unwrap_err()
                .contains("not a folder")
        );
        let below = file.join("out");
        let m = check_destination(&below).unwrap_err();
        assert!(m.contains(&file.display().to_string()), "{m}");
        assert!(check_destination(&root.join("new/out")).is_ok());
        fs::remove_dir_all(&root).unwrap();
    }
}
