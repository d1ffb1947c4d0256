//! ROS 1 bags, format 2.0: records of a header (`name=value` fields) and data; messages inside chunks
//! (uncompressed, bz2 or lz4 frames); connections and per-chunk counts in the index after `index_pos`.
//! Read front to back with one chunk in memory; a bag without a valid index (cut short, still being
//! recorded) is scanned once for its connections.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::{Connection, MessageStream, Opened, RawMessage};
use crate::RosError;
use crate::decode::Encoding;

const OP_MESSAGE: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_CHUNK: u8 = 0x05;
const OP_CHUNK_INFO: u8 = 0x06;
const OP_CONNECTION: u8 = 0x07;
const MAGIC_LEN: u64 = 13;
/// A record header or chunk larger than this is a corrupt length, not data.
const MAX_RECORD: u32 = 1 << 30;

/// A record header's fields.
struct Header(Vec<(String, Vec<u8>)>);

impl Header {
    fn parse(bytes: &[u8]) -> Result<Self, String> {
        let mut fields = Vec::new();
        let mut rest = bytes;
        while !rest.is_empty() {
            if rest.len() < 4 {
                return Err("record header field is cut".to_owned());
            }
            let n = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]) as usize;
            let field = rest
                .get(4..4 + n)
                .ok_or("record header field is longer than its header")?;
            let eq = field
                .iter()
                .position(|&b| b == b'=')
                .ok_or("record header field without '='")?;
            fields.push((
                String::from_utf8_lossy(&field[..eq]).into_owned(),
                field[eq + 1..].to_vec(),
            ));
            rest = &rest[4 + n..];
        }
        Ok(Self(fields))
    }

    fn get(&self, name: &str) -> Option<&[u8]> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice())
    }

    fn op(&self) -> Option<u8> {
        self.get("op").and_then(|v| v.first().copied())
    }

    fn u32(&self, name: &str) -> Option<u32> {
        self.get(name)
            .and_then(|v| v.get(..4))
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u64(&self, name: &str) -> Option<u64> {
        let b = self.get(name)?.get(..8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Some(u64::from_le_bytes(a))
    }

    fn string(&self, name: &str) -> Option<String> {
        self.get(name).map(|v| String::from_utf8_lossy(v).into_owned())
    }
}

/// Reads one record from a byte source: `(header, data)`, `None` at a clean end.
fn read_record(r: &mut impl Read) -> Result<Option<(Header, Vec<u8>)>, String> {
    let mut len = [0u8; 4];
    match read_full(r, &mut len)? {
        0 => return Ok(None),
        4 => {}
        _ => return Err("record header length is cut".to_owned()),
    }
    let header = read_block(r, u32::from_le_bytes(len), "record header")?;
    let header = Header::parse(&header)?;
    if read_full(r, &mut len)? != 4 {
        return Err("record data length is cut".to_owned());
    }
    let data = read_block(r, u32::from_le_bytes(len), "record data")?;
    Ok(Some((header, data)))
}

fn read_block(r: &mut impl Read, n: u32, what: &str) -> Result<Vec<u8>, String> {
    if n > MAX_RECORD {
        return Err(format!("{what} claims {n} bytes"));
    }
    let mut buf = vec![0u8; n as usize];
    if read_full(r, &mut buf)? != buf.len() {
        return Err(format!("{what} is cut"));
    }
    Ok(buf)
}

fn read_full(r: &mut impl Read, buf: &mut [u8]) -> Result<usize, String> {
    let mut filled = 0;
    while filled < buf.len() {
        match r.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e.to_string()),
        }
    }
    Ok(filled)
}

/// Counts the bytes read through it.
struct Counted<R> {
    inner: R,
    pos: u64,
}

impl<R: Read> Read for Counted<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.pos += n as u64;
        Ok(n)
    }
}

/// Connections by their bag id, with definitions.
#[derive(Default)]
struct Table {
    connections: Vec<Connection>,
    definitions: Vec<Option<String>>,
    by_id: HashMap<u32, usize>,
}

