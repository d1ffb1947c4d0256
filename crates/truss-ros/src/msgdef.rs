//! Message definitions (`.msg` text) parsed into schemas a decoder walks.
//!
//! One text format serves both ROS versions: the main type's fields, then each dependency after a line of
//! `=` and `MSG: pkg/Type` — what MCAP `ros2msg` schemas and ROS 1 connection headers hold. Constants
//! (`TYPE NAME=value`) and default values are read past; comments start with `#`.

use std::collections::HashMap;

use crate::RosError;

/// A primitive field type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    /// `bool`.
    Bool,
    /// `int8` (and ROS 1 `byte`).
    I8,
    /// `uint8`, ROS 2 `byte`, `char`.
    U8,
    /// `int16`.
    I16,
    /// `uint16`.
    U16,
    /// `int32`.
    I32,
    /// `uint32`.
    U32,
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
    /// `string` (bounded or not).
    String,
    /// ROS 1 `time`: `uint32 secs, uint32 nsecs`, decoded as `{sec, nanosec}`.
    Time,
    /// ROS 1 `duration`: `int32 secs, int32 nsecs`, decoded as `{sec, nanosec}`.
    Duration,
}

impl Primitive {
    /// The primitive a type name denotes in the given ROS version, if it is one.
    fn parse(name: &str, ros1: bool) -> Option<Self> {
        let base = name.split("<=").next().unwrap_or(name);
        Some(match base {
            "bool" => Self::Bool,
            "int8" => Self::I8,
            "byte" if ros1 => Self::I8,
            "uint8" | "byte" | "char" => Self::U8,
            "int16" => Self::I16,
            "uint16" => Self::U16,
            "int32" => Self::I32,
            "uint32" => Self::U32,
            "int64" => Self::I64,
            "uint64" => Self::U64,
            "float32" => Self::F32,
            "float64" => Self::F64,
            "string" => Self::String,
            "time" if ros1 => Self::Time,
            "duration" if ros1 => Self::Duration,
            _ => return None,
        })
    }

    /// Size in bytes of a fixed-size primitive (0 for strings), which is also its CDR alignment.
    #[must_use]
    pub fn size(self) -> usize {
        match self {
            Self::Bool | Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 | Self::Time | Self::Duration => 8,
            Self::String => 0,
        }
    }
}

/// What a field holds: a primitive or a nested message (by its `pkg/Type` key).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FieldType {
    /// A primitive.
    Primitive(Primitive),
    /// A nested message.
    Message(String),
}

/// How many values a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arity {
    /// One value.
    Single,
    /// `T[N]`: exactly N values, no length on the wire.
    Fixed(usize),
    /// `T[]` or `T[<=N]`: a length, then the values.
    Sequence,
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Field name.
    pub name: String,
    /// Element type.
    pub ty: FieldType,
    /// Single, fixed array or sequence.
    pub arity: Arity,
}

/// Every message type a definition text names, by `pkg/Type` key.
#[derive(Debug, Clone, Default)]
pub struct Schemas {
    types: HashMap<String, Vec<Field>>,
}

/// `pkg/msg/Type` and `pkg/Type` both become `pkg/Type`.
#[must_use]
pub fn type_key(name: &str) -> String {
    name.replace("/msg/", "/")
}

