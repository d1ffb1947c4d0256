//! What a count was made from and what it wrote: a count folder's summary.json names its source (path and
//! content hash) and the content hash of each file beside it, and is written last. A reader checks both
//! before it trusts the folder ([`check_count`]), so a count scored against another run, an interrupted
//! count, or a folder mixing two counts' files is refused instead of scored.

use std::collections::BTreeMap;
use std::io::Read as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{CountSummaryFile, IoError, count_files, paths};

/// How much of each end of a recording file its identity hashes: a recording can be tens of gigabytes,
/// and its header and index (MCAP and bag files keep them at the ends) identify it together with its size.
const RECORDING_SAMPLE_BYTES: u64 = 1 << 20;

/// The source a count was made from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceIdentity {
    /// The path as it was given.
    pub path: String,
    /// `fnv1a64:` and 16 hex digits: of camera.yaml and frames.csv for a run directory; of the size and
    /// both ends of a recording file.
    pub hash: String,
}

/// 64-bit FNV-1a, a content fingerprint (not a cryptographic hash: it tells runs apart, it does not
/// defend against forgery).
#[derive(Debug, Clone, Copy)]
struct Fnv(u64);

impl Fnv {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    fn new() -> Self {
        Self(Self::OFFSET)
    }

    fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(Self::PRIME);
        }
    }

    fn hex(self) -> String {
        format!("fnv1a64:{:016x}", self.0)
    }
}

fn hash_file_into(h: &mut Fnv, path: &Path) -> Result<(), IoError> {
    let mut f = std::fs::File::open(path).map_err(|e| IoError::os(path, e))?;
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf).map_err(|e| IoError::os(path, e))?;
        if n == 0 {
            return Ok(());
        }
        h.update(&buf[..n]);
    }
}

/// The content hash of one file.
///
/// # Errors
/// The file cannot be read.
pub fn file_hash(path: &Path) -> Result<String, IoError> {
    let mut h = Fnv::new();
    hash_file_into(&mut h, path)?;
    Ok(h.hex())
}

/// The identity of a count's source: a run directory (its camera.yaml and frames.csv), a recording file
/// (its size and its first and last [`RECORDING_SAMPLE_BYTES`]), or a recording folder such as a rosbag2
/// bag (each file's name and sample, in name order).
///
/// # Errors
/// A file that cannot be read.
pub fn source_identity(path: &Path) -> Result<SourceIdentity, IoError> {
    let mut h = Fnv::new();
    if path.join(paths::FRAMES).is_file() {
        for name in [paths::CAMERA, paths::FRAMES] {
            h.update(name.as_bytes());
            hash_file_into(&mut h, &path.join(name))?;
        }
        // Two runs of one layout (same frames, times and odometry) differ in their images: the first
        // and last frames' images join the hash, cheaply.
        for rel in end_images(&path.join(paths::FRAMES))? {
            let image = path.join(&rel);
            if image.is_file() {
                h.update(rel.as_bytes());
                hash_file_into(&mut h, &image)?;
            }
        }
    } else if path.is_dir() {
        let mut files: Vec<_> = std::fs::read_dir(path)
            .map_err(|e| IoError::os(path, e))?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.is_file())
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(IoError::os(
                path.join(paths::FRAMES),
                std::io::Error::from(std::io::ErrorKind::NotFound),
            ));
        }
        for f in files {
            h.update(f.file_name().map_or(&[][..], |n| n.as_encoded_bytes()));
            sample_file_into(&mut h, &f)?;
        }
    } else {
        sample_file_into(&mut h, path)?;
    }
    Ok(SourceIdentity {
        path: path.display().to_string(),
        hash: h.hex(),
    })
}

/// Hashes a file's size and its first and last [`RECORDING_SAMPLE_BYTES`] (a recording can be gigabytes).
fn sample_file_into(h: &mut Fnv, path: &Path) -> Result<(), IoError> {
    use std::io::{Seek as _, SeekFrom};
    let mut f = std::fs::File::open(path).map_err(|e| IoError::os(path, e))?;
    let size = f.metadata().map_err(|e| IoError::os(path, e))?.len();
    h.update(&size.to_le_bytes());
    let mut buf = Vec::new();
    (&mut f)
        .take(RECORDING_SAMPLE_BYTES)
        .read_to_end(&mut buf)
        .map_err(|e| IoError::os(path, e))?;
    let tail = size.saturating_sub(RECORDING_SAMPLE_BYTES).max(buf.len() as u64);
    f.seek(SeekFrom::Start(tail)).map_err(|e| IoError::os(path, e))?;
    f.read_to_end(&mut buf).map_err(|e| IoError::os(path, e))?;
    h.update(&buf);
    Ok(())
}

