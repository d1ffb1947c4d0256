//! The error type of `truss-store`.

use std::path::PathBuf;

/// What can go wrong opening, writing or reading a store. Every variant names the store or the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StoreError {
    /// The database engine refused a statement or a connection.
    #[error("{location}: {message}")]
    Database {
        /// The store: a file path or a `postgres://` URL without its password.
        location: String,
        /// The engine's message.
        message: String,
    },
    /// A file that is not an SQLite database, or one whose pages are damaged.
    #[error(
        "{location}: not a truss store or a damaged one ({message}); move it aside and open again to start a new store"
    )]
    Corrupt {
        /// The file.
        location: String,
        /// The engine's message.
        message: String,
    },
    /// A store written by a newer truss, whose schema this one does not know.
    #[error(
        "{location}: schema version {found} is newer than this truss knows ({supported}); upgrade truss to read it"
    )]
    NewerSchema {
        /// The store.
        location: String,
        /// The store's schema version.
        found: i64,
        /// The newest version this build knows.
        supported: i64,
    },
    /// A `postgres://` location in a build without the `postgres` feature.
    #[error(
        "{location}: this truss was built without PostgreSQL support (cargo feature `postgres` of truss-store)"
    )]
    NoPostgres {
        /// The location asked for.
        location: String,
    },
    /// A count folder (or another file) that cannot be read.
    #[error(transparent)]
    Io(#[from] truss_io::IoError),
    /// A file or folder the store writes (an export) that cannot be written.
    #[error("{path}: {source}")]
    Os {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A count whose files disagree, or a value the store cannot hold.
    #[error("{what}: {message}")]
    Invalid {
        /// What was being stored (a count folder, a run).
        what: String,
        /// What is wrong.
        message: String,
    },
    /// A date or time that does not parse.
    #[error("{value:?}: not a date (YYYY-MM-DD) or UTC time (YYYY-MM-DDTHH:MM:SSZ)")]
    BadTime {
        /// The text given.
        value: String,
    },
}

impl StoreError {
    /// A database error of the store at `location`.
    pub(crate) fn db(location: &str, message: impl std::fmt::Display) -> Self {
        Self::Database {
            location: location.to_owned(),
            message: message.to_string(),
        }
    }

    /// An invalid input to the store.
    pub(crate) fn invalid(what: impl std::fmt::Display, message: impl std::fmt::Display) -> Self {
        Self::Invalid {
            what: what.to_string(),
            message: message.to_string(),
        }
    }
}