impl Schemas {
    /// The fields of a type, by any spelling of its name.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<&[Field]> {
        self.types.get(&type_key(name)).map(Vec::as_slice)
    }

    /// Whether a type is known.
    #[must_use]
    pub fn contains(&self, name: &str) -> bool {
        self.types.contains_key(&type_key(name))
    }

    /// Adds the types of one definition text whose main type is `main` (`pkg/msg/Type` or `pkg/Type`).
    /// Types already known are kept (the first definition of a name wins).
    ///
    /// # Errors
    /// [`RosError::Definition`] for a line that is not `TYPE NAME [default]`.
    pub fn add_definition(&mut self, main: &str, text: &str, ros1: bool) -> Result<(), RosError> {
        self.read_definition(main, text, ros1, false)
    }

    /// Like [`Schemas::add_definition`], but the text's types replace those already known.
    ///
    /// # Errors
    /// [`RosError::Definition`] for a line that is not `TYPE NAME [default]`.
    pub fn replace_definition(&mut self, main: &str, text: &str, ros1: bool) -> Result<(), RosError> {
        self.read_definition(main, text, ros1, true)
    }

    fn read_definition(&mut self, main: &str, text: &str, ros1: bool, replace: bool) -> Result<(), RosError> {
        let mut current = type_key(main);
        let mut fields = Vec::new();
        for line in text.lines() {
            let line = line.trim();
            if line.starts_with("===") {
                self.insert(std::mem::take(&mut current), std::mem::take(&mut fields), replace);
                continue;
            }
            if let Some(name) = line.strip_prefix("MSG:") {
                current = type_key(name.trim());
                continue;
            }
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            if let Some(field) =
                parse_field(line, &current, ros1).map_err(|message| RosError::Definition {
                    ty: current.clone(),
                    message,
                })?
            {
                fields.push(field);
            }
        }
        self.insert(current, fields, replace);
        Ok(())
    }

    fn insert(&mut self, name: String, fields: Vec<Field>, replace: bool) {
        if name.is_empty() {
            return;
        }
        if replace {
            self.types.insert(name, fields);
        } else {
            self.types.entry(name).or_insert(fields);
        }
    }

    /// Checks that every nested type `name` refers to is known.
    ///
    /// # Errors
    /// [`RosError::Definition`] naming the first unknown type.
    pub fn check_complete(&self, name: &str) -> Result<(), RosError> {
        let mut stack = vec![type_key(name)];
        let mut seen = std::collections::HashSet::new();
        while let Some(ty) = stack.pop() {
            if !seen.insert(ty.clone()) {
                continue;
            }
            let fields = self.types.get(&ty).ok_or_else(|| RosError::Definition {
                ty: ty.clone(),
                message: format!("no definition for {ty}"),
            })?;
            for f in fields {
                if let FieldType::Message(m) = &f.ty {
                    stack.push(m.clone());
                }
            }
        }
        Ok(())
    }
}

/// One line `TYPE NAME [default]` or `TYPE NAME=constant` (→ `None`).
fn parse_field(line: &str, current: &str, ros1: bool) -> Result<Option<Field>, String> {
    let (ty, rest) = line
        .split_once(char::is_whitespace)
        .ok_or_else(|| format!("cannot read the field line {line:?}"))?;
    let rest = rest.trim_start();
    let name_len = rest
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(rest.len());
    if name_len == 0 {
        return Err(format!("no field name in {line:?}"));
    }
    let name = &rest[..name_len];
    if rest[name_len..].trim_start().starts_with('=') {
        return Ok(None);
    }
    let (base, arity) = match ty.find('[') {
        Some(open) => {
            let inner = ty[open + 1..].trim_end_matches(']');
            let arity = if inner.is_empty() || inner.starts_with("<=") {
                Arity::Sequence
            } else {
                Arity::Fixed(inner.parse().map_err(|_| format!("bad array size in {ty:?}"))?)
            };
            (&ty[..open], arity)
        }
        None => (ty, Arity::Single),
    };
    let ty = match Primitive::parse(base, ros1) {
        Some(p) => FieldType::Primitive(p),
        None => FieldType::Message(resolve(base, current, ros1)),
    };
    Ok(Some(Field {
        name: name.to_owned(),
        ty,
        arity,
    }))
}

/// A nested type's key: `Header` is `std_msgs/Header`; a bare name is in the containing type's package.
fn resolve(name: &str, current: &str, ros1: bool) -> String {
    if name.contains('/') {
        return type_key(name);
    }
    if ros1 && name == "Header" {
        return "std_msgs/Header".to_owned();
    }
    let package = current.split('/').next().unwrap_or("");
    format!("{package}/{name}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fields_arrays_constants_and_dependencies() {
        let text = "# c\nint32 A=1\nstring[3] s \"x\"\nBasic[] b\nuint8[<=4] u\nbyte k 5\n\
                    ===\nMSG: pkg/Basic\nfloat64 x\n";
        let mut s = Schemas::default();
        s.add_definition("pkg/msg/Top", text, false).unwrap();
        let top = s.get("pkg/msg/Top").unwrap();
        assert_eq!(top.len(), 4);
        assert_eq!(top[0].arity, Arity::Fixed(3));
        assert_eq!(top[1].ty, FieldType::Message("pkg/Basic".into()));
        assert_eq!(top[2].arity, Arity::Sequence);
        assert_eq!(top[3].ty, FieldType::Primitive(Primitive::U8));
        assert!(s.check_complete("pkg/Top").is_ok());
        assert!(s.get("pkg/Basic").is_some());
    }

    #[test]
    fn ros1_header_and_byte() {
        let mut s = Schemas::default();
        s.add_definition("a/B", "Header header\nbyte b\ntime t\n", true)
            .unwrap();
        let f = s.get("a/B").unwrap();
        assert_eq!(f[0].ty, FieldType::Message("std_msgs/Header".into()));
        assert_eq!(f[1].ty, FieldType::Primitive(Primitive::I8));
        assert!(s.check_complete("a/B").is_err());
    }
}
