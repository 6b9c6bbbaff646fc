//! The crate's one error type, split by whose fault a failure is.
//!
//! Every reader in `prim` reports *where* it failed: a byte offset for binary
//! files, a line for text files, a record index for `.prim` records, and the
//! spec section (`§3.2`) whose rule was broken. [`Error::kind`] tells you whose
//! fault it is, [`Error::position`] where.

use std::fmt;
use std::path::PathBuf;

/// Where in an input a problem was found. Every field is optional; readers
/// fill in what they know.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct Position {
    /// The file, when the error came from a named file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
    /// Byte offset from the start of the file (binary formats).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub byte: Option<u64>,
    /// 1-based line number (text formats).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line: Option<u64>,
    /// 0-based record index (primitive records, triangles, accessors).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record: Option<u64>,
    /// A JSON path into the input (`buffers[0].uri`), for JSON formats.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub json_path: Option<String>,
}

impl Position {
    /// A position at a byte offset.
    pub fn byte(offset: u64) -> Self {
        Position {
            byte: Some(offset),
            ..Position::default()
        }
    }
    /// A position at a 1-based line.
    pub fn line(line: u64) -> Self {
        Position {
            line: Some(line),
            ..Position::default()
        }
    }
    /// A position at a 0-based record, optionally with its byte offset.
    pub fn record(record: u64, byte: Option<u64>) -> Self {
        Position {
            record: Some(record),
            byte,
            ..Position::default()
        }
    }
    /// A position at a JSON path, like `buffers[0].uri`.
    pub fn json(path: impl Into<String>) -> Self {
        Position {
            json_path: Some(path.into()),
            ..Position::default()
        }
    }
    /// The same position, attributed to a file.
    pub fn with_path(mut self, path: impl Into<PathBuf>) -> Self {
        self.path = Some(path.into());
        self
    }
    /// True when nothing is known.
    pub fn is_empty(&self) -> bool {
        self.path.is_none()
            && self.byte.is_none()
            && self.line.is_none()
            && self.record.is_none()
            && self.json_path.is_none()
    }
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts: Vec<String> = Vec::new();
        if let Some(p) = &self.path {
            parts.push(p.display().to_string());
        }
        if let Some(j) = &self.json_path {
            parts.push(j.clone());
        }
        if let Some(r) = self.record {
            parts.push(format!("record {r}"));
        }
        if let Some(l) = self.line {
            parts.push(format!("line {l}"));
        }
        if let Some(b) = self.byte {
            parts.push(format!("byte {b} (0x{b:x})"));
        }
        f.write_str(&parts.join(", "))
    }
}

/// One validation finding: a broken rule, where, and which spec § states it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Finding {
    /// Where the offending bytes or values are.
    pub position: Position,
    /// The spec section of the rule, for example `"§6.3"`.
    pub section: &'static str,
    /// What is wrong, in plain words.
    pub message: String,
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.position.is_empty() {
            write!(f, "{}: {}", self.section, self.message)
        } else {
            write!(f, "{} ({}): {}", self.position, self.section, self.message)
        }
    }
}

/// Every finding of one validation run, in input order.
///
/// A report made with [`Report::capped`] keeps at most that many findings and
/// counts the rest in [`Report::dropped`], so a file of a million broken
/// records cannot make a million findings.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct Report {
    /// The findings; empty means valid (when [`Report::dropped`] is 0 too).
    pub findings: Vec<Finding>,
    /// Findings not kept because the cap was reached.
    #[serde(skip_serializing_if = "is_zero")]
    pub dropped: u64,
    /// The most findings kept; `None`: no cap.
    #[serde(skip)]
    cap: Option<u64>,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

