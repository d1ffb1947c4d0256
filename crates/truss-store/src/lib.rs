//! The season's record: every count in one store, and the report a grower reads.
//!
//! One schema ([`schema`]: numbered migrations applied on open, a version the store checks) on two
//! engines: SQLite, one file and the default (WAL journal and a busy timeout, so several writers on one
//! machine all land), and PostgreSQL (feature `postgres`, a `postgres://` location) for a fleet of robots.
//! A run is written in one transaction ([`Store::add_run`]); one of the same content hash is replaced.
//!
//! ```no_run
//! use truss_store::{RunMeta, RunRecord, Store};
//! let mut store = Store::open("truss.db")?;
//! let meta = RunMeta {
//!     site: "greenhouse".into(),
//!     row: "12-east".into(),
//!     robot: None,
//!     started_at: truss_store::parse_time("2026-05-04")?,
//! };
//! store.add_run(&RunRecord::from_count_dir("count/".as_ref(), meta)?)?;
//! for day in store.row_days(None)? {
//!     println!("{} {}: {} trusses", day.row, day.date, day.trusses);
//! }
//! # Ok::<(), truss_store::StoreError>(())
//! ```

mod backend;
mod error;
mod export;
mod growth;
mod ingest;
pub mod load;
#[cfg(feature = "postgres")]
mod postgres;
mod query;
pub mod report;
pub mod schema;
mod sqlite;
mod svg;
mod synthetic;
mod time;

pub use backend::{Engine, Rows, Value};
pub use error::StoreError;
pub use export::TABLES;
pub use growth::{
    FRUIT_DAYS_FILE, FruitCurve, FruitDay, FruitForecast, GROW_SUMMARY_FILE, GROWTH_FILE, GrowthRecord,
    SeriesForecast,
};
pub use ingest::{Added, FRAME_FILE, FramePicture, RunMeta, RunRecord, WriteStep, content_hash};
pub use query::{Change, RowDay, RunInfo, StoredTruss};
pub use schema::SCHEMA_VERSION;
pub use time::{date_of, format_system_time, format_unix, now, parse_time, unix_seconds};

use backend::Backend;

/// The store a `db` command opens unless told otherwise: `truss.db` in the working directory.
pub const DEFAULT_LOCATION: &str = "truss.db";

/// A results store: an SQLite file or a PostgreSQL database.
pub struct Store {
    db: Box<dyn Backend>,
    location: String,
}

/// Whether `location` names a PostgreSQL database rather than an SQLite file.
#[must_use]
pub fn is_postgres_url(location: &str) -> bool {
    location.starts_with("postgres://") || location.starts_with("postgresql://")
}

/// A `postgres://user:password@host/db` URL without its password, for messages.
fn without_password(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_owned();
    };
    match rest.split_once('@') {
        Some((user, host)) if user.contains(':') => {
            let name = user.split(':').next().unwrap_or("");
            format!("{scheme}://{name}@{host}")
        }
        _ => url.to_owned(),
    }
}

impl Store {
    /// Opens the store at `location` — a `postgres://` / `postgresql://` URL, else an SQLite file path
    /// (created when missing) — and brings its schema up to date.
    ///
    /// # Errors
    /// A file that is not a store ([`StoreError::Corrupt`]), a store of a newer schema
    /// ([`StoreError::NewerSchema`]), a server that cannot be reached, or a URL in a build without the
    /// `postgres` feature.
    pub fn open(location: &str) -> Result<Self, StoreError> {
        Self::open_at(location, SCHEMA_VERSION)
    }

    /// [`Store::open`], migrating no further than `version` (tests of the migrations).
    pub(crate) fn open_at(location: &str, version: i64) -> Result<Self, StoreError> {
        let mut store = Self::connect(location)?;
        schema::migrate(store.db.as_mut(), &store.location, version)?;
        Ok(store)
    }

    fn connect(location: &str) -> Result<Self, StoreError> {
        let shown = without_password(location);
        let db: Box<dyn Backend> = if is_postgres_url(location) {
            #[cfg(feature = "postgres")]
            {
                Box::new(postgres::Postgres::connect(location, &shown)?)
            }
            #[cfg(not(feature = "postgres"))]
            {
                return Err(StoreError::NoPostgres { location: shown });
            }
        } else {
            Box::new(sqlite::Sqlite::open(std::path::Path::new(location))?)
        };
        Ok(Self { db, location: shown })
    }

