//! Writing a run: what a count folder holds, read into a [`RunRecord`], and written in one transaction
//! that first removes any run of the same content hash (re-adding replaces, never duplicates).

use std::collections::BTreeMap;
use std::path::Path;

use truss_core::{FruitRecord, TupleRow};
use truss_io::{CountSummaryFile, count_files};

use crate::backend::Value;
use crate::{Store, StoreError, time};

/// The picture a count folder may hold for the report (`truss demo` writes its run's `frame.png`).
pub const FRAME_FILE: &str = "frame.png";

/// Where and when a run was made, and by which robot: what the count folder itself does not say (its
/// summary.json names the source and the truss version).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunMeta {
    /// The site (greenhouse) the row belongs to.
    pub site: String,
    /// The row: a named ridge side.
    pub row: String,
    /// The robot that recorded it, if known.
    pub robot: Option<String>,
    /// When the run was recorded, store time (`YYYY-MM-DDTHH:MM:SSZ`, see [`crate::parse_time`]).
    pub started_at: String,
}

/// An annotated frame of a run, for the report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePicture {
    /// What the picture shows.
    pub caption: String,
    /// The PNG file's bytes.
    pub png: Vec<u8>,
}

/// One run as the store keeps it: its metadata, the count's summary, trusses and fruit.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// Where, when, by what.
    pub meta: RunMeta,
    /// summary.json: totals, detector, every setting, the source and the truss version.
    pub summary: CountSummaryFile,
    /// tuples.csv: one row per counted truss.
    pub tuples: Vec<TupleRow>,
    /// fruits.csv: one row per counted fruit.
    pub fruits: Vec<FruitRecord>,
    /// Frames each truss's track was reported in (tracks_mot.txt), by truss id; empty without that file.
    pub views: BTreeMap<u64, u64>,
    /// An annotated frame, if there is one.
    pub frame: Option<FramePicture>,
    /// What identifies the count: [`content_hash`] of its files (summary.json without its timing).
    pub content_hash: String,
}

/// A step of [`Store::add_run_observed`]'s transaction, reported after it is done (still uncommitted).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WriteStep {
    /// An earlier run of the same hash is gone and the run's row is written.
    Run,
    /// Its trusses are written.
    Trusses,
    /// Its fruit are written.
    Fruits,
    /// Its frame (if any) is written; the commit comes next.
    Frame,
}

/// What [`Store::add_run`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Added {
    /// The run's id in the store.
    pub run_id: i64,
    /// Whether a run of the same content hash was there and is replaced.
    pub replaced: bool,
}

/// FNV-1a, 128 bits, over each part's name, length and bytes: hex, 32 digits. Not cryptographic; it
/// tells counts apart (a collision among a season's thousands of runs is about 2^-100 likely).
#[must_use]
pub fn content_hash(parts: &[(&str, &[u8])]) -> String {
    const OFFSET: u128 = 0x6c62_272e_07bb_0142_62b8_2175_6295_c58d;
    const PRIME: u128 = 0x0000_0000_0100_0000_0000_0000_0000_013b;
    let mut h = OFFSET;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u128::from(*b);
            h = h.wrapping_mul(PRIME);
        }
    };
    for (name, bytes) in parts {
        eat(name.as_bytes());
        eat(&(bytes.len() as u64).to_le_bytes());
        eat(bytes);
    }
    format!("{h:032x}")
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, StoreError> {
    std::fs::read(path).map_err(|e| truss_io::IoError::os(path, e).into())
}

impl RunRecord {
    /// Reads a count folder (`truss count --out DIR`), checked against its manifest
    /// ([`truss_io::check_count`]): summary.json, tuples.csv, fruits.csv, and where present
    /// tracks_mot.txt (each truss's views) and frame.png. The hash covers those files, with summary.json's
    /// speed left out, so that counting the same run the same way gives the same hash.
    ///
    /// # Errors
    /// An incomplete count, a missing or malformed file, or files that disagree (see
    /// [`RunRecord::validate`]).
    pub fn from_count_dir(dir: &Path, meta: RunMeta) -> Result<Self, StoreError> {
        let summary_path = dir.join(count_files::SUMMARY);
        let summary = truss_io::check_count(dir, None)?;
        let tuples_path = dir.join(count_files::TUPLES);
        let fruits_path = dir.join(count_files::FRUITS);
        let tracks_path = dir.join(count_files::TRACKS);
        let tuples = truss_io::read_tuples(&tuples_path)?;
        let fruits = truss_io::read_counted_fruits(&fruits_path)?;
        let mut views = BTreeMap::new();
        let tracks = if tracks_path.is_file() {
            for r in truss_io::read_mot(&tracks_path)? {
                *views.entry(r.id).or_insert(0) += 1;
            }
            read_bytes(&tracks_path)?
        } else {
            Vec::new()
        };
        let frame_path = dir.join(FRAME_FILE);
        let frame = if frame_path.is_file() {
            Some(FramePicture {
                caption: format!("{FRAME_FILE} of the count folder"),
                png: read_bytes(&frame_path)?,
            })
        } else {
            None
        };
        let mut timeless = summary.clone();
        timeless.post_detection_fps = 0.0;
        let summary_text =
            serde_json::to_string(&timeless).map_err(|e| StoreError::invalid(summary_path.display(), e))?;
        let content_hash = content_hash(&[
            (count_files::SUMMARY, summary_text.as_bytes()),
            (count_files::TUPLES, &read_bytes(&tuples_path)?),
            (count_files::FRUITS, &read_bytes(&fruits_path)?),
            (count_files::TRACKS, &tracks),
        ]);
        let run = Self {
            meta,
            summary,
            tuples,
            fruits,
            views,
            frame,
            content_hash,
        };
        run.validate()
            .map_err(|m| StoreError::invalid(dir.display(), m))?;
        Ok(run)
    }

