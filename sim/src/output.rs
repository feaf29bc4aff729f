//! Writing a run's output folder so that it is never half-written: after any failure or
//! interruption the folder holds exactly its old contents, after success the complete new
//! set (plus the old files of other names, untouched).
//!
//! The scheme ([`Staging`]):
//!
//! 1. Everything is written into a hidden staging folder beside the destination,
//!    `.NAME.pvfc-PID.new` (same parent, so the same file system): the streamed CSV during
//!    the run, the figures and the summary after it.
//! 2. [`Staging::commit`] first checks that the old folder could be removed once replaced
//!    (write access to it and to every folder below it; also checked when the staging
//!    folder is created, so that a run is not wasted on it): a destination that cannot be
//!    replaced fails here, unchanged. It then completes the staging folder with the
//!    destination's entries whose names are not being replaced, at every level (a folder
//!    both have, such as `scenarios/`, keeps the old one's other entries): hard links for
//!    files (no data copied; the old folder's names still point at the same data), copies
//!    for anything else (folders, symlinks), and gives it and every folder below it the
//!    old one's mode. The destination is not touched by this.
//! 3. It then swaps the two folders in one step: `renameat2(RENAME_EXCHANGE)` on Linux,
//!    atomic on the file systems that have it (ext4, xfs, btrfs, tmpfs). Where the exchange
//!    is not available, two renames (old aside as `.NAME.pvfc-PID.old`, new into place) with
//!    the old folder renamed back if the second fails; only a crash between those two
//!    renames can leave the destination missing (the old folder then sits beside it). A
//!    destination that does not exist yet is a single rename either way.
//! 4. The old folder, now at the staging name, is removed. Should that still fail (a file
//!    made immutable, a permission changed since step 2), the new set is in place and the
//!    commit succeeds, reporting the leftover ([`Committed::leftover`]).
//!
//! The destination is replaced by a new folder of the same name (a new inode): a shell whose
//! current folder is the destination stays in the removed old one until it changes folder
//! (`cd .` reaches the new one); the current folder itself, or a folder containing it, is
//! refused as a destination ([`check_destination`]). A symbolic link to a folder is
//! followed: the folder it points to is replaced, the link stays.
//!
//! A run killed outright (SIGKILL, a crash) leaves its staging folder behind; the next
//! [`Staging::new`] for the same destination removes those whose process is gone
//! ([`Staging::stale`] lists them).
//!
//! A `Staging` that is dropped without a commit (an error, an early return, a panic)
//! removes its folder, and the destination's parent folders it created (a run into
//! `new/deep/out` that fails leaves no `new/`). Its errors name the destination as the
//! caller gave it first, `DEST: REASON` (a file: `DEST: cannot write NAME: REASON`), never
//! the staging folder; the caller adds the option or argument that named it.
//!
//! Signals are not handled here: the program turns SIGINT, SIGTERM and SIGHUP into a flag
//! that stops the run ([`crate::simulator::Recording::stop`]), so the staging folder is
//! removed by the same drop on the way out.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// Files to write: `(name inside the folder, contents)`.
pub type Files = Vec<(String, Vec<u8>)>;

/// Checks that `out` can be an output folder: its last part is a folder name (not `/`, `.`
/// or `..`), it is a folder (or a symbolic link to one, which is followed) or does not
/// exist, no existing ancestor is a file, and it is not the current folder or one of its
/// ancestors (the output folder is replaced as a whole, so the current folder would be
/// removed from under the shell). Returns the message otherwise, `PATH: ...` without the
/// name of any option (the caller adds one, e.g. `--out `).
pub fn check_destination(out: &Path) -> Result<(), String> {
    let shown = out.display();
    if let (Ok(dest), Ok(cwd)) = (fs::canonicalize(out), std::env::current_dir())
        && let Ok(cwd) = fs::canonicalize(cwd)
        && cwd.starts_with(&dest)
    {
        return Err(format!(
            "{shown}: is the current folder or contains it; the output folder is replaced \
             as a whole, so name a folder inside it (e.g. out) or run from elsewhere"
        ));
    }
    if out.file_name().is_none() {
        return Err(format!(
            "{shown}: ends in `..`, so it names no folder of its own; give the output \
             folder's name, e.g. out"
        ));
    }
    if let Ok(m) = fs::symlink_metadata(out)
        && m.file_type().is_symlink()
        && fs::metadata(out).is_err()
    {
        let target = fs::read_link(out).unwrap_or_default();
        return Err(format!(
            "{shown}: is a symbolic link to {}, which does not exist",
            target.display()
        ));
    }
    for p in out.ancestors() {
        if p.as_os_str().is_empty() {
            continue;
        }
        match fs::metadata(p) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) if p == out => {
                return Err(format!("{shown}: exists and is not a folder"));
            }
            Ok(_) => {
                return Err(format!("{shown}: {} is not a folder", p.display()));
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
    /// The destination, absolute, a symbolic link to a folder resolved to that folder.
    dest: PathBuf,
    /// The destination as the caller gave it, for messages.
    shown: PathBuf,
    dir: PathBuf,
    stale: Vec<PathBuf>,
    /// The outermost of the destination's parent folders that [`Staging::new`] created
    /// (they did not exist), removed with the staging folder when the set is never
    /// committed, so that a failed run leaves no empty folders behind either.
    created: Option<PathBuf>,
    done: bool,
}

/// What [`Staging::commit_report`] did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Committed {
    /// Files written by this run.
    pub written: usize,
    /// The old folder, when it could not be removed after the new set took its place
    /// (the new set is complete; the leftover is removed by a later run once this process
    /// has ended, see [`Staging::new`]): one line naming `--out`, where the old contents
    /// are and why they stayed.
    pub leftover: Option<String>,
}

