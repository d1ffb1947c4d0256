//! The PostgreSQL backend (feature `postgres`): the sync `postgres` client, one connection per store.
//! Parameters are converted to each placeholder's declared type, so the shared queries need no casts.

use postgres::types::{ToSql, Type};
use postgres::{Client, NoTls};

use crate::StoreError;
use crate::backend::{Backend, Engine, Rows, Value};

/// A connection to a PostgreSQL server.
pub(crate) struct Postgres {
    client: Client,
    location: String,
}

impl Postgres {
    /// Connects to `url` (`postgres://user@host:port/db`, or `?host=/socket/dir`); `location` is the
    /// URL without its password, for messages.
    pub fn connect(url: &str, location: &str) -> Result<Self, StoreError> {
        let client = Client::connect(url, NoTls).map_err(|e| StoreError::db(location, chain(&e)))?;
        Ok(Self {
            client,
            location: location.to_owned(),
        })
    }

    fn err(&self, e: &postgres::Error) -> StoreError {
        // The server's message (with its detail) reads better than the client's "db error".
        let message = e
            .as_db_error()
            .map_or_else(|| chain(e), |d| d.message().to_owned());
        StoreError::db(&self.location, message)
    }
}

/// A client error with its cause ("error connecting to server: Connection refused (os error 111)"):
/// the client's own message alone does not say what went wrong.
fn chain(e: &postgres::Error) -> String {
    match std::error::Error::source(e) {
        Some(cause) => format!("{e}: {cause}"),
        None => e.to_string(),
    }
}

/// `?` placeholders as PostgreSQL's `$1`, `$2`, ... (the store's SQL has no `?` inside literals).
fn numbered(sql: &str) -> String {
    let mut out = String::with_capacity(sql.len() + 8);
    let mut n = 0;
    for c in sql.chars() {
        if c == '?' {
            n += 1;
            out.push('$');
            out.push_str(&n.to_string());
        } else {
            out.push(c);
        }
    }
    out
}

/// `v` as the Rust type that PostgreSQL's `ty` accepts.
fn param(v: &Value, ty: &Type) -> Result<Box<dyn ToSql + Sync>, String> {
    let bad = || format!("a {v:?} cannot be a {ty} parameter");
    Ok(match (ty, v) {
        (&Type::INT8, Value::Null) => Box::new(None::<i64>),
        (&Type::INT4, Value::Null) => Box::new(None::<i32>),
        (&Type::FLOAT8, Value::Null) => Box::new(None::<f64>),
        (_, Value::Null) => Box::new(None::<String>),
        (&Type::INT8, Value::Int(i)) => Box::new(*i),
        (&Type::INT4, Value::Int(i)) => Box::new(i32::try_from(*i).map_err(|_| bad())?),
        (&Type::FLOAT8, Value::Int(i)) => Box::new(Value::Int(*i).as_real().ok_or_else(bad)?),
        (&Type::FLOAT8, Value::Real(f)) => Box::new(*f),
        // TEXT, VARCHAR, NAME (the catalogue's names): the client checks the rest.
        (_, Value::Text(s)) => Box::new(s.clone()),
        _ => return Err(bad()),
    })
}

/// One cell of a result as a [`Value`].
fn cell(row: &postgres::Row, i: usize) -> Result<Value, postgres::Error> {
    let ty = row.columns()[i].type_();
    Ok(match *ty {
        Type::INT8 => row.try_get::<_, Option<i64>>(i)?.map_or(Value::Null, Value::Int),
        Type::INT4 => row
            .try_get::<_, Option<i32>>(i)?
            .map_or(Value::Null, |v| Value::Int(i64::from(v))),
        Type::INT2 => row
            .try_get::<_, Option<i16>>(i)?
            .map_or(Value::Null, |v| Value::Int(i64::from(v))),
        Type::FLOAT8 => row.try_get::<_, Option<f64>>(i)?.map_or(Value::Null, Value::Real),
        Type::BOOL => row
            .try_get::<_, Option<bool>>(i)?
            .map_or(Value::Null, |b| Value::Int(i64::from(b))),
        _ => row
            .try_get::<_, Option<String>>(i)?
            .map_or(Value::Null, Value::Text),
    })
}

impl Postgres {
    fn run(&mut self, sql: &str, params: &[Value], query: bool) -> Result<(Rows, u64), StoreError> {
        let stmt = self.client.prepare(&numbered(sql)).map_err(|e| self.err(&e))?;
        let mut boxed = Vec::with_capacity(params.len());
        for (v, ty) in params.iter().zip(stmt.params()) {
            boxed.push(param(v, ty).map_err(|m| StoreError::db(&self.location, m))?);
        }
        let refs: Vec<&(dyn ToSql + Sync)> = boxed.iter().map(AsRef::as_ref).collect();
        if !query {
            let n = self.client.execute(&stmt, &refs).map_err(|e| self.err(&e))?;
            return Ok((Rows::default(), n));
        }
        let columns = stmt.columns().iter().map(|c| c.name().to_owned()).collect();
        let found = self.client.query(&stmt, &refs).map_err(|e| self.err(&e))?;
        let mut rows = Vec::with_capacity(found.len());
        for r in &found {
            let mut out = Vec::with_capacity(r.len());
            for i in 0..r.len() {
                out.push(cell(r, i).map_err(|e| self.err(&e))?);
            }
            rows.push(out);
        }
        Ok((Rows { columns, rows }, 0))
    }
}

impl Backend for Postgres {
    fn engine(&self) -> Engine {
        Engine::Postgres
    }

    fn batch(&mut self, sql: &str) -> Result<(), StoreError> {
        self.client.batch_execute(sql).map_err(|e| self.err(&e))
    }

    fn execute(&mut self, sql: &str, params: &[Value]) -> Result<u64, StoreError> {
        Ok(self.run(sql, params, false)?.1)
    }

    fn query(&mut self, sql: &str, params: &[Value]) -> Result<Rows, StoreError> {
        Ok(self.run(sql, params, true)?.0)
    }

    fn begin(&mut self) -> Result<(), StoreError> {
        self.batch("BEGIN")
    }

    fn lock(&mut self, key: i64) -> Result<(), StoreError> {
        self.execute("SELECT pg_advisory_xact_lock(?)", &[Value::Int(key)])
            .map(|_| ())
    }

    fn table_exists(&mut self, name: &str) -> Result<bool, StoreError> {
        let r = self.query(
            "SELECT COUNT(*) FROM information_schema.tables WHERE table_schema = current_schema() AND table_name = ?",
            &[Value::from(name)],
        )?;
        Ok(r.rows.first().and_then(|r| r.first()).and_then(Value::as_int) == Some(1))
    }

    fn id_column(&self) -> &'static str {
        "BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY"
    }
}

#[cfg(test)]
mod tests {
    use super::numbered;

    #[test]
    fn placeholders_are_numbered_in_order() {
        assert_eq!(numbered("a = ? AND b IN (?, ?)"), "a = $1 AND b IN ($2, $3)");
    }
}
