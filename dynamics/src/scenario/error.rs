//! Errors of the scenario and command-file parsers, each naming file, line and field.

use std::ops::Range;

use thiserror::Error;

/// Why a scenario file could not be used.
///
/// Every variant's `Display` starts with `origin:line:` so that an editor or a terminal
/// can jump to the offending line, e.g.
/// `config/scenarios/x.toml:7: box.mass: must be > 0 kg, got -1`.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{origin}: cannot read the scenario file: {message}")]
    Io {
        /// The path that was read.
        origin: String,
        /// The operating system's reason.
        message: String,
    },
    /// The text is not TOML.
    #[error("{origin}:{line}: TOML syntax: {message}")]
    Syntax {
        /// The file (or label) the text came from.
        origin: String,
        /// 1-based line of the error.
        line: usize,
        /// What the TOML parser says.
        message: String,
    },
    /// A key is unknown, missing, of the wrong type or out of range.
    #[error("{origin}:{line}: {field}: {message}")]
    Field {
        /// The file (or label) the text came from.
        origin: String,
        /// 1-based line of the key (for a missing key: of its table's header).
        line: usize,
        /// Dotted key path, e.g. `box.mass`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
}

impl ScenarioError {
    /// The 1-based line the error points at, if it points at one.
    pub fn line(&self) -> Option<usize> {
        match self {
            Self::Io { .. } => None,
            Self::Syntax { line, .. } | Self::Field { line, .. } => Some(*line),
        }
    }

    /// The dotted key path the error is about, if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Field { field, .. } => Some(field),
            _ => None,
        }
    }
}

/// The 1-based line of byte offset `at` in `text`.
pub(crate) fn line_of(text: &str, at: usize) -> usize {
    let at = at.min(text.len());
    1 + text.as_bytes()[..at]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// Builds errors that point into one document.
pub(crate) struct Doc<'a> {
    pub(crate) origin: &'a str,
    pub(crate) text: &'a str,
}

impl Doc<'_> {
    /// An error about `field`, located at the start of `span`.
    pub(crate) fn field(
        &self,
        span: Range<usize>,
        field: &str,
        message: impl Into<String>,
    ) -> ScenarioError {
        ScenarioError::Field {
            origin: self.origin.to_owned(),
            line: line_of(self.text, span.start),
            field: field.to_owned(),
            message: message.into(),
        }
    }

    /// Translates a `toml` deserialisation error into one that names file, line and
    /// field.
    ///
    /// `toml` keeps the key path private but prints it as a trailing "in `a.b`" line
    /// when the error carries no input text; the message itself names the key for
    /// unknown and missing fields, which sit one level below that path.
    pub(crate) fn toml_error(&self, err: toml::de::Error) -> ScenarioError {
        let line = err.span().map_or(1, |s| line_of(self.text, s.start));
        let message = err.message().trim().to_owned();
        let mut bare = err;
        bare.set_input(None);
        let shown = bare.to_string();
        let path = shown
            .lines()
            .rev()
            .find_map(|l| l.strip_prefix("in `").and_then(|l| l.strip_suffix('`')))
            .map(str::to_owned);
        let named = ["unknown field `", "missing field `"]
            .iter()
            .find_map(|p| message.strip_prefix(p))
            .and_then(|rest| rest.split('`').next())
            .map(str::to_owned);
        let top_level = path.is_none();
        let field = match (path, named) {
            (Some(p), Some(n)) => Some(format!("{p}.{n}")),
            (None, Some(n)) => Some(n),
            (Some(p), None) => Some(p),
            (None, None) => None,
        };
        match field {
            Some(field) => {
                let message = if message.starts_with("unknown field") {
                    // "unknown field `x`, expected one of …": the key is in `field`.
                    match message.split_once(", ") {
                        Some((_, allowed)) => format!("unknown key; {allowed}"),
                        None => "unknown key".to_owned(),
                    }
                } else if message.starts_with("missing field") {
                    if top_level {
                        "missing table (required)".to_owned()
                    } else {
                        "missing key (required)".to_owned()
                    }
                } else {
                    plain_types(&message)
                };
                ScenarioError::Field {
                    origin: self.origin.to_owned(),
                    line,
                    field,
                    message,
                }
            }
            None => ScenarioError::Syntax {
                origin: self.origin.to_owned(),
                line,
                message,
            },
        }
    }
}

/// serde names Rust types ("expected f64"); a scenario's author thinks in TOML ones.
fn plain_types(message: &str) -> String {
    message
        .replace("expected f64", "expected a number")
        .replace("expected i64", "expected an integer")
        .replace("expected a boolean", "expected true or false")
        .replace("expected bool", "expected true or false")
}
