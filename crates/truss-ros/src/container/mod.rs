//! Recording containers, streamed message by message: ROS 2 MCAP, ROS 2 SQLite3 bags (`.db3` +
//! `metadata.yaml`, split into several files), ROS 1 bags v2.0.
//!
//! [`Recording::open`] finds the container by extension and magic bytes, reads the list of connections
//! (topic, type, wire format, message definition) and then hands out raw messages in file order with
//! [`Recording::next_message`]; memory holds one chunk (MCAP, ROS 1) or one batch of rows (SQLite).

mod mcap_file;
mod rosbag1;
mod sqlite;

use std::io::Read as _;
use std::path::{Path, PathBuf};

use crate::decode::{Encoding, Value, decode, mismatch};
use crate::msgdef::Schemas;
use crate::{RosError, builtin};

/// One topic of a recording as it was recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    /// Id the container's messages refer to (index into [`Recording::connections`]).
    pub id: usize,
    /// Topic name.
    pub topic: String,
    /// Message type, ROS 2 spelling `pkg/msg/Type`.
    pub msgtype: String,
    /// Wire format.
    pub encoding: Encoding,
    /// Message count when the container says (MCAP summary, SQLite, ROS 1 index).
    pub count: Option<u64>,
}

/// One message as stored: its connection, log time and serialised bytes.
#[derive(Debug, Clone)]
pub struct RawMessage {
    /// Index into [`Recording::connections`].
    pub connection: usize,
    /// Time the recorder received it, nanoseconds since the epoch.
    pub log_time_ns: u64,
    /// Serialised message.
    pub data: Vec<u8>,
}

/// Which container a recording is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// ROS 2 MCAP.
    Mcap,
    /// ROS 2 SQLite3 bag.
    Sqlite,
    /// ROS 1 bag v2.0.
    Ros1,
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Mcap => "ROS 2 MCAP",
            Self::Sqlite => "ROS 2 SQLite3",
            Self::Ros1 => "ROS 1 bag v2.0",
        })
    }
}

/// A container's message stream.
pub(crate) trait MessageStream {
    /// The next message in file order; `Ok(None)` at the end.
    fn next_message(&mut self) -> Result<Option<RawMessage>, RosError>;
    /// Bytes read so far and in total, for progress.
    fn progress(&self) -> (u64, u64);
}

/// What a container reader found when it opened a file: connections with their definitions, and the
/// stream of messages.
pub(crate) struct Opened {
    pub connections: Vec<Connection>,
    /// Per connection: the message definition text, when the container carries one.
    pub definitions: Vec<Option<String>>,
    pub stream: Box<dyn MessageStream>,
}

/// An open recording.
pub struct Recording {
    path: PathBuf,
    format: Format,
    connections: Vec<Connection>,
    decodable: Vec<bool>,
    definitions: Vec<Option<String>>,
    schemas: Schemas,
    stream: Box<dyn MessageStream>,
    counts: Vec<u64>,
}

/// Magic bytes at the start of each container.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";
const ROS1_MAGIC: &[u8] = b"#ROSBAG V2.0\n";

impl Recording {
    /// Whether `path` looks like a recording (a `.mcap`, `.db3` or `.bag` file, a file starting with one of
    /// their magics, or a rosbag2 folder with `metadata.yaml`) rather than a run directory.
    #[must_use]
    pub fn detect(path: &Path) -> Option<Format> {
        if path.is_dir() {
            return sqlite::bag_dir_format(path);
        }
        let mut head = [0u8; 16];
        let n = std::fs::File::open(path)
            .and_then(|mut f| f.read(&mut head))
            .ok()?;
        let head = &head[..n];
        if head.starts_with(MCAP_MAGIC) {
            Some(Format::Mcap)
        } else if head.starts_with(SQLITE_MAGIC) {
            Some(Format::Sqlite)
        } else if head.starts_with(ROS1_MAGIC) {
            Some(Format::Ros1)
        } else {
            match path.extension().and_then(|e| e.to_str()) {
                Some("mcap") => Some(Format::Mcap),
                Some("db3") => Some(Format::Sqlite),
                Some("bag") => Some(Format::Ros1),
                _ => None,
            }
        }
    }