impl Table {
    fn add(&mut self, header: &Header, data: &[u8]) -> Result<(), String> {
        let id = header.u32("conn").ok_or("connection record without conn")?;
        if self.by_id.contains_key(&id) {
            return Ok(());
        }
        let fields = Header::parse(data)?;
        let topic = header
            .string("topic")
            .or_else(|| fields.string("topic"))
            .unwrap_or_default();
        let index = self.connections.len();
        self.by_id.insert(id, index);
        self.connections.push(Connection {
            id: index,
            topic,
            msgtype: super::ros2_type_name(&fields.string("type").unwrap_or_default()),
            encoding: Encoding::Ros1,
            count: None,
        });
        self.definitions.push(fields.string("message_definition"));
        Ok(())
    }
}

pub(crate) fn open(path: &Path) -> Result<Opened, RosError> {
    let file = File::open(path).map_err(|e| RosError::os(path, e))?;
    let size = file.metadata().map_err(|e| RosError::os(path, e))?.len();
    let mut r = Counted {
        inner: BufReader::new(file),
        pos: 0,
    };
    let mut magic = [0u8; MAGIC_LEN as usize];
    if read_full(&mut r, &mut magic).map_err(|e| RosError::container(path, e))? != magic.len()
        || &magic != b"#ROSBAG V2.0\n"
    {
        return Err(RosError::container(path, "not a ROS 1 bag v2.0 (bad magic)"));
    }
    let bad = |e: String| RosError::container(path, format!("bag header: {e}"));
    let (header, _) = read_record(&mut r)
        .map_err(bad)?
        .ok_or_else(|| bad("missing".to_owned()))?;
    if header.op() != Some(OP_BAG_HEADER) {
        return Err(RosError::container(
            path,
            "the first record is not the bag header",
        ));
    }
    let index_pos = header.u64("index_pos").unwrap_or(0);
    let data_start = r.pos;
    let table = if index_pos >= data_start && index_pos < size {
        read_index(path, index_pos).or_else(|_| scan(path, data_start))?
    } else {
        scan(path, data_start)?
    };
    let stream = Ros1Stream {
        path: path.to_owned(),
        reader: r,
        size,
        end: if index_pos >= data_start {
            index_pos
        } else {
            u64::MAX
        },
        by_id: table.by_id,
        chunk: Vec::new(),
        chunk_pos: 0,
    };
    Ok(Opened {
        connections: table.connections,
        definitions: table.definitions,
        stream: Box::new(stream),
    })
}

/// The index section: connection records, then chunk info records with per-connection counts.
fn read_index(path: &Path, index_pos: u64) -> Result<Table, RosError> {
    let mut file = BufReader::new(File::open(path).map_err(|e| RosError::os(path, e))?);
    file.seek(SeekFrom::Start(index_pos))
        .map_err(|e| RosError::os(path, e))?;
    let mut table = Table::default();
    let mut counts: HashMap<u32, u64> = HashMap::new();
    let bad = |e: String| RosError::container(path, format!("index: {e}"));
    while let Some((header, data)) = read_record(&mut file).map_err(bad)? {
        match header.op() {
            Some(OP_CONNECTION) => table.add(&header, &data).map_err(bad)?,
            Some(OP_CHUNK_INFO) => {
                for pair in data.chunks_exact(8) {
                    let conn = u32::from_le_bytes([pair[0], pair[1], pair[2], pair[3]]);
                    let n = u32::from_le_bytes([pair[4], pair[5], pair[6], pair[7]]);
                    *counts.entry(conn).or_default() += u64::from(n);
                }
            }
            _ => {}
        }
    }
    for (id, &index) in &table.by_id {
        table.connections[index].count = Some(counts.get(id).copied().unwrap_or(0));
    }
    Ok(table)
}

