//! A whole CSV read into memory and reached by column name: for truss's files whose readers pick the
//! columns they need (growth.csv, fruit_days.csv, a simulated season's truth), so that a file with
//! columns added, or in another order, still reads. Plain fields only, as truss writes them: no quoting.

use std::path::{Path, PathBuf};

use crate::IoError;

/// A CSV's header and rows; every row has the header's number of fields.
#[derive(Debug, Clone)]
pub struct Table {
    path: PathBuf,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// Reads `path`: a header line, then rows (blank lines skipped, fields trimmed).
    ///
    /// # Errors
    /// The file cannot be read, is empty, or a row's field count is not the header's.
    pub fn read(path: &Path) -> Result<Self, IoError> {
        let text = std::fs::read_to_string(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => IoError::MissingFile {
                path: path.to_owned(),
                referenced_by: "its reader".to_owned(),
            },
            _ => IoError::os(path, e),
        })?;
        Self::parse(path, &text)
    }

    /// Parses `text` as the contents of `path` (named in errors).
    ///
    /// # Errors
    /// As [`Table::read`].
    pub fn parse(path: &Path, text: &str) -> Result<Self, IoError> {
        let malformed = |line: usize, message: String| IoError::Malformed {
            path: path.to_owned(),
            line,
            message,
        };
        let split = |l: &str| -> Vec<String> { l.split(',').map(|f| f.trim().to_owned()).collect() };
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let header = split(
            lines
                .next()
                .ok_or_else(|| malformed(1, "empty file".to_owned()))?
                .1,
        );
        let mut rows = Vec::new();
        for (i, line) in lines {
            let row = split(line);
            if row.len() != header.len() {
                return Err(malformed(
                    i + 1,
                    format!("{} fields, the header has {}", row.len(), header.len()),
                ));
            }
            rows.push(row);
        }
        Ok(Self {
            path: path.to_owned(),
            header,
            rows,
        })
    }

    /// The file it was read from.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of data rows.
    #[must_use]
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there are no data rows.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Whether the header names `column`.
    #[must_use]
    pub fn has(&self, column: &str) -> bool {
        self.header.iter().any(|h| h == column)
    }

    fn index(&self, column: &str) -> Result<usize, IoError> {
        self.header
            .iter()
            .position(|h| h == column)
            .ok_or_else(|| IoError::Malformed {
                path: self.path.clone(),
                line: 1,
                message: format!("no column `{column}`"),
            })
    }

    /// An error at data row `row` (0-based) — its line number in the file is reported.
    fn at(&self, row: usize, message: String) -> IoError {
        IoError::Malformed {
            path: self.path.clone(),
            line: row + 2,
            message,
        }
    }

    /// Field `column` of data row `row` (0-based).
    ///
    /// # Errors
    /// No such column or row.
    pub fn text(&self, row: usize, column: &str) -> Result<&str, IoError> {
        let c = self.index(column)?;
        self.rows
            .get(row)
            .map(|r| r[c].as_str())
            .ok_or_else(|| self.at(row, format!("no row {row}")))
    }

    /// Field `column` of row `row` as a number; `NaN` as written reads as NaN.
    ///
    /// # Errors
    /// No such column or row, or a field that is not a number.
    pub fn number(&self, row: usize, column: &str) -> Result<f64, IoError> {
        let v = self.text(row, column)?;
        v.parse()
            .map_err(|_| self.at(row, format!("{column}: `{v}` is not a number")))
    }

    /// Field `column` of row `row` as a finite number, or `None` where it is NaN or empty (what truss
    /// writes for a value it could not compute).
    ///
    /// # Errors
    /// As [`Table::number`].
    pub fn optional(&self, row: usize, column: &str) -> Result<Option<f64>, IoError> {
        if self.text(row, column)?.is_empty() {
            return Ok(None);
        }
        Ok(Some(self.number(row, column)?).filter(|v| v.is_finite()))
    }

    /// Field `column` of row `row` as a finite number.
    ///
    /// # Errors
    /// As [`Table::number`], or a NaN, infinite or empty field.
    pub fn required(&self, row: usize, column: &str) -> Result<f64, IoError> {
        let v = self.text(row, column)?;
        self.optional(row, column)?
            .ok_or_else(|| self.at(row, format!("{column}: a value is needed, not `{v}`")))
    }

    /// Field `column` of row `row` as a whole number.
    ///
    /// # Errors
    /// No such column or row, or a field that is not a whole number.
    pub fn integer(&self, row: usize, column: &str) -> Result<i64, IoError> {
        let v = self.text(row, column)?;
        v.parse()
            .map_err(|_| self.at(row, format!("{column}: `{v}` is not a whole number")))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn columns_by_name_and_errors_name_the_line() {
        let p = Path::new("t.csv");
        let t = Table::parse(p, "a,b,c\n1,NaN,x\n\n2, 3 ,\n").unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t.integer(1, "a").unwrap(), 2);
        assert_eq!(t.required(1, "b").unwrap(), 3.0);
        assert!(t.number(0, "b").unwrap().is_nan());
        assert_eq!(t.optional(0, "b").unwrap(), None);
        assert_eq!(t.optional(1, "c").unwrap(), None);
        assert_eq!(t.text(0, "c").unwrap(), "x");
        let e = t.number(0, "c").unwrap_err().to_string();
        assert_eq!(e, "t.csv:2: c: `x` is not a number");
        let e = t.required(0, "b").unwrap_err().to_string();
        assert_eq!(e, "t.csv:2: b: a value is needed, not `NaN`");
        assert_eq!(t.text(0, "d").unwrap_err().to_string(), "t.csv:1: no column `d`");
        assert!(
            t.text(5, "a").is_err(),
            "a row past the end is an error, not a panic"
        );
        let e = Table::parse(p, "a,b\n1,2\n\n1\n").unwrap_err().to_string();
        assert_eq!(e, "t.csv:4: 1 fields, the header has 2");
        assert!(Table::parse(p, "\n").is_err());
    }
}
