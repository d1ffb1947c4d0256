//! Schema-driven decoding of one message: ROS 2 CDR (XCDR1, either endianness) and ROS 1 serialisation.
//!
//! CDR: a 4-byte encapsulation header (`00 01` little-endian, `00 00` big-endian, two option bytes), then
//! the fields, each primitive aligned to its size counted from the end of the header; strings are a
//! `uint32` length (with the terminating NUL) and the bytes; sequences a `uint32` count and the elements;
//! fixed arrays the elements only; an empty message one `uint8`. ROS 1: little-endian, unaligned; strings
//! without NUL; `time` / `duration` two 32-bit words.

use crate::RosError;
use crate::msgdef::{Arity, Field, FieldType, Primitive, Schemas};

/// A decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `bool`.
    Bool(bool),
    /// Signed integers.
    Int(i64),
    /// Unsigned integers.
    UInt(u64),
    /// `float32` (exactly widened) and `float64`.
    Float(f64),
    /// Strings.
    String(String),
    /// `uint8[]` / `uint8[N]` (image data): the bytes as they are.
    Bytes(Vec<u8>),
    /// Any other array.
    Array(Vec<Value>),
    /// A message: its fields in order.
    Struct(Vec<(String, Value)>),
}

impl Value {
    /// A field of a message by name (ROS 1's `K` and ROS 2's `k` alike: exact match first, then ignoring
    /// case).
    #[must_use]
    pub fn field(&self, name: &str) -> Option<&Value> {
        let Self::Struct(fields) = self else {
            return None;
        };
        fields
            .iter()
            .find(|(n, _)| n == name)
            .or_else(|| fields.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)))
            .map(|(_, v)| v)
    }

    /// A number as `f64`.
    #[must_use]
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Self::Int(i) => Some(i as f64),
            Self::UInt(u) => Some(u as f64),
            Self::Float(f) => Some(f),
            _ => None,
        }
    }

    /// An integer as `i64` (unsigned values that fit).
    #[must_use]
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            Self::Int(i) => Some(i),
            Self::UInt(u) => i64::try_from(u).ok(),
            Self::Bool(b) => Some(i64::from(b)),
            _ => None,
        }
    }

    /// A string.
    #[must_use]
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Self::String(s) => Some(s),
            _ => None,
        }
    }

    /// The value as JSON (bytes as a list of numbers; non-finite floats as the strings `nan`, `inf`,
    /// `-inf`), the form the golden files hold.
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value as J;
        match self {
            Self::Bool(b) => J::Bool(*b),
            Self::Int(i) => J::from(*i),
            Self::UInt(u) => J::from(*u),
            Self::Float(f) if f.is_finite() => J::from(*f),
            Self::Float(f) => J::String(
                if f.is_nan() {
                    "nan"
                } else if *f > 0.0 {
                    "inf"
                } else {
                    "-inf"
                }
                .to_owned(),
            ),
            Self::String(s) => J::String(s.clone()),
            Self::Bytes(b) => J::Array(b.iter().map(|&x| J::from(x)).collect()),
            Self::Array(a) => J::Array(a.iter().map(Self::to_json).collect()),
            Self::Struct(fields) => J::Object(fields.iter().map(|(n, v)| (n.clone(), v.to_json())).collect()),
        }
    }
}

/// The wire format of a connection's messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// ROS 2 CDR.
    Cdr,
    /// ROS 1 serialisation.
    Ros1,
}

/// CDR's padding after the last field is at most this many bytes; more left over means the schema is not
/// the one the message was written with.
const CDR_MAX_TRAILING: usize = 7;

/// Decodes one message of type `ty`.
///
/// # Errors
/// [`RosError::Decode`] when the bytes do not fit the schema (too short, bad header, bad UTF-8, bytes left
/// over): the caller adds topic and message index.
pub fn decode(schemas: &Schemas, ty: &str, encoding: Encoding, data: &[u8]) -> Result<Value, String> {
    let mut c = match encoding {
        Encoding::Cdr => {
            if data.len() < 4 {
                return Err("shorter than the CDR header".to_owned());
            }
            let big = match data[1] {
                0 | 2 => true,
                1 | 3 => false,
                other => return Err(format!("unknown CDR representation {other}")),
            };
            Cursor {
                data,
                pos: 4,
                origin: 4,
                big,
                cdr: true,
            }
        }
        Encoding::Ros1 => Cursor {
            data,
            pos: 0,
            origin: 0,
            big: false,
            cdr: false,
        },
    };
    let value = c.message(schemas, ty, 0)?;
    let left = data.len() - c.pos;
    let allowed = if c.cdr { CDR_MAX_TRAILING } else { 0 };
    if left > allowed {
        return Err(format!("{left} bytes left after the last field of {ty}"));
    }
    Ok(value)
}

