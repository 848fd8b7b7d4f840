//! The one error type of the engine, and its mapping to the C ABI's status codes.
//!
//! Every message names the argument (or parameter, or file and key) that was wrong and the value it had,
//! because the message is all a C caller gets to see (`epi_last_error`).

use std::fmt;

/// What went wrong. The `String` payloads are complete, human-readable messages.
#[derive(Clone, Debug, PartialEq)]
pub enum Error {
    /// A required pointer argument was NULL; names the argument.
    Null(&'static str),
    /// An argument had a value outside its domain.
    InvalidArgument(String),
    /// An output buffer was shorter than the data; `needed` elements were required.
    BufferTooSmall {
        arg: &'static str,
        len: usize,
        needed: usize,
    },
    /// A computation produced a non-finite value or exceeded a stated bound.
    Numerical(String),
    /// The geometry admits no valid connectivity (coincident or coplanar points, box too small).
    Geometry(String),
    /// A user callback returned a non-zero code.
    Callback(String),
    /// A file could not be read or written.
    Io(String),
}

impl Error {
    /// Shorthand for an invalid argument with a formatted message.
    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::InvalidArgument(msg.into())
    }

    /// The same error with `ctx` (e.g. which run and when) before its message; the kind is kept.
    pub fn context(self, ctx: &str) -> Self {
        match self {
            Error::InvalidArgument(m) => Error::InvalidArgument(format!("{ctx}: {m}")),
            Error::Numerical(m) => Error::Numerical(format!("{ctx}: {m}")),
            Error::Geometry(m) => Error::Geometry(format!("{ctx}: {m}")),
            Error::Callback(m) => Error::Callback(format!("{ctx}: {m}")),
            Error::Io(m) => Error::Io(format!("{ctx}: {m}")),
            other => other,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Null(arg) => write!(f, "argument `{arg}` is NULL"),
            Error::InvalidArgument(m) => write!(f, "invalid argument: {m}"),
            Error::BufferTooSmall { arg, len, needed } => write!(
                f,
                "buffer `{arg}` too small: length {len}, {needed} elements needed"
            ),
            Error::Numerical(m) => write!(f, "numerical failure: {m}"),
            Error::Geometry(m) => write!(f, "geometry error: {m}"),
            Error::Callback(m) => write!(f, "callback failed: {m}"),
            Error::Io(m) => write!(f, "I/O error: {m}"),
        }
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;
