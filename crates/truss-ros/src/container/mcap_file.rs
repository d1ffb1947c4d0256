//! ROS 2 MCAP files through the `mcap` crate's sans-io readers: the summary (channels, schemas, counts)
//! when the file has one, else one streaming pass for the channels; then the messages, chunk by chunk.

use std::collections::HashMap;
use std::fs::File;
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};

use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader};

use super::{Connection, MessageStream, Opened, RawMessage};
use crate::RosError;
use crate::decode::Encoding;

/// Largest record the reader accepts (a 4K 16-bit image is 25 MB; chunks hold a few frames).
const RECORD_LIMIT: usize = 1 << 30;

pub(crate) fn open(path: &Path) -> Result<Opened, RosError> {
    let mut file = File::open(path).map_err(|e| RosError::os(path, e))?;
    let size = file.metadata().map_err(|e| RosError::os(path, e))?.len();
    let table = match read_summary(&mut file) {
        Some(summary) if !summary.channels.is_empty() => Table::from_summary(&summary),
        _ => scan_channels(path, size)?,
    };
    let stream = McapStream::new(path, size, table.by_channel.clone())?;
    Ok(Opened {
        connections: table.connections,
        definitions: table.definitions,
        stream: Box::new(stream),
    })
}

/// Channels found in a file: connections, definitions, and MCAP channel id → connection index.
#[derive(Default)]
struct Table {
    connections: Vec<Connection>,
    definitions: Vec<Option<String>>,
    by_channel: HashMap<u16, usize>,
}

impl Table {
    fn add(
        &mut self,
        channel: u16,
        topic: &str,
        encoding: &str,
        schema: Option<(&str, &str, &[u8])>,
        count: Option<u64>,
    ) {
        if self.by_channel.contains_key(&channel) {
            return;
        }
        let (msgtype, definition) = match schema {
            Some((name, schema_encoding, data)) => (
                name.to_owned(),
                matches!(schema_encoding, "ros2msg" | "ros1msg")
                    .then(|| String::from_utf8_lossy(data).into_owned()),
            ),
            None => (String::new(), None),
        };
        let encoding = if encoding == "ros1" {
            Encoding::Ros1
        } else {
            Encoding::Cdr
        };
        let id = self.connections.len();
        self.by_channel.insert(channel, id);
        self.connections.push(Connection {
            id,
            topic: topic.to_owned(),
            msgtype: super::ros2_type_name(&msgtype),
            encoding,
            count,
        });
        self.definitions.push(definition);
    }

    fn from_summary(summary: &mcap::Summary) -> Self {
        let mut table = Self::default();
        let mut ids: Vec<u16> = summary.channels.keys().copied().collect();
        ids.sort_unstable();
        for id in ids {
            let c = &summary.channels[&id];
            let count = summary
                .stats
                .as_ref()
                .and_then(|s| s.channel_message_counts.get(&id).copied());
            let schema = c
                .schema
                .as_ref()
                .map(|s| (s.name.as_str(), s.encoding.as_str(), s.data.as_ref()));
            table.add(id, &c.topic, &c.message_encoding, schema, count);
        }
        table
    }
}

/// The summary section, when the file has a valid one (a truncated file has none).
fn read_summary(file: &mut File) -> Option<mcap::Summary> {
    if !summary_lengths_fit(file)? {
        return None;
    }
    file.rewind().ok()?;
    let mut reader = SummaryReader::new();
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need)).ok()?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).ok()?;
                reader.notify_seeked(pos);
            }
        }
    }
    reader.finish()
}

/// Bytes from the footer record's start to the file's end: opcode, length, summary start, summary offset
/// start, summary CRC, then the closing magic.
const FOOTER_AND_MAGIC: u64 = 1 + 8 + 8 + 8 + 4 + 8;