/// `.NAME.pvfc-` and `.SUFFIX`, the parts around the process id of a hidden name beside
/// `dest`.
fn hidden_parts(dest: &Path, suffix: &str) -> io::Result<(String, String)> {
    let name = dest.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{}: not a folder name", dest.display()),
        )
    })?;
    Ok((
        format!(".{}.pvfc-", name.to_string_lossy()),
        format!(".{suffix}"),
    ))
}

/// `.NAME.pvfc-PID.SUFFIX` beside `dest`.
fn beside(dest: &Path, suffix: &str) -> io::Result<PathBuf> {
    let (head, tail) = hidden_parts(dest, suffix)?;
    Ok(dest.with_file_name(format!("{head}{}{tail}", std::process::id())))
}

/// Whether process `pid` is running. Where this cannot be told (no `/proc`), every process
/// counts as running, so that no staging folder is ever removed from under a live run.
fn alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") && Path::new("/proc/self").exists() {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

/// Removes the staging folders of `dest` (`.NAME.pvfc-PID.new`, exactly) whose process is
/// no longer running: left by a run killed outright (SIGKILL, a crash, a power cut), which
/// had no chance to remove its own. Returns those removed; one that cannot be removed is
/// left (it holds nothing of the destination's).
fn remove_stale(dest: &Path) -> io::Result<Vec<PathBuf>> {
    let (head, tail) = hidden_parts(dest, "new")?;
    let Some(parent) = dest.parent() else {
        return Ok(Vec::new());
    };
    let Ok(entries) = fs::read_dir(parent) else {
        return Ok(Vec::new());
    };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(head.as_str()))
            .and_then(|n| n.strip_suffix(tail.as_str()))
            .filter(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|n| n.parse::<u32>().ok())
        else {
            continue;
        };
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        if is_dir
            && (pid == std::process::id() || !alive(pid))
            && fs::remove_dir_all(entry.path()).is_ok()
        {
            removed.push(entry.path());
        }
    }
    removed.sort();
    Ok(removed)
}

/// Checks that this process may remove every entry of folder `dir` and of the folders
/// below it, as the commit does with the old folder once the new one has taken its place:
/// checked before the swap, so that an unwritable destination (e.g. mode 555) fails with
/// the old folder untouched instead of after it was replaced.
fn check_removable(dir: &Path) -> io::Result<()> {
    writable_folder(dir)?;
    for entry in fs::read_dir(dir).map_err(|e| context(dir, e))? {
        let entry = entry.map_err(|e| context(dir, e))?;
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            check_removable(&entry.path())?;
        }
    }
    Ok(())
}

#[cfg(target_os = "linux")]
fn writable_folder(dir: &Path) -> io::Result<()> {
    use rustix::fs::{Access, access};
    access(dir, Access::WRITE_OK | Access::EXEC_OK).map_err(|e| context(dir, e.into()))
}

#[cfg(not(target_os = "linux"))]
fn writable_folder(dir: &Path) -> io::Result<()> {
    if fs::metadata(dir)
        .map_err(|e| context(dir, e))?
        .permissions()
        .readonly()
    {
        return Err(context(
            dir,
            io::Error::from(io::ErrorKind::PermissionDenied),
        ));
    }
    Ok(())
}

