//! Output folders (`--out DIR`): a command writes into an empty folder or over an earlier output of the
//! same command, never silently among strangers' files, and never leaves the earlier output's stale files
//! beside its own.
//!
//! Each kind of output is known by the entries it writes ([`OutputKind`]). [`prepare_output`] is called
//! before anything is written: it removes the earlier output's manifest first (so that an interruption
//! from here on leaves no folder a reader accepts as complete), then the rest of its entries.

use std::path::Path;

use crate::{IoError, is_partial};

/// What one command writes into its output folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputKind {
    /// The output's name in messages, e.g. `count`.
    pub name: &'static str,
    /// The file written last, whose presence says the output is complete (removed first on rewrite).
    pub manifest: &'static str,
    /// Every other file or folder the command writes (folders are removed with their contents).
    pub entries: &'static [&'static str],
}

/// The folder of `truss count`.
pub const COUNT_OUTPUT: OutputKind = OutputKind {
    name: "count",
    manifest: crate::count_files::SUMMARY,
    entries: &[
        crate::count_files::TUPLES,
        crate::count_files::FRUITS,
        crate::count_files::TRACKS,
    ],
};

/// A run directory written by `truss sim` (or an import).
pub const RUN_OUTPUT: OutputKind = OutputKind {
    name: "run",
    manifest: crate::paths::FRAMES,
    entries: &[
        crate::paths::CAMERA,
        crate::paths::RGB_DIR,
        crate::paths::DEPTH_DIR,
        crate::paths::GT_DIR,
        crate::paths::RIGHT_DIR,
    ],
};

/// The folder of `truss detect`.
pub const DETECT_OUTPUT: OutputKind = OutputKind {
    name: "detect",
    manifest: "detections.csv",
    entries: &["objects.csv", "images.csv", "annotated"],
};

/// The folder of `truss pick`: picks.csv (written last) and the annotated frames.
pub const PICK_OUTPUT: OutputKind = OutputKind {
    name: "pick",
    manifest: "picks.csv",
    entries: &["annotated"],
};

/// The folder of `truss val --out`: its report and the images of its misses.
pub const VAL_OUTPUT: OutputKind = OutputKind {
    name: "val",
    manifest: "val.json",
    entries: &["misses"],
};

/// The folder of `truss stereo`.
pub const STEREO_OUTPUT: OutputKind = OutputKind {
    name: "stereo",
    manifest: "disparity.png",
    entries: &[
        "disparity_preview.png",
        "points.csv",
        "points.ply",
        "boxes.csv",
        "detections_3d.csv",
    ],
};

impl OutputKind {
    fn owns(&self, name: &str) -> bool {
        name == self.manifest || self.entries.contains(&name) || is_partial(name)
    }
}

/// Makes `dir` ready for a new output of `kind`: created when missing; when it holds an earlier output of
/// the same kind, that output is removed (manifest first); when it holds anything else, refused unless
/// `force`, in which case only the entries `kind` owns are removed and the others are kept.
///
/// # Errors
/// `dir` is a file, holds entries `kind` does not own (without `force`), or cannot be read or cleared.
pub fn prepare_output(dir: &Path, kind: &OutputKind, force: bool) -> Result<(), IoError> {
    if dir.exists() && !dir.is_dir() {
        return Err(IoError::NotAFolder {
            path: dir.to_owned(),
            expected: "an output folder",
        });
    }
    std::fs::create_dir_all(dir).map_err(|e| IoError::os(dir, e))?;
    let mut names = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| IoError::os(dir, e))? {
        let entry = entry.map_err(|e| IoError::os(dir, e))?;
        names.push(entry.file_name().to_string_lossy().into_owned());
    }
    names.sort();
    let strangers: Vec<&String> = names.iter().filter(|n| !kind.owns(n)).collect();
    if !strangers.is_empty() && !force {
        let shown: Vec<&str> = strangers.iter().take(3).map(|s| s.as_str()).collect();
        let more = if strangers.len() > 3 {
            format!(" and {} more", strangers.len() - 3)
        } else {
            String::new()
        };
        return Err(IoError::OutputNotEmpty {
            path: dir.to_owned(),
            message: format!(
                "is not empty and is not an earlier {} output (it holds {}{more}): choose an empty folder, \
                 or pass --force to write there (replacing only the {} files)",
                kind.name,
                shown.join(", "),
                kind.name
            ),
        });
    }
    // The manifest first: from here on an interruption leaves no output a reader takes as complete.
    let manifest = dir.join(kind.manifest);
    if manifest.exists() {
        std::fs::remove_file(&manifest).map_err(|e| IoError::os(&manifest, e))?;
    }
    for name in names.iter().filter(|n| kind.owns(n) && **n != kind.manifest) {
        let p = dir.join(name);
        let removed = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        removed.map_err(|e| IoError::os(&p, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("truss-outdir-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn touch(p: &Path) {
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).ok();
        }
        std::fs::write(p, b"x").ok();
    }

    #[test]
    fn an_earlier_output_is_replaced_stale_files_and_all() -> Result<(), IoError> {
        let d = dir("earlier");
        touch(&d.join("frames.csv"));
        touch(&d.join("rgb/000999.png"));
        touch(&d.join(".frames.csv.77.partial"));
        prepare_output(&d, &RUN_OUTPUT, false)?;
        assert_eq!(std::fs::read_dir(&d).map(Iterator::count).ok(), Some(0));
        Ok(())
    }

    #[test]
    fn strangers_are_refused_without_force_and_kept_with_it() -> Result<(), IoError> {
        let d = dir("strangers");
        touch(&d.join("notes.txt"));
        touch(&d.join("summary.json"));
        touch(&d.join("tuples.csv"));
        let e = prepare_output(&d, &COUNT_OUTPUT, false)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("notes.txt") && e.contains("--force"), "{e}");
        assert!(d.join("summary.json").exists(), "a refusal removes nothing");
        prepare_output(&d, &COUNT_OUTPUT, true)?;
        assert!(d.join("notes.txt").exists());
        assert!(!d.join("summary.json").exists() && !d.join("tuples.csv").exists());
        Ok(())
    }

    #[test]
    fn a_file_is_not_an_output_folder() {
        let d = dir("file");
        touch(&d);
        assert!(prepare_output(&d, &COUNT_OUTPUT, true).is_err());
    }
}