/// Whether every schema and channel record of the summary section has length fields within itself
/// (`Some(true)` also for a file without a summary): `mcap`'s summary reader parses them itself and
/// reserves what a length field says first. `None` where the footer cannot be read.
fn summary_lengths_fit(file: &mut File) -> Option<bool> {
    use std::io::SeekFrom;
    let len = file.seek(SeekFrom::End(0)).ok()?;
    let footer_at = len.checked_sub(FOOTER_AND_MAGIC)?;
    file.seek(SeekFrom::Start(footer_at)).ok()?;
    let mut footer = [0u8; 29];
    file.read_exact(&mut footer).ok()?;
    let summary_start = u64::from_le_bytes(footer[9..17].try_into().ok()?);
    if summary_start == 0 {
        return Some(true);
    }
    let size = footer_at.checked_sub(summary_start)?;
    file.seek(SeekFrom::Start(summary_start)).ok()?;
    let mut bytes = vec![0u8; usize::try_from(size).ok()?];
    file.read_exact(&mut bytes).ok()?;
    let mut pos = 0usize;
    while let Some(head) = bytes.get(pos..pos + 9) {
        let body_len = usize::try_from(u64::from_le_bytes(head[1..9].try_into().ok()?)).ok()?;
        let Some(body) = (pos + 9)
            .checked_add(body_len)
            .and_then(|end| bytes.get(pos + 9..end))
        else {
            return Some(false);
        };
        if matches!(head[0], op::SCHEMA | op::CHANNEL) && parse_used(head[0], body).is_err() {
            return Some(false);
        }
        pos += 9 + body_len;
    }
    Some(true)
}

/// A file without summary: one pass over every record for the channels (memory: one chunk). A pass that
/// breaks (truncated file) keeps the channels found before the break; the message pass reports the error.
fn scan_channels(path: &Path, size: u64) -> Result<Table, RosError> {
    let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
    let mut table = Table::default();
    let mut counts: HashMap<u16, u64> = HashMap::new();
    let mut order = Vec::new();
    let mut channels = HashMap::new();
    let mut pass = Pass::open(path, size)?;
    let mut on_record = |op: u8, data: &[u8]| {
        match parse_used(op, data) {
            Ok(mcap::records::Record::Schema { header, data }) => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Ok(mcap::records::Record::Channel(c)) => {
                // A channel record may repeat (chunked files restate it); its first sighting orders it.
                let id = c.id;
                if channels.insert(id, c).is_none() {
                    order.push(id);
                }
            }
            Ok(mcap::records::Record::Message { header, .. }) => {
                *counts.entry(header.channel_id).or_default() += 1;
            }
            _ => {}
        }
        None::<()>
    };
    let _ = pass.next_record(&mut on_record);
    for id in order {
        let c = &channels[&id];
        let schema = schemas
            .get(&c.schema_id)
            .map(|(n, e, d)| (n.as_str(), e.as_str(), d.as_slice()));
        table.add(
            id,
            &c.topic,
            &c.message_encoding,
            schema,
            Some(counts.get(&id).copied().unwrap_or(0)),
        );
    }
    Ok(table)
}

/// MCAP opcodes of the records truss reads (the spec's numbering).
mod op {
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
}

/// `mcap::parse_record` for the records truss reads (schemas, channels, messages), other records skipped
/// unparsed. A schema or channel whose length fields point past the record is an error before `mcap`
/// parses it: its parser reserves what a length field says first (a 9 KB fuzzed file asked for 3.5 GB).
fn parse_used(op: u8, data: &[u8]) -> Result<mcap::records::Record<'_>, String> {
    let fits = match op {
        op::MESSAGE => true,
        // id, name, encoding, data.
        op::SCHEMA => Fields::at(data, 2).string().string().bytes().fits(),
        // id, schema id, topic, message encoding, metadata (a byte-length-prefixed string map).
        op::CHANNEL => Fields::at(data, 4).string().string().string_map().fits(),
        _ => {
            return Ok(mcap::records::Record::Unknown {
                opcode: op,
                data: std::borrow::Cow::Borrowed(&[]),
            });
        }
    };
    if !fits {
        return Err(format!(
            "a {} record whose length fields point past its end",
            if op == op::SCHEMA { "schema" } else { "channel" }
        ));
    }
    mcap::parse_record(op, data).map_err(|e| e.to_string())
}

/// Walks a record's u32-length-prefixed fields, checking each lies within the record.
#[derive(Clone, Copy)]
struct Fields<'a> {
    data: &'a [u8],
    pos: Option<usize>,
}

