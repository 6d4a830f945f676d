//! The crate's typed errors.

use std::path::PathBuf;

/// A JSON value that does not decode into the expected basepush type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: {problem}", if path.is_empty() { "value" } else { path.as_str() })]
pub struct DecodeError {
    /// Where in the value, e.g. `robot.pose.x` or `plan.object[3]`.
    pub path: String,
    /// What is wrong there.
    pub problem: String,
}

impl DecodeError {
    /// A value of the wrong kind.
    pub fn expected(what: &str) -> Self {
        Self {
            path: String::new(),
            problem: format!("expected {what}"),
        }
    }

    /// An array of the wrong length or kind.
    pub fn expected_array(len: usize) -> Self {
        Self::expected(&format!("an array of {len} items"))
    }

    /// A missing object field.
    pub fn missing(name: &str) -> Self {
        Self {
            path: name.to_owned(),
            problem: "missing".to_owned(),
        }
    }

    /// Prefixes the path with a field name.
    pub fn at_field(mut self, name: &str) -> Self {
        self.path = if self.path.is_empty() {
            name.to_owned()
        } else if self.path.starts_with('[') {
            format!("{name}{}", self.path)
        } else {
            format!("{name}.{}", self.path)
        };
        self
    }

    /// Prefixes the path with an array index.
    pub fn at_index(mut self, i: usize) -> Self {
        self.path = if self.path.is_empty() || self.path.starts_with('[') {
            format!("[{i}]{}", self.path)
        } else {
            format!("[{i}].{}", self.path)
        };
        self
    }
}

/// Why a recording could not be read (or only in part).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read at all.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The file is empty.
    #[error("{path} is empty, not an MCAP recording")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file does not start with the MCAP magic bytes.
    #[error("{path} is not an MCAP recording (it looks like {looks_like})")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// A guess at what it is instead ("a PNG image", "text", …).
        looks_like: &'static str,
    },
    /// The MCAP structure is damaged before any message could be read, or the caller
    /// asked for a complete file and this one is damaged.
    #[error("{path} is a damaged MCAP file ({damage})")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// What is wrong and where.
        damage: Damage,
    },
    /// A message does not decode into the type its channel declares.
    #[error("{path}: message {index} on {topic} does not decode: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// The message's position among all messages of the file, from 0.
        index: usize,
        /// What is wrong in it.
        source: DecodeError,
    },
    /// A channel the caller needs is not in the file.
    #[error("{path} has no channel {topic} with schema {schema}")]
    MissingChannel {
        /// The file.
        path: PathBuf,
        /// The topic looked for.
        topic: String,
        /// The schema looked for.
        schema: String,
    },
}

/// Damage found while reading: everything before it was read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{kind} after {messages_read} messages: {detail}")]
pub struct Damage {
    /// Cut short or corrupt.
    pub kind: DamageKind,
    /// Messages read before the damage.
    pub messages_read: usize,
    /// The MCAP library's description.
    pub detail: String,
}

/// The kind of [`Damage`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DamageKind {
    /// The file ends early (a crash, a full disk, a copy still running).
    Truncated,
    /// Bytes inside the file are wrong (a CRC or a record does not check out).
    Corrupt,
}

impl std::fmt::Display for DamageKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DamageKind::Truncated => "cut short",
            DamageKind::Corrupt => "corrupt",
        })
    }
}

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The file could not be created.
    #[error("cannot create {path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The MCAP library failed (usually an I/O error underneath).
    #[error("writing the recording failed: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message was written after [`crate::RecordingWriter::finish`].
    #[error("the recording is already finished")]
    Finished,
}

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output folder could not be created.
    #[error("cannot create {path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The drawing backend failed.
    #[error("drawing {path} failed: {detail}")]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// The backend's description.
        detail: String,
    },
    /// There is nothing to draw.
    #[error("nothing to plot: {0}")]
    NoData(String),
    /// The recording could not be decoded.
    #[error(transparent)]
    Read(#[from] Box<ReadError>),
}

impl From<ReadError> for PlotError {
    fn from(e: ReadError) -> Self {
        PlotError::Read(Box::new(e))
    }
}