fn context(path: &Path, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

impl Staging {
    /// Creates the staging folder for `dest` (and `dest`'s parent folders if missing),
    /// after removing stale staging folders of `dest` ([`Staging::stale`]). Fails, with
    /// nothing changed, when an existing `dest` could not be replaced (this process may
    /// not remove an entry of it or of a folder below it), so that a run does not go to
    /// waste on it.
    pub fn new(dest: &Path) -> io::Result<Self> {
        let shown = dest.to_path_buf();
        let mut dest = std::path::absolute(dest).map_err(|e| context(&shown, e))?;
        if fs::symlink_metadata(&dest).is_ok_and(|m| m.file_type().is_symlink()) {
            // A link to a folder: the folder is the destination, the link stays.
            dest = fs::canonicalize(&dest).map_err(|e| context(&shown, e))?;
        }
        let created = dest.parent().and_then(outermost_missing);
        if let Some(parent) = dest.parent() {
            fs::create_dir_all(parent).map_err(|e| {
                let what = format!("cannot create its folder {}: {e}", parent.display());
                io::Error::new(e.kind(), format!("{}: {what}", shown.display()))
            })?;
        }
        // From here on a failure removes what was created (the drop of `staging`).
        let mut staging = Self {
            dest,
            shown,
            dir: PathBuf::new(),
            stale: Vec::new(),
            created,
            done: false,
        };
        staging.prepare()?;
        Ok(staging)
    }

    /// The rest of [`Staging::new`] once the destination's parent exists: the check that an
    /// existing destination can be replaced, the stale folders' removal and the staging
    /// folder itself.
    fn prepare(&mut self) -> io::Result<()> {
        let (dest, shown) = (&self.dest, &self.shown);
        if fs::metadata(dest).is_ok_and(|m| m.is_dir()) {
            check_removable(dest).map_err(|e| cannot_replace(shown, e))?;
        }
        self.stale = remove_stale(dest).map_err(|e| context(shown, e))?;
        let dir = beside(dest, "new").map_err(|e| context(shown, e))?;
        fs::create_dir(&dir).map_err(|e| {
            let what = format!("cannot create a folder beside it to stage the output in: {e}");
            io::Error::new(e.kind(), format!("{}: {what}", shown.display()))
        })?;
        self.dir = dir;
        Ok(())
    }

    /// Stale staging folders of this destination that [`Staging::new`] removed: left by
    /// runs that were killed outright and whose process is gone.
    pub fn stale(&self) -> &[PathBuf] {
        &self.stale
    }

    /// Path of a file inside the staging folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Path of a file as it will be named in the destination, for messages.
    pub fn shown(&self, name: &str) -> PathBuf {
        self.shown.join(name)
    }

    /// The error of output file `name` that could not be written: `DEST: cannot write
    /// NAME: REASON`, the destination as the caller gave it first, as in every error of
    /// the staging (the caller adds the option that named it, e.g. `--out `).
    pub fn file_error(&self, name: &str, e: impl core::fmt::Display) -> String {
        format!("{}: cannot write {name}: {e}", self.shown.display())
    }

    /// [`Staging::file_error`] as an I/O error of the same kind.
    fn io_file_error(&self, name: &str, e: io::Error) -> io::Error {
        io::Error::new(e.kind(), self.file_error(name, &e))
    }

    /// Writes one file into the staging folder; a `name` with folders (`scenarios/a.toml`)
    /// creates them.
    pub fn write(&self, name: &str, data: &[u8]) -> io::Result<()> {
        let path = self.path(name);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(|e| self.io_file_error(name, e))?;
        }
        fs::write(path, data).map_err(|e| self.io_file_error(name, e))
    }

    /// Writes several files into the staging folder.
    pub fn write_all(&self, files: &Files) -> io::Result<()> {
        files.iter().try_for_each(|(n, d)| self.write(n, d))
    }

    /// Moves the staged set into place (see the module documentation). Returns the number
    /// of files written by this run.
    pub fn commit(self) -> io::Result<usize> {
        self.commit_report().map(|c| c.written)
    }

    /// [`Staging::commit`], also reporting an old folder that could not be removed.
    pub fn commit_report(mut self) -> io::Result<Committed> {
        let shown = self.shown.clone();
        let mut written = 0;
        for entry in fs::read_dir(&self.dir).map_err(|e| context(&shown, e))? {
            let name = entry.map_err(|e| context(&shown, e))?.file_name();
            written += sync_tree(&self.dir.join(&name))
                .map_err(|e| self.io_file_error(&name.to_string_lossy(), e))?;
        }
        let mut leftover = None;
        match fs::symlink_metadata(&self.dest) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                fs::rename(&self.dir, &self.dest).map_err(|e| context(&shown, e))?;
            }
            Err(e) => return Err(context(&shown, e)),
            Ok(m) if !m.is_dir() => {
                return Err(io::Error::new(
                    io::ErrorKind::AlreadyExists,
                    format!("{}: exists and is not a folder", shown.display()),
                ));
            }
            Ok(m) => {
                // Everything that can fail comes before the swap, which is the one step that
                // changes the destination; after it only the old folder's removal is left.
                check_removable(&self.dest).map_err(|e| cannot_replace(&shown, e))?;
                complete(&self.dest, &self.dir).map_err(|e| {
                    let what = format!("cannot keep its files of other names: {e}");
                    io::Error::new(e.kind(), format!("{}: {what}", shown.display()))
                })?;
                // The new folder keeps the old one's mode (who may read it).
                fs::set_permissions(&self.dir, m.permissions()).map_err(|e| context(&shown, e))?;
                swap(&self.dir, &self.dest).map_err(|e| context(&shown, e))?;
                self.done = true;
                // The staging name now holds the old folder.
                if let Err(e) = fs::remove_dir_all(&self.dir) {
                    leftover = Some(format!(
                        "--out {}: the new output is in place but its old contents, moved to \
                         {}, could not be removed (a later run removes them): {e}",
                        shown.display(),
                        self.dir.display()
                    ));
                }
            }
        }
        self.done = true;
        Ok(Committed { written, leftover })
    }
}

