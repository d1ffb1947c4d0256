//! The error type of `truss-ros`.

use std::path::PathBuf;

/// What can go wrong reading a recording. Every variant names the file, the topic and message index, or
/// the byte offset it concerns.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RosError {
    /// The operating system refused a read or write.
    #[error("{path}: {source}")]
    Os {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file ends inside a record: everything before `offset` was read.
    #[error("{path}: recording is cut at byte {offset} ({message})")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Byte offset where the last complete record ends or the broken one starts.
        offset: u64,
        /// What was being read.
        message: String,
    },
    /// A container that is not what it claims to be.
    #[error("{path}: {message}")]
    Container {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the byte offset where there is one.
        message: String,
    },
    /// A message definition that cannot be read.
    #[error("message definition of {ty}: {message}")]
    Definition {
        /// The type being defined.
        ty: String,
        /// What is wrong.
        message: String,
    },
    /// A message whose bytes do not fit its topic's schema.
    #[error("topic {topic} message {index}: {message}")]
    Decode {
        /// The topic.
        topic: String,
        /// 0-based index of the message on its topic.
        index: u64,
        /// What is wrong.
        message: String,
    },
    /// A message that decodes but whose content truss cannot use (an unknown image encoding, a size that
    /// does not match its camera, ...).
    #[error("topic {topic} message {index}: {message}")]
    Content {
        /// The topic.
        topic: String,
        /// 0-based index of the message on its topic.
        index: u64,
        /// What is wrong.
        message: String,
    },
    /// Something the recording lacks (no colour topic, no camera_info, ...).
    #[error("{path}: {message}")]
    Missing {
        /// The recording.
        path: PathBuf,
        /// What is missing and which flag names it.
        message: String,
    },
    /// A truss file (run directory) error.
    #[error(transparent)]
    Io(#[from] truss_io::IoError),
}

impl RosError {
    /// Wraps an operating-system error with its path.
    #[must_use]
    pub fn os(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Os {
            path: path.into(),
            source,
        }
    }

    /// A container error.
    #[must_use]
    pub fn container(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Container {
            path: path.into(),
            message: message.into(),
        }
    }

    /// As a truss-io error, for [`truss_io::FrameSource`]: the recording's path, then this error's message
    /// (without the path again where it starts with it: `Os`, `Truncated`, `Container`, `Missing`).
    #[must_use]
    pub fn into_io(self, path: &std::path::Path) -> truss_io::IoError {
        match self {
            Self::Io(e) => e,
            Self::Os { path: p, source } if p == path => truss_io::IoError::os(path, source),
            other => {
                let text = other.to_string();
                let text = text
                    .strip_prefix(&format!("{}: ", path.display()))
                    .unwrap_or(&text);
                truss_io::IoError::os(path, std::io::Error::new(std::io::ErrorKind::InvalidData, text))
            }
        }
    }
}