/// The field rosidl adds to an empty ROS 2 message.
const EMPTY_MEMBER: &str = "structure_needs_at_least_one_member";

/// Nesting deeper than this is a definition that refers to itself.
const MAX_DEPTH: usize = 64;

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    origin: usize,
    big: bool,
    cdr: bool,
}

impl Cursor<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or_else(|| {
                format!(
                    "needs {n} bytes at offset {}, message has {}",
                    self.pos,
                    self.data.len()
                )
            })?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn align(&mut self, n: usize) -> Result<(), String> {
        if self.cdr && n > 1 {
            let rel = self.pos - self.origin;
            let pad = (n - rel % n) % n;
            self.take(pad)?;
        }
        Ok(())
    }

    fn fixed<const N: usize>(&mut self) -> Result<[u8; N], String> {
        self.align(N)?;
        let mut b = [0u8; N];
        b.copy_from_slice(self.take(N)?);
        if self.big {
            b.reverse();
        }
        Ok(b)
    }

    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.fixed::<4>()?))
    }

    fn string(&mut self) -> Result<String, String> {
        let n = self.u32()? as usize;
        let cdr = self.cdr;
        let bytes = self.take(n)?;
        let bytes = if cdr {
            bytes.strip_suffix(&[0]).unwrap_or(bytes)
        } else {
            bytes
        };
        String::from_utf8(bytes.to_vec()).map_err(|e| format!("string is not UTF-8: {e}"))
    }

    fn primitive(&mut self, p: Primitive) -> Result<Value, String> {
        Ok(match p {
            Primitive::Bool => Value::Bool(self.take(1)?[0] != 0),
            Primitive::I8 => Value::Int(i64::from(i8::from_le_bytes(self.fixed::<1>()?))),
            Primitive::U8 => Value::UInt(u64::from(self.take(1)?[0])),
            Primitive::I16 => Value::Int(i64::from(i16::from_le_bytes(self.fixed()?))),
            Primitive::U16 => Value::UInt(u64::from(u16::from_le_bytes(self.fixed()?))),
            Primitive::I32 => Value::Int(i64::from(i32::from_le_bytes(self.fixed()?))),
            Primitive::U32 => Value::UInt(u64::from(self.u32()?)),
            Primitive::I64 => Value::Int(i64::from_le_bytes(self.fixed()?)),
            Primitive::U64 => Value::UInt(u64::from_le_bytes(self.fixed()?)),
            Primitive::F32 => Value::Float(f64::from(f32::from_le_bytes(self.fixed()?))),
            Primitive::F64 => Value::Float(f64::from_le_bytes(self.fixed()?)),
            Primitive::String => Value::String(self.string()?),
            Primitive::Time => {
                let sec = u32::from_le_bytes(self.fixed()?);
                let nsec = u32::from_le_bytes(self.fixed()?);
                stamp_value(i64::from(sec), nsec)
            }
            Primitive::Duration => {
                let sec = i32::from_le_bytes(self.fixed()?);
                let nsec = u32::from_le_bytes(self.fixed()?);
                stamp_value(i64::from(sec), nsec)
            }
        })
    }

    fn element(&mut self, schemas: &Schemas, ty: &FieldType, depth: usize) -> Result<Value, String> {
        match ty {
            FieldType::Primitive(p) => self.primitive(*p),
            FieldType::Message(m) => self.message(schemas, m, depth + 1),
        }
    }

    fn field(&mut self, schemas: &Schemas, f: &Field, depth: usize) -> Result<Value, String> {
        let n = match f.arity {
            Arity::Single => return self.element(schemas, &f.ty, depth),
            Arity::Fixed(n) => n,
            Arity::Sequence => self.u32()? as usize,
        };
        let min_size = match f.ty {
            FieldType::Primitive(p) => p.size().max(1),
            FieldType::Message(_) => 1,
        };
        if n.saturating_mul(min_size) > self.data.len() - self.pos {
            return Err(format!(
                "field {} claims {n} elements at offset {}, more than the message holds",
                f.name, self.pos
            ));
        }
        if f.ty == FieldType::Primitive(Primitive::U8) {
            return Ok(Value::Bytes(self.take(n)?.to_vec()));
        }
        let mut items = Vec::with_capacity(n);
        for _ in 0..n {
            items.push(self.element(schemas, &f.ty, depth)?);
        }
        Ok(Value::Array(items))
    }

    fn message(&mut self, schemas: &Schemas, ty: &str, depth: usize) -> Result<Value, String> {
        if depth > MAX_DEPTH {
            return Err(format!("{ty} nests deeper than {MAX_DEPTH}"));
        }
        let fields = schemas.get(ty).ok_or_else(|| format!("no definition for {ty}"))?;
        if fields.is_empty() {
            // rosidl gives an empty ROS 2 message one octet, under this name.
            if self.cdr {
                let b = self.take(1)?[0];
                return Ok(Value::Struct(vec![(
                    EMPTY_MEMBER.to_owned(),
                    Value::UInt(u64::from(b)),
                )]));
            }
            return Ok(Value::Struct(Vec::new()));
        }
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            let v = self
                .field(schemas, f, depth)
                .map_err(|e| format!("{ty}.{}: {e}", f.name))?;
            out.push((f.name.clone(), v));
        }
        Ok(Value::Struct(out))
    }
}

