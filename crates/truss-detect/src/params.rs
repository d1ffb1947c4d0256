//! The parameter tables of the detectors that take `key=value` settings ([`crate::ColorConfig`],
//! [`crate::OracleConfig`]): each key written once, with the field it sets and the values it takes, so the
//! spec grammar (`color:step=4,...`), its printed form, validation and serde all read the same table.

use std::fmt;

use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;

use crate::DetectError;

/// The field a key sets, by its type.
pub(crate) enum Field<C> {
    /// A real number.
    F64(fn(&mut C) -> &mut f64),
    /// A real number kept in single precision.
    F32(fn(&mut C) -> &mut f32),
    /// A count.
    U32(fn(&mut C) -> &mut u32),
    /// A count.
    Usize(fn(&mut C) -> &mut usize),
    /// A seed.
    U64(fn(&mut C) -> &mut u64),
}

/// The values a key takes.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Domain {
    /// Any finite number.
    Finite,
    /// Greater than 0.
    Positive,
    /// 0 or more.
    NonNegative,
    /// In `[0, 1]` (probabilities, shares, scores).
    Unit,
    /// A whole number in `[lo, hi]`.
    Whole(u64, u64),
}

impl Domain {
    /// `None` when `v` is in the domain, else what it must be.
    fn check(self, v: f64) -> Option<String> {
        let ok = match self {
            Self::Finite => true,
            Self::Positive => v > 0.0,
            Self::NonNegative => v >= 0.0,
            Self::Unit => (0.0..=1.0).contains(&v),
            Self::Whole(lo, hi) => v.fract() == 0.0 && (lo as f64..=hi as f64).contains(&v),
        };
        (!ok).then(|| match self {
            Self::Finite => "must be finite".into(),
            Self::Positive => "must be > 0".into(),
            Self::NonNegative => "must be >= 0".into(),
            Self::Unit => "must be in [0, 1]".into(),
            Self::Whole(lo, hi) => format!("must be a whole number in [{lo}, {hi}]"),
        })
    }
}

/// One key of a parameter table.
pub(crate) struct Param<C> {
    /// The key, as the spec grammar and settings files spell it.
    pub name: &'static str,
    /// The field it sets.
    pub field: Field<C>,
    /// The values it takes.
    pub domain: Domain,
}

/// A field's value, in the field's own type (so it prints as it was given: `0.3`, not `0.30000001`).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Value {
    F64(f64),
    F32(f32),
    Whole(u64),
}

impl Value {
    fn as_f64(self) -> f64 {
        match self {
            Self::F64(v) => v,
            Self::F32(v) => f64::from(v),
            Self::Whole(v) => v as f64,
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::F64(v) => write!(f, "{v}"),
            Self::F32(v) => write!(f, "{v}"),
            Self::Whole(v) => write!(f, "{v}"),
        }
    }
}

impl<C: Clone> Param<C> {
    /// The field's value in `c`.
    fn get(&self, c: &C) -> Value {
        let mut c = c.clone();
        match self.field {
            Field::F64(f) => Value::F64(*f(&mut c)),
            Field::F32(f) => Value::F32(*f(&mut c)),
            Field::U32(f) => Value::Whole(u64::from(*f(&mut c))),
            Field::Usize(f) => Value::Whole(*f(&mut c) as u64),
            Field::U64(f) => Value::Whole(*f(&mut c)),
        }
    }

    /// `Ok` when `v` is a value of this key, else an error naming the key.
    fn check(&self, v: f64) -> Result<(), String> {
        if !v.is_finite() {
            return Err(format!("{}={v} is not finite", self.name));
        }
        match self.domain.check(v) {
            Some(must) => Err(format!("{}={v} {must}", self.name)),
            None => Ok(()),
        }
    }

    /// Sets the field to `v` after checking it; the error names the key.
    fn set(&self, c: &mut C, v: f64) -> Result<(), String> {
        self.check(v)?;
        // Whole domains are checked above, so the casts below are exact.
        match self.field {
            Field::F64(f) => *f(c) = v,
            Field::F32(f) => *f(c) = v as f32,
            Field::U32(f) => *f(c) = v as u32,
            Field::Usize(f) => *f(c) = v as usize,
            Field::U64(f) => *f(c) = v as u64,
        }
        Ok(())
    }
}

/// A detector's parameter table and the checks across its keys.
pub(crate) struct Table<C: 'static> {
    /// The detector's name in specs (`color`, `oracle`).
    pub detector: &'static str,
    /// Its keys.
    pub params: &'static [Param<C>],
    /// Checks that involve several keys (e.g. a least value below a greatest).
    pub check: fn(&C) -> Result<(), String>,
    /// Keys this detector once took, and where the setting lives now.
    pub moved: &'static [(&'static str, &'static str)],
}

impl<C: Clone + Default> Table<C> {
    /// The keys, comma-separated, for messages.
    pub fn key_list(&self) -> String {
        self.params.iter().map(|p| p.name).collect::<Vec<_>>().join(", ")
    }

