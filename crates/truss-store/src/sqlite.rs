//! The SQLite backend: one file, WAL journal, a busy timeout so that concurrent writers queue.

use std::path::Path;
use std::time::{Duration, Instant};

use rusqlite::types::ValueRef;
use rusqlite::{Connection, ErrorCode, OpenFlags};

use crate::StoreError;
use crate::backend::{Backend, Engine, Rows, Value};

/// How long a writer waits for another's transaction before giving up: a count's transaction takes
/// milliseconds, so 30 s is room for a queue of hundreds of writers.
const BUSY_TIMEOUT: Duration = Duration::from_secs(30);

/// A connection to an SQLite file.
pub(crate) struct Sqlite {
    conn: Connection,
    location: String,
}

impl Sqlite {
    /// Opens (or creates) the file at `path` in WAL mode with the busy timeout.
    pub fn open(path: &Path) -> Result<Self, StoreError> {
        let location = path.display().to_string();
        let flags = OpenFlags::SQLITE_OPEN_READ_WRITE
            | OpenFlags::SQLITE_OPEN_CREATE
            | OpenFlags::SQLITE_OPEN_NO_MUTEX
            | OpenFlags::SQLITE_OPEN_URI;
        let conn = Connection::open_with_flags(path, flags).map_err(|e| map_err(&location, &e))?;
        conn.busy_timeout(BUSY_TIMEOUT)
            .map_err(|e| map_err(&location, &e))?;
        let mut s = Self { conn, location };
        // The journal mode is the first read of the file: a file that is not a database fails here.
        s.set_wal()?;
        s.batch("PRAGMA foreign_keys = ON")?;
        Ok(s)
    }

    /// Switches the file to WAL, retrying while another opener holds the lock. Switching a new file's
    /// journal needs an exclusive lock, and two openers that both read the file first would deadlock
    /// waiting for it, so SQLite answers "database is locked" at once instead of calling the busy
    /// handler: the retry is the busy handler's job done here, up to the same timeout.
    fn set_wal(&mut self) -> Result<(), StoreError> {
        let start = Instant::now();
        loop {
            let tried = self.conn.query_row("PRAGMA journal_mode = WAL", [], |_| Ok(()));
            match tried {
                Err(rusqlite::Error::SqliteFailure(f, _))
                    if f.code == ErrorCode::DatabaseBusy && start.elapsed() < BUSY_TIMEOUT =>
                {
                    std::thread::sleep(WAL_RETRY);
                }
                other => return other.map_err(|e| map_err(&self.location, &e)),
            }
        }
    }
}

/// The pause between tries to switch the journal: a rival opener's switch takes about a millisecond.
const WAL_RETRY: Duration = Duration::from_millis(5);

/// An rusqlite error as the store's, a damaged or foreign file as [`StoreError::Corrupt`].
fn map_err(location: &str, e: &rusqlite::Error) -> StoreError {
    if let rusqlite::Error::SqliteFailure(f, _) = e
        && matches!(f.code, ErrorCode::NotADatabase | ErrorCode::DatabaseCorrupt)
    {
        return StoreError::Corrupt {
            location: location.to_owned(),
            message: e.to_string(),
        };
    }
    StoreError::db(location, e)
}

fn to_sql(v: &Value) -> rusqlite::types::Value {
    match v {
        Value::Null => rusqlite::types::Value::Null,
        Value::Int(i) => rusqlite::types::Value::Integer(*i),
        Value::Real(f) => rusqlite::types::Value::Real(*f),
        Value::Text(s) => rusqlite::types::Value::Text(s.clone()),
    }
}

fn from_sql(v: ValueRef<'_>) -> Value {
    match v {
        ValueRef::Null => Value::Null,
        ValueRef::Integer(i) => Value::Int(i),
        ValueRef::Real(f) => Value::Real(f),
        ValueRef::Text(t) | ValueRef::Blob(t) => Value::Text(String::from_utf8_lossy(t).into_owned()),
    }
}

impl Backend for Sqlite {
    fn engine(&self) -> Engine {
        Engine::Sqlite
    }

    fn batch(&mut self, sql: &str) -> Result<(), StoreError> {
        self.conn
            .execute_batch(sql)
            .map_err(|e| map_err(&self.location, &e))
    }

    fn execute(&mut self, sql: &str, params: &[Value]) -> Result<u64, StoreError> {
        let p: Vec<rusqlite::types::Value> = params.iter().map(to_sql).collect();
        let n = self
            .conn
            .execute(sql, rusqlite::params_from_iter(p))
            .map_err(|e| map_err(&self.location, &e))?;
        Ok(n as u64)
    }

    fn query(&mut self, sql: &str, params: &[Value]) -> Result<Rows, StoreError> {
        let loc = &self.location;
        let mut stmt = self.conn.prepare(sql).map_err(|e| map_err(loc, &e))?;
        let columns: Vec<String> = stmt.column_names().map(str::to_owned).collect();
        let n = columns.len();
        let p: Vec<rusqlite::types::Value> = params.iter().map(to_sql).collect();
        let mut rows = stmt
            .query(rusqlite::params_from_iter(p))
            .map_err(|e| map_err(loc, &e))?;
        let mut out = Vec::new();
        while let Some(row) = rows.next().map_err(|e| map_err(loc, &e))? {
            let mut r = Vec::with_capacity(n);
            for i in 0..n {
                r.push(from_sql(row.get_ref(i).map_err(|e| map_err(loc, &e))?));
            }
            out.push(r);
        }
        Ok(Rows { columns, rows: out })
    }

    fn begin(&mut self) -> Result<(), StoreError> {
        self.batch("BEGIN IMMEDIATE")
    }

    fn lock(&mut self, _key: i64) -> Result<(), StoreError> {
        Ok(())
    }

    fn table_exists(&mut self, name: &str) -> Result<bool, StoreError> {
        let r = self.query(
            "SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND name = ?",
            &[Value::from(name)],
        )?;
        Ok(r.rows.first().and_then(|r| r.first()).and_then(Value::as_int) == Some(1))
    }

    fn id_column(&self) -> &'static str {
        "INTEGER PRIMARY KEY"
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    /// Openers of one new file, all at once: each gets the store (none "database is locked").
    #[test]
    fn openers_racing_on_a_new_file_all_open_it() {
        const OPENERS: usize = 8;
        const ROUNDS: usize = 20;
        let dir = std::env::temp_dir().join(format!("truss-store-race-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for round in 0..ROUNDS {
            let path = dir.join(format!("race-{round}.db"));
            let start = std::sync::Barrier::new(OPENERS);
            std::thread::scope(|s| {
                let openers: Vec<_> = (0..OPENERS)
                    .map(|_| {
                        s.spawn(|| {
                            start.wait();
                            crate::Store::open(&path.display().to_string()).map(|_| ())
                        })
                    })
                    .collect();
                for o in openers {
                    o.join().unwrap().unwrap();
                }
            });
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