/// No usable index: every connection record, in chunks or not, up to the end or the first broken record.
fn scan(path: &Path, data_start: u64) -> Result<Table, RosError> {
    let mut file = BufReader::new(File::open(path).map_err(|e| RosError::os(path, e))?);
    file.seek(SeekFrom::Start(data_start))
        .map_err(|e| RosError::os(path, e))?;
    let mut table = Table::default();
    let mut counts: HashMap<u32, u64> = HashMap::new();
    while let Ok(Some((header, data))) = read_record(&mut file) {
        let records = match header.op() {
            Some(OP_CHUNK) => match decompress(&header, &data) {
                Ok(c) => c,
                Err(_) => break,
            },
            _ => {
                if header.op() == Some(OP_CONNECTION) {
                    let _ = table.add(&header, &data);
                }
                continue;
            }
        };
        let mut inner = records.as_slice();
        while let Ok(Some((h, d))) = read_record(&mut inner) {
            match h.op() {
                Some(OP_CONNECTION) => {
                    let _ = table.add(&h, &d);
                }
                Some(OP_MESSAGE) => *counts.entry(h.u32("conn").unwrap_or(u32::MAX)).or_default() += 1,
                _ => {}
            }
        }
    }
    for (id, &index) in &table.by_id {
        table.connections[index].count = Some(counts.get(id).copied().unwrap_or(0));
    }
    Ok(table)
}

fn decompress(header: &Header, data: &[u8]) -> Result<Vec<u8>, String> {
    let size = header.u32("size").ok_or("chunk without size")?;
    if size > MAX_RECORD {
        return Err(format!("chunk claims {size} bytes"));
    }
    let mut out = Vec::with_capacity(size as usize);
    let compression = header.string("compression").unwrap_or_default();
    match compression.as_str() {
        "none" => out.extend_from_slice(data),
        "bz2" => {
            bzip2::read::BzDecoder::new(data)
                .read_to_end(&mut out)
                .map_err(|e| format!("bz2 chunk: {e}"))?;
        }
        "lz4" => {
            lz4::Decoder::new(data)
                .and_then(|mut d| d.read_to_end(&mut out))
                .map_err(|e| format!("lz4 chunk: {e}"))?;
        }
        other => return Err(format!("unknown chunk compression {other:?}")),
    }
    if out.len() != size as usize {
        return Err(format!(
            "chunk decompresses to {} bytes, its header says {size}",
            out.len()
        ));
    }
    Ok(out)
}

struct Ros1Stream {
    path: PathBuf,
    reader: Counted<BufReader<File>>,
    size: u64,
    /// Where the index section starts: no messages beyond.
    end: u64,
    by_id: HashMap<u32, usize>,
    chunk: Vec<u8>,
    chunk_pos: usize,
}

impl Ros1Stream {
    fn message(&self, header: &Header, data: Vec<u8>) -> Option<RawMessage> {
        let connection = *self.by_id.get(&header.u32("conn")?)?;
        let time = header.u64("time").unwrap_or(0);
        let (sec, nsec) = (time & 0xffff_ffff, time >> 32);
        Some(RawMessage {
            connection,
            log_time_ns: sec * 1_000_000_000 + nsec,
            data,
        })
    }
}

impl MessageStream for Ros1Stream {
    fn next_message(&mut self) -> Result<Option<RawMessage>, RosError> {
        loop {
            if self.chunk_pos < self.chunk.len() {
                let mut inner = &self.chunk[self.chunk_pos..];
                let before = inner.len();
                let record = read_record(&mut inner)
                    .map_err(|e| RosError::container(&self.path, format!("inside a chunk: {e}")))?;
                self.chunk_pos += before - inner.len();
                if let Some((h, d)) = record
                    && h.op() == Some(OP_MESSAGE)
                    && let Some(m) = self.message(&h, d)
                {
                    return Ok(Some(m));
                }
                continue;
            }
            let start = self.reader.pos;
            if start >= self.end || start >= self.size {
                return Ok(None);
            }
            let record = read_record(&mut self.reader).map_err(|message| RosError::Truncated {
                path: self.path.clone(),
                offset: start,
                message: format!("the record starting there: {message}"),
            })?;
            let Some((header, data)) = record else {
                return Ok(None);
            };
            match header.op() {
                Some(OP_CHUNK) => {
                    self.chunk = decompress(&header, &data).map_err(|m| {
                        RosError::container(&self.path, format!("chunk at byte {start}: {m}"))
                    })?;
                    self.chunk_pos = 0;
                }
                Some(OP_MESSAGE) => {
                    if let Some(m) = self.message(&header, data) {
                        return Ok(Some(m));
                    }
                }
                _ => {}
            }
        }
    }

    fn progress(&self) -> (u64, u64) {
        (self.reader.pos, self.size)
    }
}
