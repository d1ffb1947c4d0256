//! ROS 2 SQLite3 bags: one or more `.db3` files (split bags) listed by `metadata.yaml`, each read in
//! batches of rows ordered by time. The same folder layout holds split MCAP bags.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use rusqlite::{OpenFlags, params};
use serde::Deserialize;

use super::{Connection, Format, MessageStream, Opened, RawMessage, chain};
use crate::RosError;
use crate::decode::Encoding;

/// Rows fetched per query: bounds memory to this many messages.
const BATCH: i64 = 16;

/// rosbag2's `metadata.yaml`, the fields truss reads.
#[derive(Deserialize)]
struct Metadata {
    rosbag2_bagfile_information: BagInfo,
}

#[derive(Deserialize)]
struct BagInfo {
    storage_identifier: String,
    relative_file_paths: Vec<String>,
    #[serde(default)]
    compression_format: Option<String>,
}

fn metadata(dir: &Path) -> Result<BagInfo, RosError> {
    let path = dir.join("metadata.yaml");
    let text = std::fs::read_to_string(&path).map_err(|e| RosError::os(&path, e))?;
    let m: Metadata = serde_saphyr::from_str(&text).map_err(|e| RosError::container(&path, e.to_string()))?;
    let info = m.rosbag2_bagfile_information;
    if let Some(c) = info.compression_format.as_deref().filter(|c| !c.is_empty()) {
        return Err(RosError::container(
            &path,
            format!("compressed bag ({c}): decompress it first (ros2 bag decompress)"),
        ));
    }
    Ok(info)
}

/// The storage of a rosbag2 folder.
pub(crate) fn bag_dir_format(dir: &Path) -> Option<Format> {
    let info = metadata(dir).ok()?;
    match info.storage_identifier.as_str() {
        "sqlite3" => Some(Format::Sqlite),
        "mcap" => Some(Format::Mcap),
        _ => None,
    }
}

fn dir_files(dir: &Path) -> Result<Vec<PathBuf>, RosError> {
    let info = metadata(dir)?;
    if info.relative_file_paths.is_empty() {
        return Err(RosError::container(
            dir.join("metadata.yaml"),
            "relative_file_paths is empty",
        ));
    }
    Ok(info.relative_file_paths.iter().map(|f| dir.join(f)).collect())
}

/// A folder of split MCAP files.
pub(crate) fn open_dir_mcap(dir: &Path) -> Result<Opened, RosError> {
    let parts = dir_files(dir)?
        .iter()
        .map(|f| super::mcap_file::open(f))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(chain(parts))
}

/// A `.db3` file, or a folder with `metadata.yaml` and its `.db3` files.
pub(crate) fn open(path: &Path) -> Result<Opened, RosError> {
    let files = if path.is_dir() {
        dir_files(path)?
    } else {
        vec![path.to_owned()]
    };
    let parts = files
        .iter()
        .map(|f| open_file(f))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(chain(parts))
}

fn sql_error(path: &Path) -> impl Fn(rusqlite::Error) -> RosError + '_ {
    move |e| RosError::container(path, format!("SQLite: {e}"))
}

fn open_file(path: &Path) -> Result<Opened, RosError> {
    let err = sql_error(path);
    let db = rusqlite::Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(&err)?;
    let mut topics = Vec::new();
    {
        let mut st = db
            .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
            .map_err(&err)?;
        let rows = st
            .query_map([], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, String>(3)?,
                ))
            })
            .map_err(&err)?;
        for row in rows {
            topics.push(row.map_err(&err)?);
        }
    }
    let has_definitions: bool = db
        .query_row(
            "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'message_definitions'",
            [],
            |r| r.get::<_, i64>(0),
        )
        .map_err(&err)?
        > 0;
    let mut connections = Vec::new();
    let mut definitions = Vec::new();
    let mut ids = Vec::new();
    for (id, name, ty, format) in topics {
        let count: i64 = db
            .query_row(
                "SELECT count(*) FROM messages WHERE topic_id = ?1",
                params![id],
                |r| r.get(0),
            )
            .map_err(&err)?;
        let definition = if has_definitions {
            db.query_row(
                "SELECT encoded_message_definition FROM message_definitions WHERE topic_type = ?1 AND encoding = 'ros2msg'",
                params![ty],
                |r| r.get::<_, String>(0),
            )
            .ok()
        } else {
            None
        };
        connections.push(Connection {
            id: connections.len(),
            topic: name,
            msgtype: super::ros2_type_name(&ty),
            encoding: if format == "ros1" {
                Encoding::Ros1
            } else {
                Encoding::Cdr
            },
            count: u64::try_from(count).ok(),
        });
        definitions.push(definition);
        ids.push(id);
    }
    let size = std::fs::metadata(path).map_err(|e| RosError::os(path, e))?.len();
    let total = connections.iter().filter_map(|c| c.count).sum();
    Ok(Opened {
        connections,
        definitions,
        stream: Box::new(SqliteStream {
            path: path.to_owned(),
            db,
            topic_ids: ids,
            after: None,
            batch: VecDeque::new(),
            done: false,
            read: 0,
            total,
            size,
        }),
    })
}

struct SqliteStream {
    path: PathBuf,
    db: rusqlite::Connection,
    /// SQLite topic id of each connection.
    topic_ids: Vec<i64>,
    /// (timestamp, id) of the last row fetched.
    after: Option<(i64, i64)>,
    batch: VecDeque<RawMessage>,
    done: bool,
    read: u64,
    total: u64,
    size: u64,
}

impl SqliteStream {
    fn fetch(&mut self) -> Result<(), RosError> {
        let err = sql_error(&self.path);
        let (t, id) = self.after.unwrap_or((i64::MIN, i64::MIN));
        let mut st = self
            .db
            .prepare(
                "SELECT id, topic_id, timestamp, data FROM messages \
                 WHERE timestamp > ?1 OR (timestamp = ?1 AND id > ?2) ORDER BY timestamp, id LIMIT ?3",
            )
            .map_err(&err)?;
        let mut rows = st.query(params![t, id, BATCH]).map_err(&err)?;
        let mut n = 0;
        while let Some(row) = rows.next().map_err(&err)? {
            n += 1;
            let (id, topic, time): (i64, i64, i64) = (
                row.get(0).map_err(&err)?,
                row.get(1).map_err(&err)?,
                row.get(2).map_err(&err)?,
            );
            let data: Vec<u8> = row.get(3).map_err(&err)?;
            self.after = Some((time, id));
            let Some(connection) = self.topic_ids.iter().position(|&t| t == topic) else {
                continue;
            };
            self.batch.push_back(RawMessage {
                connection,
                log_time_ns: u64::try_from(time).unwrap_or(0),
                data,
            });
        }
        if n < BATCH {
            self.done = true;
        }
        Ok(())
    }
}

impl MessageStream for SqliteStream {
    fn next_message(&mut self) -> Result<Option<RawMessage>, RosError> {
        while self.batch.is_empty() && !self.done {
            self.fetch()?;
        }
        let m = self.batch.pop_front();
        if m.is_some() {
            self.read += 1;
        }
        Ok(m)
    }

    fn progress(&self) -> (u64, u64) {
        // Bytes are not known per row: scale the message count to the file size.
        let total = self.total.max(1);
        (self.size * self.read / total, self.size)
    }
}