fn stamp_value(sec: i64, nanosec: u32) -> Value {
    Value::Struct(vec![
        ("sec".to_owned(), Value::Int(sec)),
        ("nanosec".to_owned(), Value::UInt(u64::from(nanosec))),
    ])
}

/// Wraps a decode failure with where it happened.
pub(crate) fn mismatch(topic: &str, index: u64, message: String) -> RosError {
    RosError::Decode {
        topic: topic.to_owned(),
        index,
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schemas(text: &str, ros1: bool) -> Schemas {
        let mut s = Schemas::default();
        s.add_definition("t/T", text, ros1).unwrap();
        s
    }

    #[test]
    fn cdr_aligns_from_the_payload_start() {
        let s = schemas("uint8 a\nfloat64 b\nstring c\nint16[] d\n", false);
        let mut data = vec![0, 1, 0, 0, 7];
        data.extend([0; 7]);
        data.extend(2.5f64.to_le_bytes());
        data.extend(3u32.to_le_bytes());
        data.extend(b"hi\0");
        data.push(0); // pad to 4 for the sequence length
        data.extend(2u32.to_le_bytes());
        data.extend((-3i16).to_le_bytes());
        data.extend(4i16.to_le_bytes());
        let v = decode(&s, "t/T", Encoding::Cdr, &data).unwrap();
        assert_eq!(v.field("a"), Some(&Value::UInt(7)));
        assert_eq!(v.field("b"), Some(&Value::Float(2.5)));
        assert_eq!(v.field("c"), Some(&Value::String("hi".into())));
        assert_eq!(
            v.field("d"),
            Some(&Value::Array(vec![Value::Int(-3), Value::Int(4)]))
        );
    }

    #[test]
    fn cdr_big_endian() {
        let s = schemas("uint32 a\n", false);
        let v = decode(&s, "t/T", Encoding::Cdr, &[0, 0, 0, 0, 0, 0, 1, 2]).unwrap();
        assert_eq!(v.field("a"), Some(&Value::UInt(258)));
    }

    #[test]
    fn short_or_long_messages_are_refused() {
        let s = schemas("uint32 a\n", true);
        assert!(decode(&s, "t/T", Encoding::Ros1, &[1, 2, 3]).is_err());
        assert!(decode(&s, "t/T", Encoding::Ros1, &[1, 2, 3, 4, 5]).is_err());
        let v = decode(&s, "t/T", Encoding::Ros1, &[1, 0, 0, 0]).unwrap();
        assert_eq!(v.field("a").and_then(Value::as_i64), Some(1));
        let huge = [255u8; 8];
        let s = schemas("uint32[] a\n", true);
        assert!(decode(&s, "t/T", Encoding::Ros1, &huge).is_err());
    }
}