/// Flushes a staged file, or a staged folder's files and then the folder, to the disk.
/// Returns the number of files.
fn sync_tree(path: &Path) -> io::Result<usize> {
    let mut files = 1;
    if fs::symlink_metadata(path)?.is_dir() {
        files = 0;
        for e in fs::read_dir(path)? {
            files += sync_tree(&e?.path())?;
        }
    }
    fs::File::open(path).and_then(|f| f.sync_all())?;
    Ok(files)
}

/// The error of a destination whose old contents this process could not remove.
fn cannot_replace(shown: &Path, e: io::Error) -> io::Error {
    io::Error::new(
        e.kind(),
        format!(
            "{}: cannot replace the folder, it is left unchanged: {e}",
            shown.display()
        ),
    )
}

impl Drop for Staging {
    fn drop(&mut self) {
        if self.done {
            return;
        }
        if !self.dir.as_os_str().is_empty() {
            let _ = fs::remove_dir_all(&self.dir);
        }
        // The parent folders this staging created, innermost first, each only if empty (a
        // concurrent run may have put something there meanwhile).
        if let (Some(top), Some(parent)) = (&self.created, self.dest.parent()) {
            for folder in parent.ancestors() {
                if fs::remove_dir(folder).is_err() || folder == top.as_path() {
                    break;
                }
            }
        }
    }
}

/// The outermost folder of `path` and its ancestors that does not exist (what
/// `create_dir_all(path)` would create first), `None` when `path` exists.
fn outermost_missing(path: &Path) -> Option<PathBuf> {
    path.ancestors()
        .take_while(|p| !p.as_os_str().is_empty() && fs::symlink_metadata(p).is_err())
        .last()
        .map(Path::to_path_buf)
}

/// Completes staged folder `new` with the entries of old folder `old` that it does not
/// have, at every level: where both have a folder of one name (`scenarios/`), the old one's
/// other entries are carried into the new one, so a run that writes some files there does
/// not remove a user's other files beside them. An old entry whose name the new set uses
/// otherwise (a file where there was a folder, or the reverse) is replaced.
fn complete(old: &Path, new: &Path) -> io::Result<()> {
    for entry in fs::read_dir(old).map_err(|e| context(old, e))? {
        let entry = entry.map_err(|e| context(old, e))?;
        let target = new.join(entry.file_name());
        match fs::symlink_metadata(&target) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => carry_over(&entry.path(), &target)?,
            Err(e) => return Err(context(&target, e)),
            Ok(staged) => {
                let was = entry.file_type().map_err(|e| context(&entry.path(), e))?;
                if staged.is_dir() && was.is_dir() {
                    complete(&entry.path(), &target)?;
                    keep_mode(&entry.path(), &target)?;
                }
            }
        }
    }
    Ok(())
}