    /// Opens a recording: an `.mcap`, `.db3` or ROS 1 `.bag` file, or a rosbag2 folder (`metadata.yaml`
    /// with one or more `.mcap` / `.db3` files).
    ///
    /// # Errors
    /// A file that is none of these, cannot be read, or whose connections cannot be read.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, RosError> {
        let path = path.as_ref().to_owned();
        if !path.exists() {
            return Err(RosError::os(
                &path,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
            ));
        }
        let format = Self::detect(&path).ok_or_else(|| {
            RosError::container(
                &path,
                "not a recording (expected .mcap, .db3, .bag or a rosbag2 folder)",
            )
        })?;
        let opened = match format {
            Format::Mcap if path.is_dir() => sqlite::open_dir_mcap(&path)?,
            Format::Mcap => mcap_file::open(&path)?,
            Format::Sqlite => sqlite::open(&path)?,
            Format::Ros1 => rosbag1::open(&path)?,
        };
        let mut schemas = Schemas::default();
        let ros1 = format == Format::Ros1;
        for (c, def) in opened.connections.iter().zip(&opened.definitions) {
            if let Some(text) = def.as_deref().filter(|t| !t.trim().is_empty()) {
                schemas.add_definition(&c.msgtype, text, ros1)?;
            }
        }
        builtin::add_missing(&mut schemas, ros1)?;
        let decodable = opened
            .connections
            .iter()
            .map(|c| schemas.check_complete(&c.msgtype).is_ok())
            .collect();
        let counts = vec![0; opened.connections.len()];
        Ok(Self {
            path,
            format,
            connections: opened.connections,
            decodable,
            definitions: opened.definitions,
            schemas,
            stream: opened.stream,
            counts,
        })
    }

    /// The file or folder.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The container.
    #[must_use]
    pub fn format(&self) -> Format {
        self.format
    }

    /// Every connection (topic) of the recording.
    #[must_use]
    pub fn connections(&self) -> &[Connection] {
        &self.connections
    }

    /// Whether messages of a connection can be decoded (its type's definition is known).
    #[must_use]
    pub fn decodable(&self, connection: usize) -> bool {
        self.decodable.get(connection).copied().unwrap_or(false)
    }

    /// The message definition a connection's container carries, if any.
    #[must_use]
    pub fn definition(&self, connection: usize) -> Option<&str> {
        self.definitions.get(connection)?.as_deref()
    }

    /// The schemas known to this recording (its own definitions, then truss's built-in ones).
    #[must_use]
    pub fn schemas(&self) -> &Schemas {
        &self.schemas
    }

    /// Uses a definition from elsewhere for a type and those it defines (e.g. from the MCAP twin of a
    /// `.db3` bag whose stored definitions are missing or wrong), replacing what the recording said.
    ///
    /// # Errors
    /// A definition that cannot be read.
    pub fn use_definition(&mut self, ty: &str, text: &str) -> Result<(), RosError> {
        self.schemas
            .replace_definition(ty, text, self.format == Format::Ros1)?;
        for (i, c) in self.connections.iter().enumerate() {
            self.decodable[i] = self.schemas.check_complete(&c.msgtype).is_ok();
        }
        Ok(())
    }

    /// The next raw message and its 0-based index on its topic.
    ///
    /// # Errors
    /// A truncated or malformed container (the error names the byte offset).
    pub fn next_message(&mut self) -> Result<Option<(RawMessage, u64)>, RosError> {
        let Some(m) = self.stream.next_message()? else {
            return Ok(None);
        };
        let counter = self.counts.get_mut(m.connection).ok_or_else(|| {
            RosError::container(
                &self.path,
                format!("message on unknown connection {}", m.connection),
            )
        })?;
        let index = *counter;
        *counter += 1;
        Ok(Some((m, index)))
    }

    /// Decodes a raw message with its connection's schema.
    ///
    /// # Errors
    /// [`RosError::Decode`] naming the topic and message index when the bytes do not fit the schema, or
    /// when the type's definition is unknown.
    pub fn decode(&self, message: &RawMessage, index: u64) -> Result<Value, RosError> {
        let c = &self.connections[message.connection];
        decode(&self.schemas, &c.msgtype, c.encoding, &message.data).map_err(|e| mismatch(&c.topic, index, e))
    }

    /// Bytes read so far and in total.
    #[must_use]
    pub fn progress(&self) -> (u64, u64) {
        self.stream.progress()
    }
}

/// A ROS 1 type name `pkg/Type` in ROS 2 spelling `pkg/msg/Type`.
pub(crate) fn ros2_type_name(name: &str) -> String {
    match name.split_once('/') {
        Some((pkg, ty)) if !ty.starts_with("msg/") => format!("{pkg}/msg/{ty}"),
        _ => name.to_owned(),
    }
}

/// Several files of one bag (a split rosbag2) as one: connections merged by topic and type (counts
/// summed), messages file after file.
pub(crate) fn chain(parts: Vec<Opened>) -> Opened {
    let mut connections: Vec<Connection> = Vec::new();
    let mut definitions: Vec<Option<String>> = Vec::new();
    let mut streams = std::collections::VecDeque::new();
    for part in parts {
        let mut remap = Vec::with_capacity(part.connections.len());
        for (c, def) in part.connections.into_iter().zip(part.definitions) {
            let found = connections
                .iter_mut()
                .find(|k| k.topic == c.topic && k.msgtype == c.msgtype);
            if let Some(k) = found {
                k.count = k.count.zip(c.count).map(|(a, b)| a + b);
                remap.push(k.id);
            } else {
                let id = connections.len();
                remap.push(id);
                connections.push(Connection { id, ..c });
                definitions.push(def);
            }
        }
        streams.push_back((part.stream, remap));
    }
    Opened {
        connections,
        definitions,
        stream: Box::new(Chain {
            streams,
            done: (0, 0),
        }),
    }
}

struct Chain {
    streams: std::collections::VecDeque<(Box<dyn MessageStream>, Vec<usize>)>,
    /// Progress of the files already finished.
    done: (u64, u64),
}

impl MessageStream for Chain {
    fn next_message(&mut self) -> Result<Option<RawMessage>, RosError> {
        while let Some((stream, remap)) = self.streams.front_mut() {
            if let Some(mut m) = stream.next_message()? {
                m.connection = remap[m.connection];
                return Ok(Some(m));
            }
            let (read, total) = stream.progress();
            self.done = (self.done.0 + read, self.done.1 + total);
            self.streams.pop_front();
        }
        Ok(None)
    }

    fn progress(&self) -> (u64, u64) {
        let later: u64 = self.streams.iter().skip(1).map(|(s, _)| s.progress().1).sum();
        let (read, total) = self.streams.front().map_or((0, 0), |(s, _)| s.progress());
        (self.done.0 + read, self.done.1 + total + later)
    }
}