impl<'a> Fields<'a> {
    fn at(data: &'a [u8], pos: usize) -> Self {
        Self {
            data,
            pos: (pos <= data.len()).then_some(pos),
        }
    }

    /// A u32 length and that many bytes (strings, byte arrays and maps are all laid out so).
    fn bytes(mut self) -> Self {
        self.pos = self.pos.and_then(|p| {
            let len = u32::from_le_bytes(self.data.get(p..p + 4)?.try_into().ok()?) as usize;
            let end = (p + 4).checked_add(len)?;
            (end <= self.data.len()).then_some(end)
        });
        self
    }

    fn string(self) -> Self {
        self.bytes()
    }

    /// A u32 byte length, then key and value strings filling exactly that many bytes.
    fn string_map(self) -> Self {
        let Some(start) = self.pos else { return self };
        let end = self.bytes().pos;
        let mut inner = Fields {
            data: self.data.get(..end.unwrap_or(0)).unwrap_or_default(),
            pos: end.map(|_| start + 4),
        };
        while let (Some(p), Some(e)) = (inner.pos, end) {
            if p >= e {
                break;
            }
            inner = inner.string().string();
        }
        Fields {
            data: self.data,
            pos: if inner.pos == end { end } else { None },
        }
    }

    fn fits(&self) -> bool {
        self.pos.is_some()
    }
}

/// One linear pass over the records of a file, decompressing chunks as they come.
struct Pass {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    read: u64,
    size: u64,
}

impl Pass {
    fn open(path: &Path, size: u64) -> Result<Self, RosError> {
        let file = File::open(path).map_err(|e| RosError::os(path, e))?;
        let options = LinearReaderOptions::default().with_record_length_limit(RECORD_LIMIT);
        Ok(Self {
            path: path.to_owned(),
            file,
            reader: LinearReader::new_with_options(options),
            read: 0,
            size,
        })
    }

    /// Runs `f` on each record until it returns a value.
    fn next_record<T>(&mut self, mut f: impl FnMut(u8, &[u8]) -> Option<T>) -> Result<Option<T>, RosError> {
        loop {
            let Some(event) = self.reader.next_event() else {
                return Ok(None);
            };
            let event = match event {
                Ok(e) => e,
                Err(e) => {
                    let at_end = self.read >= self.size;
                    return Err(if at_end {
                        RosError::Truncated {
                            path: self.path.clone(),
                            offset: self.read,
                            message: e.to_string(),
                        }
                    } else {
                        RosError::container(&self.path, format!("{e} (within the first {} bytes)", self.read))
                    });
                }
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let n = self
                        .file
                        .read(self.reader.insert(need))
                        .map_err(|e| RosError::os(&self.path, e))?;
                    self.reader.notify_read(n);
                    self.read += n as u64;
                }
                LinearReadEvent::Record { opcode, data } => {
                    if let Some(t) = f(opcode, data) {
                        return Ok(Some(t));
                    }
                }
            }
        }
    }
}

/// The message pass.
struct McapStream {
    pass: Pass,
    by_channel: HashMap<u16, usize>,
}

impl McapStream {
    fn new(path: &Path, size: u64, by_channel: HashMap<u16, usize>) -> Result<Self, RosError> {
        Ok(Self {
            pass: Pass::open(path, size)?,
            by_channel,
        })
    }
}

impl MessageStream for McapStream {
    fn next_message(&mut self) -> Result<Option<RawMessage>, RosError> {
        let by_channel = &self.by_channel;
        let mut bad = None;
        let found = self.pass.next_record(|op, data| match parse_used(op, data) {
            Ok(mcap::records::Record::Message { header, data }) => {
                let connection = *by_channel.get(&header.channel_id)?;
                Some(RawMessage {
                    connection,
                    log_time_ns: header.log_time,
                    data: data.into_owned(),
                })
            }
            Ok(_) => None,
            Err(e) => {
                bad = Some(e);
                Some(RawMessage {
                    connection: usize::MAX,
                    log_time_ns: 0,
                    data: Vec::new(),
                })
            }
        })?;
        if let Some(e) = bad {
            return Err(RosError::container(&self.pass.path, e));
        }
        Ok(found)
    }