/// Gives staged folder `new` the mode of old folder `old`, once `new` is complete (a mode
/// without write access would stop its filling): a folder made anew would otherwise have
/// the default mode, and a user's private folder in the output would become readable by
/// all.
fn keep_mode(old: &Path, new: &Path) -> io::Result<()> {
    let m = fs::symlink_metadata(old).map_err(|e| context(old, e))?;
    fs::set_permissions(new, m.permissions()).map_err(|e| context(new, e))
}

/// Puts an old entry into the new folder without touching the old one: a hard link for a
/// file, a copy of the link for a symlink, a recursive carry-over for a folder (with its
/// mode, [`keep_mode`]).
fn carry_over(from: &Path, to: &Path) -> io::Result<()> {
    let m = fs::symlink_metadata(from)?;
    let result = if m.is_dir() {
        fs::create_dir(to).and_then(|()| {
            for e in fs::read_dir(from)? {
                let e = e?;
                carry_over(&e.path(), &to.join(e.file_name()))?;
            }
            keep_mode(from, to)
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
/// was `dest`. On an error both are as they were (the caller names the destination).
fn swap(staged: &Path, dest: &Path) -> io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        match renameat_with(CWD, staged, CWD, dest, RenameFlags::EXCHANGE) {
            Ok(()) => return Ok(()),
            Err(e) if e == rustix::io::Errno::INVAL || e == rustix::io::Errno::NOSYS => {}
            Err(e) => return Err(e.into()),
        }
    }
    let old = beside(dest, "old")?;
    fs::rename(dest, &old)?;
    if let Err(e) = fs::rename(staged, dest) {
        let _ = fs::rename(&old, dest);
        return Err(e);
    }
    fs::rename(&old, staged)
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
    fn names_with_folders_are_staged_and_keep_the_old_folders_other_files() {
        let root = scratch("nested");
        let out = root.join("out");
        fs::create_dir_all(out.join("scenarios/notes")).unwrap();
        fs::write(out.join("scenarios/old.toml"), "old").unwrap();
        fs::write(out.join("scenarios/a.toml"), "old a").unwrap();
        fs::write(out.join("scenarios/notes/n.md"), "n").unwrap();
        // A folder where the new set has a file is replaced by the file.
        fs::create_dir_all(out.join("summary.json")).unwrap();
        let s = Staging::new(&out).unwrap();
        s.write("provenance.json", b"{}").unwrap();
        s.write("summary.json", b"{}").unwrap();
        s.write("scenarios/a.toml", b"a").unwrap();
        s.write("scenarios/b.toml", b"b").unwrap();
        // Files are counted, not the folder that holds two of them.
        assert_eq!(s.commit().unwrap(), 4);
        // A user's files beside the copies are kept (a user's own scenarios folder).
        assert_eq!(
            listing(&out.join("scenarios")),
            [
                ("a.toml".into(), "a".into()),
                ("b.toml".into(), "b".into()),
                ("notes".into(), "<dir>".into()),
                ("old.toml".into(), "old".into())
            ]
        );
        assert_eq!(
            fs::read_to_string(out.join("scenarios/notes/n.md")).unwrap(),
            "n"
        );
        assert!(out.join("summary.json").is_file());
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
        let e = s.write("summary.json", b"{}").unwrap_err().to_string();
        // Named by the destination as given, then the file.
        let head = format!("{}: cannot write summary.json: ", out.display());
        assert!(e.starts_with(&head), "{e}");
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
    fn folders_made_for_a_set_that_is_never_committed_are_removed() {
        let root = scratch("parents");
        let out = root.join("made/for/it/out");
        let s = Staging::new(&out).unwrap();
        assert!(root.join("made/for/it").is_dir());
        drop(s);
        assert_eq!(listing(&root), [], "the folders it made are gone");
        // Folders that were there stay, and so does one given something meanwhile.
        fs::create_dir_all(root.join("kept")).unwrap();
        let s = Staging::new(&root.join("kept/new/out")).unwrap();
        fs::write(root.join("kept/new/mine.txt"), "mine").unwrap();
        drop(s);
        assert_eq!(
            listing(&root.join("kept/new")),
            [("mine.txt".into(), "mine".into())]
        );
        // A committed set keeps them.
        let s = Staging::new(&root.join("made/out")).unwrap();
        s.write("a.txt", b"a").unwrap();
        s.commit().unwrap();
        assert!(root.join("made/out/a.txt").is_file());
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
