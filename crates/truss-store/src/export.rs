//! `truss db export`: every table as CSV (RFC 4180, a header of column names) and as JSON Lines (one
//! object per row), for spreadsheets and notebooks.

use std::io::Write as _;
use std::path::Path;

use crate::backend::Value;
use crate::{Store, StoreError};

/// The tables, each with the order its rows are exported in.
pub const TABLES: [(&str, &str); 10] = [
    ("truss_schema", "version"),
    ("sites", "id"),
    ("rows", "id"),
    ("runs", "id"),
    ("trusses", "run_id, truss_id"),
    ("fruits", "run_id, fruit_index"),
    ("frames", "run_id"),
    ("grow_series", "id"),
    ("growth", "series_id, fruit"),
    ("fruit_days", "series_id, fruit, day"),
];

/// A CSV field: quoted when it holds a comma, quote or line break.
pub(crate) fn csv_field(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::Int(i) => i.to_string(),
        Value::Real(f) => f.to_string(),
        Value::Text(s) if s.contains([',', '"', '\n', '\r']) => format!("\"{}\"", s.replace('"', "\"\"")),
        Value::Text(s) => s.clone(),
    }
}

fn json_value(v: &Value) -> serde_json::Value {
    match v {
        Value::Null => serde_json::Value::Null,
        Value::Int(i) => serde_json::Value::from(*i),
        Value::Real(f) => {
            serde_json::Number::from_f64(*f).map_or(serde_json::Value::Null, serde_json::Value::Number)
        }
        Value::Text(s) => serde_json::Value::String(s.clone()),
    }
}

impl Store {
    /// Writes `TABLE.csv` and `TABLE.jsonl` for every table into `dir` (created); gives each table's
    /// name and row count.
    ///
    /// # Errors
    /// The folder or a file cannot be written, or the engine refuses a query.
    pub fn export(&mut self, dir: &Path) -> Result<Vec<(&'static str, usize)>, StoreError> {
        let os = |path: &Path, e: std::io::Error| StoreError::Os {
            path: path.to_owned(),
            source: e,
        };
        std::fs::create_dir_all(dir).map_err(|e| os(dir, e))?;
        let mut counts = Vec::new();
        for (table, order) in TABLES {
            let rows = self
                .db
                .query(&format!("SELECT * FROM {table} ORDER BY {order}"), &[])?;
            let mut csv = rows.columns.join(",");
            csv.push('\n');
            let mut jsonl = String::new();
            for r in &rows.rows {
                csv.push_str(&r.iter().map(csv_field).collect::<Vec<_>>().join(","));
                csv.push('\n');
                let object: serde_json::Map<String, serde_json::Value> = rows
                    .columns
                    .iter()
                    .zip(r)
                    .map(|(c, v)| (c.clone(), json_value(v)))
                    .collect();
                jsonl.push_str(&serde_json::Value::Object(object).to_string());
                jsonl.push('\n');
            }
            for (ext, body) in [("csv", &csv), ("jsonl", &jsonl)] {
                let path = dir.join(format!("{table}.{ext}"));
                let mut f = std::fs::File::create(&path).map_err(|e| os(&path, e))?;
                f.write_all(body.as_bytes()).map_err(|e| os(&path, e))?;
            }
            counts.push((table, rows.rows.len()));
        }
        Ok(counts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_only_when_needed() {
        assert_eq!(csv_field(&Value::Text("a".into())), "a");
        assert_eq!(
            csv_field(&Value::Text("{\"a\":1,\"b\":2}".into())),
            "\"{\"\"a\"\":1,\"\"b\"\":2}\""
        );
        assert_eq!(csv_field(&Value::Null), "");
        assert_eq!(csv_field(&Value::Real(0.25)), "0.25");
    }
}