    fn progress(&self) -> (u64, u64) {
        (self.pass.read, self.pass.size)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn field(out: &mut Vec<u8>, bytes: &[u8]) {
        out.extend_from_slice(&u32::try_from(bytes.len()).unwrap().to_le_bytes());
        out.extend_from_slice(bytes);
    }

    /// A channel record: id 1, schema 0, topic, encoding, then the metadata map's bytes as given.
    fn channel(map: &[u8]) -> Vec<u8> {
        let mut r = vec![1, 0, 0, 0];
        field(&mut r, b"/odom");
        field(&mut r, b"cdr");
        field(&mut r, map);
        r
    }

    #[test]
    fn a_channel_whose_lengths_fit_is_parsed() {
        let mut map = Vec::new();
        field(&mut map, b"k");
        field(&mut map, b"v");
        match parse_used(op::CHANNEL, &channel(&map)).unwrap() {
            mcap::records::Record::Channel(c) => {
                assert_eq!((c.topic.as_str(), c.metadata["k"].as_str()), ("/odom", "v"));
            }
            other => panic!("{other:?}"),
        }
        // Records truss does not read are not parsed at all.
        assert!(matches!(
            parse_used(0x0b, &[0xff; 3]),
            Ok(mcap::records::Record::Unknown { .. })
        ));
    }

    /// A file of magic, a summary holding `record` (a channel), a footer pointing at it, and magic.
    fn with_summary(record: &[u8]) -> File {
        let mut b = b"\x89MCAP0\r\n".to_vec();
        b.push(op::CHANNEL);
        b.extend_from_slice(&(record.len() as u64).to_le_bytes());
        b.extend_from_slice(record);
        b.push(0x02);
        b.extend_from_slice(&20u64.to_le_bytes());
        b.extend_from_slice(&8u64.to_le_bytes());
        b.extend_from_slice(&[0u8; 12]);
        b.extend_from_slice(b"\x89MCAP0\r\n");
        let path = std::env::temp_dir().join(format!(
            "truss-mcap-summary-{}-{}",
            std::process::id(),
            record.len()
        ));
        std::fs::write(&path, b).unwrap();
        File::open(path).unwrap()
    }

    /// Found by the `recording` fuzz target again, through the summary: `mcap`'s summary reader parses
    /// channels itself, so a summary whose channel lengths point past the record is not handed to it.
    #[test]
    fn a_summary_with_lengths_past_a_record_is_not_read() {
        let mut good = Vec::new();
        field(&mut good, b"k");
        field(&mut good, b"v");
        assert_eq!(
            summary_lengths_fit(&mut with_summary(&channel(&good))),
            Some(true)
        );
        let mut bad = Vec::new();
        bad.extend_from_slice(&3_817_584_921u32.to_le_bytes());
        bad.extend_from_slice(b"key");
        assert_eq!(
            summary_lengths_fit(&mut with_summary(&channel(&bad))),
            Some(false)
        );
    }

    /// Found by the `recording` fuzz target (out of memory): a metadata string claiming 3.5 GB inside a
    /// small record made `mcap` reserve 3.5 GB before failing.
    #[test]
    fn lengths_past_the_record_are_refused_before_mcap_parses() {
        let mut map = Vec::new();
        map.extend_from_slice(&3_503_345_872u32.to_le_bytes());
        map.extend_from_slice(b"key");
        let e = parse_used(op::CHANNEL, &channel(&map)).unwrap_err();
        assert!(
            e.contains("channel record whose length fields point past its end"),
            "{e}"
        );
        let mut short_topic = vec![1, 0, 0, 0];
        short_topic.extend_from_slice(&100u32.to_le_bytes());
        assert!(parse_used(op::CHANNEL, &short_topic).is_err());
        let mut schema = vec![1, 0];
        field(&mut schema, b"pkg/msg/T");
        field(&mut schema, b"ros2msg");
        schema.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(
            parse_used(op::SCHEMA, &schema)
                .unwrap_err()
                .contains("schema record")
        );
    }
}
