//! Output files that appear whole or not at all: each is written under a temporary name in its own folder
//! and renamed onto its final name once complete, so a killed process or a full disk never leaves a
//! truncated file under the name a reader looks for.
//!
//! A rename within one folder is atomic on POSIX file systems: a reader sees the previous file or the new
//! one. The temporary name starts with a dot and ends in [`PARTIAL_SUFFIX`], so folder listings of outputs
//! can recognise and remove what an interrupted writer left.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::IoError;

/// The suffix of a file still being written (`.NAME.PID.partial`).
pub const PARTIAL_SUFFIX: &str = ".partial";

/// A file being written under a temporary name; [`AtomicFile::commit`] renames it onto its final path,
/// dropping it without committing removes it.
pub struct AtomicFile {
    path: PathBuf,
    temp: PathBuf,
    out: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Creates the temporary file beside `path`.
    ///
    /// # Errors
    /// The folder does not exist or the file cannot be created.
    pub fn create(path: &Path) -> Result<Self, IoError> {
        let temp = temp_path(path);
        let file = File::create(&temp).map_err(|e| IoError::os(path, e))?;
        Ok(Self {
            path: path.to_owned(),
            temp,
            out: Some(BufWriter::new(file)),
        })
    }

    /// The final path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes the file and renames it onto its final path.
    ///
    /// # Errors
    /// A write that fails (a full disk among others) or a rename the file system refuses; the temporary
    /// file is removed and the final path keeps what it held before.
    pub fn commit(mut self) -> Result<(), IoError> {
        let Some(out) = self.out.take() else {
            return Ok(());
        };
        let done = match out.into_inner() {
            Ok(file) => {
                drop(file);
                std::fs::rename(&self.temp, &self.path)
            }
            Err(e) => Err(e.into_error()),
        };
        done.map_err(|e| {
            // Nothing useful can be done if the removal fails too (the name marks the file as partial).
            let _ = std::fs::remove_file(&self.temp);
            IoError::os(&self.path, e)
        })
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.out {
            Some(out) => out.write(buf),
            None => Err(std::io::Error::other("the file was already committed")),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.out {
            Some(out) => out.flush(),
            None => Ok(()),
        }
    }
}

impl std::io::Seek for AtomicFile {
    /// Seeks in the temporary file (writers that patch a header after the data, such as MCAP's).
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        match &mut self.out {
            Some(out) => out.seek(pos),
            None => Err(std::io::Error::other("the file was already committed")),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            // Not committed: the partial file must not outlive the writer. Nothing useful can be done
            // if the removal fails (the name marks it as partial for the next writer).
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Writes `bytes` to `path` atomically.
///
/// # Errors
/// The file cannot be written or renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes).map_err(|e| IoError::os(path, e))?;
    f.commit()
}

/// `DIR/.NAME.PID.partial` for `DIR/NAME`.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}{PARTIAL_SUFFIX}", std::process::id()))
}

/// Whether a folder entry's name is a file an interrupted writer left.
#[must_use]
pub fn is_partial(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(PARTIAL_SUFFIX)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("truss-atomic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).ok();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .map(|r| {
                r.filter_map(Result::ok)
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    }

    #[test]
    fn the_final_name_holds_the_old_file_until_commit() -> Result<(), IoError> {
        let d = dir("commit");
        let p = d.join("a.txt");
        write_atomic(&p, b"old")?;
        let mut f = AtomicFile::create(&p)?;
        f.write_all(b"new").map_err(|e| IoError::os(&p, e))?;
        f.flush().map_err(|e| IoError::os(&p, e))?;
        assert_eq!(std::fs::read(&p).ok().as_deref(), Some(&b"old"[..]));
        assert_eq!(names(&d).len(), 2, "the partial file sits beside the old one");
        assert!(names(&d).iter().any(|n| is_partial(n)));
        f.commit()?;
        assert_eq!(std::fs::read(&p).ok().as_deref(), Some(&b"new"[..]));
        assert_eq!(names(&d), vec!["a.txt".to_owned()]);
        Ok(())
    }

    #[test]
    fn a_writer_dropped_uncommitted_leaves_nothing() -> Result<(), IoError> {
        let d = dir("drop");
        let p = d.join("b.txt");
        {
            let mut f = AtomicFile::create(&p)?;
            f.write_all(b"half").map_err(|e| IoError::os(&p, e))?;
        }
        assert!(names(&d).is_empty());
        Ok(())
    }

    #[test]
    fn a_folder_that_does_not_exist_is_an_error_naming_the_file() {
        let p = std::env::temp_dir().join("truss-atomic-no-such-dir/x/c.txt");
        let e = write_atomic(&p, b"x")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("c.txt"), "{e}");
    }
}