impl Report {
    /// An empty report that keeps at most `max` findings ([`crate::Limits::max_findings`]).
    pub fn capped(max: u64) -> Self {
        Report {
            cap: Some(max),
            ..Report::default()
        }
    }
    /// True when there is no finding (kept or dropped).
    pub fn is_empty(&self) -> bool {
        self.findings.is_empty() && self.dropped == 0
    }
    /// Adds a finding.
    pub fn push(&mut self, position: Position, section: &'static str, message: impl Into<String>) {
        if self.is_full() {
            self.dropped += 1;
            return;
        }
        self.add(Finding {
            position,
            section,
            message: message.into(),
        });
    }
    /// Adds a finding that is already built (counted in `dropped` past the cap).
    pub fn add(&mut self, finding: Finding) {
        if self.is_full() {
            self.dropped += 1;
        } else {
            self.findings.push(finding);
        }
    }
    /// True when the cap is reached: further findings are only counted.
    pub fn is_full(&self) -> bool {
        self.cap.is_some_and(|c| self.findings.len() as u64 >= c)
    }
}

/// What went wrong, split by whose fault it is.
#[derive(Debug)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The operating system refused a read or write.
    Io {
        /// The file involved, if known.
        path: Option<PathBuf>,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The input's bytes or text are malformed (the file's fault).
    Format {
        /// Where.
        position: Position,
        /// The spec or format section broken, when there is one (`"§2.1"`, `"glTF 2.0"`).
        section: Option<&'static str>,
        /// What is wrong.
        message: String,
    },
    /// The input parses but breaks validation rules; every finding is listed.
    Validation(Report),
    /// A caller-supplied option or argument is out of range (the caller's fault).
    Parameter {
        /// The option's name.
        name: &'static str,
        /// Why it is refused.
        message: String,
    },
    /// The input asks for more than the configured [`crate::Limits`] allow.
    Limits {
        /// Where the count or size was read.
        position: Position,
        /// What was being counted.
        what: &'static str,
        /// The amount asked for.
        requested: u64,
        /// The configured limit.
        limit: u64,
    },
    /// The input is well formed but uses something this build does not support.
    Unsupported {
        /// Where.
        position: Position,
        /// What is not supported.
        what: String,
    },
    /// A bug in `prim` (please file an issue with the input that caused it).
    Internal(String),
}

