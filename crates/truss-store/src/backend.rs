//! The two database engines behind one small interface: statements with `?` placeholders, rows of
//! [`Value`]s, and transactions. The schema and every query are written once, over this trait.

use crate::StoreError;

/// One cell of a row, or one parameter of a statement.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// SQL NULL.
    Null,
    /// An integer (BIGINT).
    Int(i64),
    /// A float (DOUBLE PRECISION).
    Real(f64),
    /// Text.
    Text(String),
}

impl Value {
    /// The integer, if this is one.
    #[must_use]
    pub fn as_int(&self) -> Option<i64> {
        match self {
            Self::Int(v) => Some(*v),
            _ => None,
        }
    }

    /// The number as a float (integers too), if this is one.
    #[must_use]
    pub fn as_real(&self) -> Option<f64> {
        match self {
            #[allow(clippy::cast_precision_loss)] // counts and ids far below 2^53
            Self::Int(v) => Some(*v as f64),
            Self::Real(v) => Some(*v),
            _ => None,
        }
    }

    /// The text, if this is text.
    #[must_use]
    pub fn as_text(&self) -> Option<&str> {
        match self {
            Self::Text(s) => Some(s),
            _ => None,
        }
    }
}

impl From<i64> for Value {
    fn from(v: i64) -> Self {
        Self::Int(v)
    }
}

impl From<f64> for Value {
    fn from(v: f64) -> Self {
        Self::Real(v)
    }
}

impl From<&str> for Value {
    fn from(v: &str) -> Self {
        Self::Text(v.to_owned())
    }
}

impl From<Option<&str>> for Value {
    fn from(v: Option<&str>) -> Self {
        v.map_or(Self::Null, Self::from)
    }
}

/// The rows a query returned, with its column names.
#[derive(Debug, Clone, Default)]
pub struct Rows {
    /// Column names, in order.
    pub columns: Vec<String>,
    /// The rows.
    pub rows: Vec<Vec<Value>>,
}

/// Which engine a store runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// SQLite, one file (embedded).
    Sqlite,
    /// PostgreSQL, a server many robots share.
    Postgres,
}

/// A connection to one engine.
pub(crate) trait Backend: Send {
    /// The engine.
    fn engine(&self) -> Engine;
    /// Runs statements separated by `;`, without parameters.
    fn batch(&mut self, sql: &str) -> Result<(), StoreError>;
    /// Runs one statement with `?` placeholders; the number of rows changed.
    fn execute(&mut self, sql: &str, params: &[Value]) -> Result<u64, StoreError>;
    /// Runs one query with `?` placeholders.
    fn query(&mut self, sql: &str, params: &[Value]) -> Result<Rows, StoreError>;
    /// Starts a write transaction (SQLite takes the write lock at once, so that waiting writers queue on
    /// the busy timeout instead of failing on an upgrade).
    fn begin(&mut self) -> Result<(), StoreError>;
    /// Holds `key` until the transaction ends (PostgreSQL: an advisory lock; SQLite: the write lock
    /// `begin` took already serialises writers).
    fn lock(&mut self, key: i64) -> Result<(), StoreError>;
    /// Whether a table of this name exists.
    fn table_exists(&mut self, name: &str) -> Result<bool, StoreError>;
    /// The column type of an auto-numbered primary key.
    fn id_column(&self) -> &'static str;
}
