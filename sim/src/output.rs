//! Writing results without ever leaving a half-written file.
//!
//! Outputs are produced in memory only after every run has completed; then each file is
//! written to a temporary name in the destination folder and renamed over the final name,
//! which is atomic on one file system. A failed run therefore writes nothing, and an
//! interrupted write leaves at most a stray `.tmp` file, never a truncated result.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Files to write: `(name inside the folder, contents)`.
pub type Files = Vec<(String, Vec<u8>)>;

/// Writes every file into `dir` (created if missing), each through a temporary file and a
/// rename. Returns the paths written.
pub fn write_all(dir: &Path, files: &Files) -> std::io::Result<Vec<PathBuf>> {
    fs::create_dir_all(dir)?;
    let mut written = Vec::with_capacity(files.len());
    for (name, data) in files {
        let dest = dir.join(name);
        let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
        let result = (|| {
            let mut f = fs::File::create(&tmp)?;
            f.write_all(data)?;
            f.sync_all()?;
            fs::rename(&tmp, &dest)
        })();
        if let Err(e) = result {
            let _ = fs::remove_file(&tmp);
            return Err(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", dest.display()),
            ));
        }
        written.push(dest);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_replaces() {
        let dir = std::env::temp_dir().join(format!("pvfc-output-{}", std::process::id()));
        let files: Files = vec![("a.txt".into(), b"one".to_vec())];
        write_all(&dir, &files).unwrap();
        let files: Files = vec![("a.txt".into(), b"two".to_vec())];
        write_all(&dir, &files).unwrap();
        assert_eq!(fs::read(dir.join("a.txt")).unwrap(), b"two");
        let stray = fs::read_dir(&dir)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .ends_with(".tmp")
            })
            .count();
        assert_eq!(stray, 0);
        fs::remove_dir_all(&dir).unwrap();
    }
}