/// The error type of every fallible `prim` function.
pub struct Error(Box<ErrorKind>);

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Wraps a kind.
    pub fn new(kind: ErrorKind) -> Self {
        Error(Box::new(kind))
    }
    /// Whose fault, and what.
    pub fn kind(&self) -> &ErrorKind {
        &self.0
    }
    /// Consumes the error, giving its kind.
    pub fn into_kind(self) -> ErrorKind {
        *self.0
    }
    /// Where the error was found, when the kind carries a position.
    pub fn position(&self) -> Option<&Position> {
        match &*self.0 {
            ErrorKind::Format { position, .. }
            | ErrorKind::Limits { position, .. }
            | ErrorKind::Unsupported { position, .. } => Some(position),
            ErrorKind::Validation(r) => r.findings.first().map(|f| &f.position),
            _ => None,
        }
    }
    /// The spec section of the broken rule, when known.
    pub fn section(&self) -> Option<&'static str> {
        match &*self.0 {
            ErrorKind::Format { section, .. } => *section,
            ErrorKind::Validation(r) => r.findings.first().map(|f| f.section),
            _ => None,
        }
    }
    /// A short machine-readable name for the kind: `io`, `format`, `validation`,
    /// `parameter`, `limits`, `unsupported`, `internal`.
    pub fn kind_name(&self) -> &'static str {
        match &*self.0 {
            ErrorKind::Io { .. } => "io",
            ErrorKind::Format { .. } => "format",
            ErrorKind::Validation(_) => "validation",
            ErrorKind::Parameter { .. } => "parameter",
            ErrorKind::Limits { .. } => "limits",
            ErrorKind::Unsupported { .. } => "unsupported",
            ErrorKind::Internal(_) => "internal",
        }
    }

    /// A [`ErrorKind::Format`] error.
    pub fn format(position: Position, section: Option<&'static str>, message: impl Into<String>) -> Self {
        Error::new(ErrorKind::Format {
            position,
            section,
            message: message.into(),
        })
    }
    /// A [`ErrorKind::Parameter`] error.
    pub fn parameter(name: &'static str, message: impl Into<String>) -> Self {
        Error::new(ErrorKind::Parameter {
            name,
            message: message.into(),
        })
    }
    /// A [`ErrorKind::Unsupported`] error.
    pub fn unsupported(position: Position, what: impl Into<String>) -> Self {
        Error::new(ErrorKind::Unsupported {
            position,
            what: what.into(),
        })
    }
    /// A [`ErrorKind::Limits`] error.
    pub fn limits(position: Position, what: &'static str, requested: u64, limit: u64) -> Self {
        Error::new(ErrorKind::Limits {
            position,
            what,
            requested,
            limit,
        })
    }
    /// A [`ErrorKind::Internal`] error.
    pub fn internal(message: impl Into<String>) -> Self {
        Error::new(ErrorKind::Internal(message.into()))
    }
    /// An [`ErrorKind::Io`] error for a path.
    pub fn io(path: Option<PathBuf>, source: std::io::Error) -> Self {
        Error::new(ErrorKind::Io { path, source })
    }
    /// Attributes the error to a file, when its kind has a position.
    pub fn with_path(mut self, path: impl Into<PathBuf>) -> Self {
        let path = path.into();
        match &mut *self.0 {
            ErrorKind::Format { position, .. }
            | ErrorKind::Limits { position, .. }
            | ErrorKind::Unsupported { position, .. }
                if position.path.is_none() =>
            {
                position.path = Some(path);
            }
            ErrorKind::Io { path: p, .. } if p.is_none() => *p = Some(path),
            ErrorKind::Validation(r) => {
                for f in &mut r.findings {
                    if f.position.path.is_none() {
                        f.position.path = Some(path.clone());
                    }
                }
            }
            _ => {}
        }
        self
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::io(None, e)
    }
}

impl From<Report> for Error {
    fn from(r: Report) -> Self {
        Error::new(ErrorKind::Validation(r))
    }
}

impl fmt::Debug for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&self.0, f)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &*self.0 {
            ErrorKind::Io { path: Some(p), source } => write!(f, "I/O error on {}: {source}", p.display()),
            ErrorKind::Io { path: None, source } => write!(f, "I/O error: {source}"),
            ErrorKind::Format {
                position,
                section,
                message,
            } => {
                write!(f, "format error")?;
                match (position.is_empty(), section) {
                    (false, Some(s)) => write!(f, " at {position} ({s})")?,
                    (false, None) => write!(f, " at {position}")?,
                    (true, Some(s)) => write!(f, " ({s})")?,
                    (true, None) => {}
                }
                write!(f, ": {message}")
            }
            ErrorKind::Validation(r) => {
                write!(f, "{} validation finding(s)", r.findings.len() as u64 + r.dropped)?;
                for finding in &r.findings {
                    write!(f, "\n  {finding}")?;
                }
                if r.dropped > 0 {
                    write!(f, "\n  … and {} more finding(s) not kept (limit reached)", r.dropped)?;
                }
                Ok(())
            }
            ErrorKind::Parameter { name, message } => write!(f, "invalid parameter `{name}`: {message}"),
            ErrorKind::Limits {
                position,
                what,
                requested,
                limit,
            } => {
                write!(f, "limit exceeded")?;
                if !position.is_empty() {
                    write!(f, " at {position}")?;
                }
                write!(f, ": {what} = {requested} exceeds the limit {limit}")
            }
            ErrorKind::Unsupported { position, what } => {
                write!(f, "unsupported")?;
                if !position.is_empty() {
                    write!(f, " at {position}")?;
                }
                write!(f, ": {what}")
            }
            ErrorKind::Internal(m) => write!(f, "internal error (please report it with the input): {m}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &*self.0 {
            ErrorKind::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}
