//! A minimal line-based reader for truss's own comma-separated files, with file:line errors.
//!
//! truss writes these files itself: plain numbers and relative paths, no quoting, so a field may not
//! contain a comma. Each line is read as it is needed.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::IoError;
use crate::atomic::AtomicFile;

/// Reads a CSV file line by line, checking its header.
pub(crate) struct CsvLines {
    path: PathBuf,
    reader: BufReader<File>,
    line_no: usize,
    buf: String,
}

/// One data row: its fields and where it came from.
pub(crate) struct Row<'a> {
    pub path: &'a Path,
    pub line: usize,
    pub fields: Vec<&'a str>,
}

impl CsvLines {
    /// Opens `path` and checks that its first line is `header` (when given).
    pub fn open(path: &Path, header: Option<&str>, referenced_by: &str) -> Result<Self, IoError> {
        let file = File::open(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => IoError::MissingFile {
                path: path.to_owned(),
                referenced_by: referenced_by.to_owned(),
            },
            _ => IoError::os(path, e),
        })?;
        let mut lines = Self {
            path: path.to_owned(),
            reader: BufReader::new(file),
            line_no: 0,
            buf: String::new(),
        };
        if let Some(expected) = header {
            let found = lines.next_line()?.map(str::trim).unwrap_or_default().to_owned();
            if found != expected {
                return Err(IoError::Malformed {
                    path: path.to_owned(),
                    line: 1,
                    message: format!("header is {found:?}, expected {expected:?}"),
                });
            }
        }
        Ok(lines)
    }

    fn next_line(&mut self) -> Result<Option<&str>, IoError> {
        self.buf.clear();
        let n = self
            .reader
            .read_line(&mut self.buf)
            .map_err(|e| IoError::os(&self.path, e))?;
        self.line_no += 1;
        Ok((n > 0).then_some(self.buf.as_str()))
    }

    /// The next non-empty row with exactly `columns` fields, or `None` at the end of the file.
    pub fn next_row(&mut self, columns: usize) -> Result<Option<Row<'_>>, IoError> {
        self.next_row_within(columns, columns)
    }

    /// The next non-empty row with `min..=max` fields, or `None` at the end of the file.
    pub fn next_row_within(&mut self, min: usize, max: usize) -> Result<Option<Row<'_>>, IoError> {
        loop {
            let Some(line) = self.next_line()? else {
                return Ok(None);
            };
            if line.trim().is_empty() {
                continue;
            }
            let line = self.buf.trim_end_matches(['\n', '\r']);
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if !(min..=max).contains(&fields.len()) {
                let expected = if min == max {
                    min.to_string()
                } else {
                    format!("{min} to {max}")
                };
                return Err(IoError::Malformed {
                    path: self.path.clone(),
                    line: self.line_no,
                    message: format!(
                        "expected {expected} comma-separated fields, found {}: {line:?}",
                        fields.len()
                    ),
                });
            }
            return Ok(Some(Row {
                path: &self.path,
                line: self.line_no,
                fields,
            }));
        }
    }
}

impl Row<'_> {
    /// Parses field `i`, named `name` in errors.
    pub fn parse<T: FromStr>(&self, i: usize, name: &str) -> Result<T, IoError> {
        let raw = self.fields[i];
        raw.parse().map_err(|_| {
            self.error(format!(
                "{name} {raw:?} is not a valid {}",
                std::any::type_name::<T>()
            ))
        })
    }

    /// Parses field `i` as a finite float.
    pub fn parse_f64(&self, i: usize, name: &str) -> Result<f64, IoError> {
        let v: f64 = self.parse(i, name)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.error(format!("{name} {v} is not finite")))
        }
    }

    /// Parses field `i` as a 0/1 flag.
    pub fn parse_flag(&self, i: usize, name: &str) -> Result<bool, IoError> {
        match self.fields[i] {
            "0" => Ok(false),
            "1" => Ok(true),
            other => Err(self.error(format!("{name} {other:?} must be 0 or 1"))),
        }
    }

    /// An error at this row.
    pub fn error(&self, message: String) -> IoError {
        IoError::Malformed {
            path: self.path.to_owned(),
            line: self.line,
            message,
        }
    }
}

/// Creates a file for writing under a temporary name (renamed onto `path` by [`AtomicFile::commit`]),
/// with its path in the error.
pub(crate) fn create(path: &Path) -> Result<AtomicFile, IoError> {
    AtomicFile::create(path)
}

/// A buffered text file written line by line, with its path in every error; it appears under its name
/// only when [`LineWriter::finish`] succeeds.
pub(crate) struct LineWriter {
    path: PathBuf,
    out: AtomicFile,
}

impl LineWriter {
    /// Creates the file, writing `header` first when given.
    pub fn create(path: &Path, header: Option<&str>) -> Result<Self, IoError> {
        let mut w = Self {
            path: path.to_owned(),
            out: create(path)?,
        };
        if let Some(h) = header {
            w.line(format_args!("{h}"))?;
        }
        Ok(w)
    }

    /// Appends one line.
    pub fn line(&mut self, args: std::fmt::Arguments<'_>) -> Result<(), IoError> {
        use std::io::Write as _;
        writeln!(self.out, "{args}").map_err(|e| IoError::os(&self.path, e))
    }

    /// Flushes the file and renames it onto its name.
    pub fn finish(self) -> Result<(), IoError> {
        self.out.commit()
    }
}

/// One row of a frame-ordered file: its frame, its item, and its line number.
pub(crate) type FrameRow<T> = (u64, T, usize);

/// Items of a file written in frame order, handed out one frame at a time while the file streams.
pub(crate) struct ByFrame<T> {
    path: PathBuf,
    pending: Option<FrameRow<T>>,
    last_frame: Option<u64>,
    done: bool,
}

impl<T> ByFrame<T> {
    /// Groups the rows of `path`.
    pub fn new(path: &Path) -> Self {
        Self {
            path: path.to_owned(),
            pending: None,
            last_frame: None,
            done: false,
        }
    }

    /// Appends the items of `frame` to `out`, skipping the rows of earlier frames; `next` reads one row.
    /// Frames must be asked for in increasing order.
    ///
    /// Rows whose frame goes backwards are an error naming the file and line.
    pub fn take(
        &mut self,
        frame: u64,
        out: &mut Vec<T>,
        mut next: impl FnMut() -> Result<Option<FrameRow<T>>, IoError>,
    ) -> Result<(), IoError> {
        loop {
            let (f, item, line) = match self.pending.take() {
                Some(row) => row,
                None if self.done => return Ok(()),
                None => {
                    let Some(row) = next()? else {
                        self.done = true;
                        return Ok(());
                    };
                    if let Some(last) = self.last_frame
                        && row.0 < last
                    {
                        return Err(IoError::NotMonotonic {
                            path: self.path.clone(),
                            line: row.2,
                            what: "frame",
                            previous: last as f64,
                            found: row.0 as f64,
                        });
                    }
                    self.last_frame = Some(row.0);
                    row
                }
            };
            if f > frame {
                self.pending = Some((f, item, line));
                return Ok(());
            }
            if f == frame {
                out.push(item);
            }
        }
    }
}