    /// Checks that the totals of summary.json are those of tuples.csv (trusses, mature, immature) and
    /// that the metadata is usable; the message says what disagrees.
    ///
    /// # Errors
    /// The first disagreement found.
    pub fn validate(&self) -> Result<(), String> {
        let s = &self.summary;
        let mature: u64 = self.tuples.iter().map(|t| u64::from(t.mature)).sum();
        let immature: u64 = self.tuples.iter().map(|t| u64::from(t.immature)).sum();
        let n = self.tuples.len() as u64;
        if (n, mature, immature) != (s.trusses, s.mature, s.immature) {
            return Err(format!(
                "summary.json counts {} trusses, {} mature, {} immature but tuples.csv holds {n}, {mature}, {immature}",
                s.trusses, s.mature, s.immature
            ));
        }
        if self.meta.row.trim().is_empty() || self.meta.site.trim().is_empty() {
            return Err("a run needs a site and a row name".to_owned());
        }
        time::parse_time(&self.meta.started_at).map_err(|e| e.to_string())?;
        Ok(())
    }
}

/// Base64 (RFC 4648, padded) of `bytes`.
pub(crate) fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(char::from(ALPHABET[(n >> (18 - 6 * i) & 63) as usize]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn int(v: u64) -> Value {
    Value::Int(i64::try_from(v).unwrap_or(i64::MAX))
}

impl Store {
    /// Writes `run` in one transaction, replacing a run of the same content hash.
    ///
    /// # Errors
    /// Files that disagree, or a statement the engine refuses; nothing of the run is stored then.
    pub fn add_run(&mut self, run: &RunRecord) -> Result<Added, StoreError> {
        self.add_run_observed(run, &mut |_| {})
    }

    /// [`Store::add_run`], calling `on_step` after each step inside the transaction (progress, or a test
    /// that stops a writer half way).
    ///
    /// # Errors
    /// As [`Store::add_run`].
    pub fn add_run_observed(
        &mut self,
        run: &RunRecord,
        on_step: &mut dyn FnMut(WriteStep),
    ) -> Result<Added, StoreError> {
        run.validate()
            .map_err(|m| StoreError::invalid(format!("run of {}", run.summary.source.path), m))?;
        self.transaction(|store| store.write_run(run, on_step))
    }

    fn write_run(
        &mut self,
        run: &RunRecord,
        on_step: &mut dyn FnMut(WriteStep),
    ) -> Result<Added, StoreError> {
        let m = &run.meta;
        // 1. One writer per hash at a time (PostgreSQL; SQLite's write lock serialises all writers).
        let key = u64::from_str_radix(run.content_hash.get(..16).unwrap_or("0"), 16).unwrap_or(0);
        self.db.lock(i64::from_ne_bytes(key.to_ne_bytes()))?;
        // 2. Remove an earlier run of the same hash, children first.
        let old = self.query_ints(
            "SELECT id FROM runs WHERE content_hash = ?",
            &[Value::from(run.content_hash.as_str())],
        )?;
        for id in &old {
            for table in ["frames", "fruits", "trusses"] {
                self.db.execute(
                    &format!("DELETE FROM {table} WHERE run_id = ?"),
                    &[Value::Int(*id)],
                )?;
            }
            self.db
                .execute("DELETE FROM runs WHERE id = ?", &[Value::Int(*id)])?;
        }
        // 3. The site and row, created when new.
        let row = self.row_id(&m.site, &m.row)?;
        // 4. The run.
        let s = &run.summary;
        let settings = serde_json::to_string(&s.settings).map_err(|e| StoreError::invalid("settings", e))?;
        let summary = serde_json::to_string(s).map_err(|e| StoreError::invalid("summary", e))?;
        let ids = self.query_ints(
            "INSERT INTO runs (row_id, content_hash, source, robot, started_at, detector, settings, summary, \
             truss_version, frames, trusses, mature, immature, ingested_at) \
             VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
            &[
                Value::Int(row),
                Value::from(run.content_hash.as_str()),
                Value::from(s.source.path.as_str()),
                Value::from(m.robot.as_deref()),
                Value::Text(time::parse_time(&m.started_at)?),
                Value::from(s.detector.as_str()),
                Value::Text(settings),
                Value::Text(summary),
                Value::from(s.truss_version.as_str()),
                int(s.frames),
                int(s.trusses),
                int(s.mature),
                int(s.immature),
                Value::Text(time::now()),
            ],
        )?;
        let Some(&run_id) = ids.first() else {
            return Err(StoreError::db(
                &self.location,
                "INSERT ... RETURNING id gave no id",
            ));
        };
        on_step(WriteStep::Run);
        // 5. Its trusses and fruit.
        for t in &run.tuples {
            self.db.execute(
                "INSERT INTO trusses (run_id, truss_id, frame, position_m, odometry_m, x_m, y_m, depth_m, w_m, h_m, \
                 x_px, y_px, w_px, h_px, mature, immature, views) \
                 VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                &[
                    Value::Int(run_id),
                    int(t.id),
                    int(t.frame),
                    Value::Real(t.odometry_m + t.x_m),
                    Value::Real(t.odometry_m),
                    Value::Real(t.x_m),
                    Value::Real(t.y_m),
                    Value::Real(t.depth_m),
                    Value::Real(t.w_m),
                    Value::Real(t.h_m),
                    Value::Real(t.x_px),
                    Value::Real(t.y_px),
                    Value::Real(t.w_px),
                    Value::Real(t.h_px),
                    int(u64::from(t.mature)),
                    int(u64::from(t.immature)),
                    run.views.get(&t.id).map_or(Value::Null, |v| int(*v)),
                ],
            )?;
        }
        on_step(WriteStep::Trusses);
        for (i, f) in run.fruits.iter().enumerate() {
            self.db.execute(
                "INSERT INTO fruits (run_id, fruit_index, truss_id, x_m, y_m, z_m, mature, views) \
                 VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                &[
                    Value::Int(run_id),
                    int(i as u64),
                    int(f.truss_id),
                    Value::Real(f.x_m),
                    Value::Real(f.y_m),
                    Value::Real(f.z_m),
                    int(u64::from(f.mature)),
                    int(u64::from(f.views)),
                ],
            )?;
        }
        on_step(WriteStep::Fruits);
        // 6. Its picture.
        if let Some(frame) = &run.frame {
            self.db.execute(
                "INSERT INTO frames (run_id, caption, png_base64) VALUES (?, ?, ?)",
                &[
                    Value::Int(run_id),
                    Value::from(frame.caption.as_str()),
                    Value::Text(base64(&frame.png)),
                ],
            )?;
        }
        on_step(WriteStep::Frame);
        Ok(Added {
            run_id,
            replaced: !old.is_empty(),
        })
    }

    /// The id of `row` of `site`, both created when new (inside the caller's transaction).
    pub(crate) fn row_id(&mut self, site: &str, row: &str) -> Result<i64, StoreError> {
        let site = self.upsert_id(
            "INSERT INTO sites (name) VALUES (?) ON CONFLICT (name) DO NOTHING",
            "SELECT id FROM sites WHERE name = ?",
            &[Value::from(site)],
        )?;
        self.upsert_id(
            "INSERT INTO rows (site_id, name) VALUES (?, ?) ON CONFLICT (site_id, name) DO NOTHING",
            "SELECT id FROM rows WHERE site_id = ? AND name = ?",
            &[Value::Int(site), Value::from(row)],
        )
    }

    /// Inserts (unless there) and gives the id that `select` finds with the same parameters.
    fn upsert_id(&mut self, insert: &str, select: &str, params: &[Value]) -> Result<i64, StoreError> {
        self.db.execute(insert, params)?;
        self.query_ints(select, params)?
            .first()
            .copied()
            .ok_or_else(|| StoreError::db(&self.location, format!("{select}: no row after insert")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (plain, encoded) in cases {
            assert_eq!(base64(plain.as_bytes()), encoded);
        }
    }

    #[test]
    fn hash_tells_parts_apart() {
        let a = content_hash(&[("a", b"xy"), ("b", b"")]);
        assert_eq!(a.len(), 32);
        assert_eq!(a, content_hash(&[("a", b"xy"), ("b", b"")]));
        assert_ne!(a, content_hash(&[("a", b"x"), ("b", b"y")]));
        // FNV-1a 128 of the empty input is its offset basis.
        assert_eq!(content_hash(&[]), "6c62272e07bb014262b821756295c58d");
    }
}