/// The image paths (colour, then depth) of the first and last rows of a `frames.csv`, as written.
fn end_images(frames: &Path) -> Result<Vec<String>, IoError> {
    let text = std::fs::read_to_string(frames).map_err(|e| IoError::os(frames, e))?;
    let rows: Vec<&str> = text.lines().skip(1).filter(|l| !l.trim().is_empty()).collect();
    let mut out = Vec::new();
    for row in [rows.first(), rows.last()].into_iter().flatten() {
        out.extend(
            row.split(',')
                .skip(2)
                .take(2)
                .filter(|f| !f.is_empty())
                .map(str::to_owned),
        );
    }
    Ok(out)
}

/// The content hashes of a count folder's files other than summary.json, by name.
///
/// # Errors
/// A file that cannot be read.
pub fn count_file_hashes(dir: &Path) -> Result<BTreeMap<String, String>, IoError> {
    let mut out = BTreeMap::new();
    for name in [count_files::TUPLES, count_files::FRUITS, count_files::TRACKS] {
        out.insert(name.to_owned(), file_hash(&dir.join(name))?);
    }
    Ok(out)
}

/// Reads a count folder's summary.json and checks that the count is complete, that its files are the
/// ones it wrote, and (given `run`) that it was made from `run`.
///
/// # Errors
/// [`IoError::Manifest`] when summary.json is missing, a file's content differs from what the count
/// wrote, or the count's source is another run; the errors of reading the files.
pub fn check_count(dir: &Path, run: Option<&Path>) -> Result<CountSummaryFile, IoError> {
    let manifest = dir.join(count_files::SUMMARY);
    let bad = |message: String| IoError::Manifest {
        path: dir.to_owned(),
        message,
    };
    if !manifest.is_file() {
        return Err(bad(format!(
            "holds no {}: not a complete count (the count was interrupted, or this is not a count folder)",
            count_files::SUMMARY
        )));
    }
    let summary: CountSummaryFile = crate::read_json(&manifest)?;
    for (name, hash) in &summary.files {
        let found = file_hash(&dir.join(name))?;
        if &found != hash {
            return Err(bad(format!(
                "{name} is not the file this count wrote (its content changed, or another count's file \
                 was put there)"
            )));
        }
    }
    if let Some(run) = run {
        let found = source_identity(run)?;
        if found.hash != summary.source.hash {
            return Err(bad(format!(
                "was counted from {} ({}), not from {} ({}): score a count against the run it was made from",
                summary.source.path,
                summary.source.hash,
                run.display(),
                found.hash
            )));
        }
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_matches_its_published_test_vectors() {
        // FNV-1a 64 of "" and "a", from the reference (Fowler, Noll, Vo: "FNV hash" test suite).
        let mut h = Fnv::new();
        assert_eq!(h.hex(), "fnv1a64:cbf29ce484222325");
        h.update(b"a");
        assert_eq!(h.hex(), "fnv1a64:af63dc4c8601ec8c");
        let mut h = Fnv::new();
        h.update(b"foobar");
        assert_eq!(h.hex(), "fnv1a64:85944171f73967e8");
    }

    #[test]
    fn a_recording_identity_changes_with_its_content() -> Result<(), IoError> {
        let d = std::env::temp_dir().join(format!("truss-manifest-{}", std::process::id()));
        std::fs::create_dir_all(&d).map_err(|e| IoError::os(&d, e))?;
        let p = d.join("a.mcap");
        std::fs::write(&p, vec![7u8; 3 << 20]).map_err(|e| IoError::os(&p, e))?;
        let a = source_identity(&p)?;
        let mut bytes = vec![7u8; 3 << 20];
        bytes[(3 << 20) - 1] = 8;
        std::fs::write(&p, bytes).map_err(|e| IoError::os(&p, e))?;
        assert_ne!(source_identity(&p)?.hash, a.hash, "the last byte is hashed");
        Ok(())
    }

    #[test]
    fn a_recording_folder_identity_covers_each_file() -> Result<(), IoError> {
        let d = std::env::temp_dir().join(format!("truss-manifest-dir-{}", std::process::id()));
        let bag = d.join("bag");
        std::fs::create_dir_all(&bag).map_err(|e| IoError::os(&bag, e))?;
        let write = |name: &str, text: &str| {
            let p = bag.join(name);
            std::fs::write(&p, text).map_err(|e| IoError::os(&p, e))
        };
        write("metadata.yaml", "storage_identifier: sqlite3")?;
        write("bag_0.db3", "first")?;
        let a = source_identity(&bag)?;
        assert_eq!(source_identity(&bag)?, a, "the same folder, the same identity");
        write("bag_0.db3", "other")?;
        let b = source_identity(&bag)?;
        assert_ne!(b.hash, a.hash, "a part's content is hashed");
        write("bag_1.db3", "first")?;
        assert_ne!(source_identity(&bag)?.hash, b.hash, "a new part is hashed");
        let empty = d.join("empty");
        std::fs::create_dir_all(&empty).map_err(|e| IoError::os(&empty, e))?;
        assert!(source_identity(&empty).is_err(), "an empty folder is no source");
        Ok(())
    }
}