    /// The store's location as opened (a URL without its password).
    #[must_use]
    pub fn location(&self) -> &str {
        &self.location
    }

    /// The engine behind the store.
    #[must_use]
    pub fn engine(&self) -> Engine {
        self.db.engine()
    }

    /// The store's schema version.
    ///
    /// # Errors
    /// The engine refuses the query.
    pub fn schema_version(&mut self) -> Result<i64, StoreError> {
        Ok(self
            .query_ints("SELECT MAX(version) FROM truss_schema", &[])?
            .first()
            .copied()
            .unwrap_or(0))
    }

    /// Runs `f` in one write transaction: committed when it returns `Ok`, rolled back otherwise.
    pub(crate) fn transaction<T>(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        self.db.begin()?;
        match f(self) {
            Ok(v) => {
                self.db.batch("COMMIT")?;
                Ok(v)
            }
            Err(e) => {
                let _ = self.db.batch("ROLLBACK");
                Err(e)
            }
        }
    }

    /// A read-only query's rows (the store's SQL: `?` placeholders), for tools and tests.
    ///
    /// # Errors
    /// The engine refuses the query.
    pub fn query(&mut self, sql: &str, params: &[Value]) -> Result<Rows, StoreError> {
        self.db.query(sql, params)
    }

    /// The first column of a query's rows, as integers (NULLs skipped).
    pub(crate) fn query_ints(&mut self, sql: &str, params: &[Value]) -> Result<Vec<i64>, StoreError> {
        let rows = self.db.query(sql, params)?;
        Ok(rows
            .rows
            .iter()
            .filter_map(|r| r.first().and_then(Value::as_int))
            .collect())
    }

    /// How many rows `table` holds (0 when the table does not exist: a pipeline's table before it lands).
    ///
    /// # Errors
    /// The engine refuses the query, or `table` is not a plain name.
    pub fn count_rows(&mut self, table: &str) -> Result<i64, StoreError> {
        if !table.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_') {
            return Err(StoreError::invalid(table, "not a table name"));
        }
        if !self.db.table_exists(table)? {
            return Ok(0);
        }
        Ok(self
            .query_ints(&format!("SELECT COUNT(*) FROM {table}"), &[])?
            .first()
            .copied()
            .unwrap_or(0))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn an_older_store_is_migrated_and_keeps_its_rows() {
        let dir = std::env::temp_dir().join(format!("truss-store-migrate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let loc = dir.join("old.db").display().to_string();
        let mut old = Store::open_at(&loc, 1).unwrap();
        assert_eq!(old.schema_version().unwrap(), 1);
        assert_eq!(
            old.count_rows("frames").unwrap(),
            0,
            "migration 2's table is not there yet"
        );
        assert!(!old.db.table_exists("frames").unwrap());
        old.db
            .execute("INSERT INTO sites (name) VALUES (?)", &[Value::from("kept")])
            .unwrap();
        drop(old);
        let mut s = Store::open(&loc).unwrap();
        assert_eq!(s.schema_version().unwrap(), SCHEMA_VERSION);
        assert!(s.db.table_exists("frames").unwrap());
        let sites = s.query("SELECT name FROM sites", &[]).unwrap();
        assert_eq!(sites.rows, vec![vec![Value::from("kept")]]);
        let versions = s
            .query("SELECT version FROM truss_schema ORDER BY version", &[])
            .unwrap();
        let every: Vec<Vec<Value>> = (1..=SCHEMA_VERSION).map(|v| vec![Value::Int(v)]).collect();
        assert_eq!(versions.rows, every, "each migration applied once, in order");
        assert!(s.db.table_exists("grow_series").unwrap(), "migration 3's tables");
    }

    #[test]
    fn urls_lose_their_password_in_messages() {
        assert_eq!(
            without_password("postgres://bot:secret@db:5432/truss"),
            "postgres://bot@db:5432/truss"
        );
        assert_eq!(
            without_password("postgres://bot@db/truss"),
            "postgres://bot@db/truss"
        );
        assert_eq!(without_password("truss.db"), "truss.db");
        assert!(is_postgres_url("postgresql://x") && !is_postgres_url("postgres.db"));
    }
}