    /// The keys in table order.
    pub fn keys(&self) -> impl Iterator<Item = &'static str> {
        self.params.iter().map(|p| p.name)
    }

    /// The key named `name`, or an error listing the keys (or saying where a moved key went).
    fn param(&self, name: &str) -> Result<&Param<C>, String> {
        if let Some((_, now)) = self.moved.iter().find(|(old, _)| *old == name) {
            return Err(format!(
                "{name} is no longer a key of the {} detector; {now}",
                self.detector
            ));
        }
        self.params
            .iter()
            .find(|p| p.name == name)
            .ok_or_else(|| format!("unknown key {name:?}; expected {}", self.key_list()))
    }

    /// The spec error for `spec` (the part after `detector:`).
    fn error(&self, spec: &str, message: String) -> DetectError {
        DetectError::Spec {
            spec: format!("{}:{spec}", self.detector),
            message,
        }
    }

    /// Parses `key=value` pairs separated by commas (blanks ignored); keys not given keep their defaults.
    pub fn parse(&self, spec: &str) -> Result<C, DetectError> {
        let mut c = C::default();
        let mut given: Vec<&str> = Vec::new();
        for pair in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| self.error(spec, format!("{pair:?} is not key=value")))?;
            let (key, value) = (key.trim(), value.trim());
            let param = self.param(key).map_err(|m| self.error(spec, m))?;
            if given.contains(&key) {
                return Err(self.error(spec, format!("{key} is given twice")));
            }
            given.push(key);
            let v: f64 = value
                .parse()
                .map_err(|_| self.error(spec, format!("{key}={value:?} is not a number")))?;
            param.set(&mut c, v).map_err(|m| self.error(spec, m))?;
        }
        (self.check)(&c).map_err(|m| self.error(spec, m))?;
        Ok(c)
    }

    /// Writes every key of `c` as `key=value,...` (what [`Table::parse`] reads back to `c`).
    pub fn write(&self, c: &C, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.params.iter().enumerate() {
            let sep = if i == 0 { "" } else { "," };
            write!(f, "{sep}{}={}", p.name, p.get(c))?;
        }
        Ok(())
    }

    /// Checks every key of `c` against its domain, then the checks across keys.
    pub fn validate(&self, c: &C) -> Result<(), DetectError> {
        let checked = self
            .params
            .iter()
            .try_for_each(|p| p.check(p.get(c).as_f64()))
            .and_then(|()| (self.check)(c));
        checked.map_err(|m| DetectError::Spec {
            spec: self.detector.to_owned(),
            message: m,
        })
    }

    /// Serialises `c` as a map of every key to its value.
    pub fn serialize<S: serde::Serializer>(&self, c: &C, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.params.len()))?;
        for p in self.params {
            match p.get(c) {
                Value::F64(v) => map.serialize_entry(p.name, &v)?,
                Value::F32(v) => map.serialize_entry(p.name, &v)?,
                Value::Whole(v) => map.serialize_entry(p.name, &v)?,
            }
        }
        map.end()
    }

    /// Deserialises a map of keys to numbers: keys not given keep their defaults, unknown keys, keys
    /// given twice and values outside their domain are errors (serde's `deny_unknown_fields, default`).
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(
        &'static self,
        deserializer: D,
    ) -> Result<C, D::Error> {
        deserializer.deserialize_map(TableVisitor(self))
    }
}

/// Reads a map through a [`Table`].
struct TableVisitor<C: 'static>(&'static Table<C>);

impl<'de, C: Clone + Default> Visitor<'de> for TableVisitor<C> {
    type Value = C;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the {} detector's settings, a map of {}",
            self.0.detector,
            self.0.key_list()
        )
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<C, A::Error> {
        let table = self.0;
        let mut c = C::default();
        let mut given: Vec<&'static str> = Vec::new();
        while let Some(key) = map.next_key::<String>()? {
            let param = table.param(&key).map_err(de::Error::custom)?;
            if given.contains(&param.name) {
                return Err(de::Error::custom(format!("{key} is given twice")));
            }
            given.push(param.name);
            let v: f64 = map.next_value()?;
            param.set(&mut c, v).map_err(de::Error::custom)?;
        }
        (table.check)(&c).map_err(de::Error::custom)?;
        Ok(c)
    }
}

/// The items every settings type with a [`Table`] has, written once: `keys()`, `validate()`, `Display`
/// (every key as `key=value,...`, which the type's `parse` reads back) and serde's `Serialize` /
/// `Deserialize` (a map of the same keys). `table_settings!(Type, TABLE)`, beside the type's own `parse`.
macro_rules! table_settings {
    ($ty:ty, $table:expr) => {
        impl $ty {
            /// The keys of the spec grammar and settings files, in the order `Display` writes them.
            pub fn keys() -> impl Iterator<Item = &'static str> {
                $table.keys()
            }

            /// Checks every field as the spec grammar checks its key (for settings built in code).
            ///
            /// # Errors
            /// [`DetectError::Spec`](crate::DetectError::Spec) naming the first key out of range.
            pub fn validate(&self) -> Result<(), crate::DetectError> {
                $table.validate(self)
            }
        }

        impl std::fmt::Display for $ty {
            /// Every key as `key=value,...`, which `parse` reads back to the same settings.
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                $table.write(self, f)
            }
        }

        impl serde::Serialize for $ty {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                $table.serialize(self, serializer)
            }
        }

        impl<'de> serde::Deserialize<'de> for $ty {
            fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                $table.deserialize(deserializer)
            }
        }
    };
}

pub(crate) use table_settings;
