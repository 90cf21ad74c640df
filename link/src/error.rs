//! The link crate's one error type.

use std::path::PathBuf;

/// What can go wrong loading a scene or driving a vehicle.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The scene file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The scene file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The scene file is not valid TOML for the scene format (a missing or unknown key, a value
    /// of the wrong type); the message names the key, line and column.
    #[error("{file}: {message}")]
    Parse {
        /// The scene file.
        file: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A value parsed but is out of range.
    #[error("{file}: `{key}` {reason}")]
    Invalid {
        /// The scene file.
        file: PathBuf,
        /// The offending key, as a path (`obstacle[2].size`).
        key: String,
        /// Why, with the value.
        reason: String,
    },
    /// The scene lacks something this use of it needs.
    #[error("{file}: `{key}` is required {reason}")]
    Missing {
        /// The scene file.
        file: PathBuf,
        /// The missing key.
        key: String,
        /// For what.
        reason: String,
    },
    /// A navdata packet was rejected; the reason names the field or option.
    #[error("navdata packet: {0}")]
    Navdata(String),
    /// A socket could not be bound or used; the message says which and why.
    #[error("network: {0}")]
    Network(String),
    /// An external pose datagram was rejected; the message says why.
    #[error("external pose datagram: {0}")]
    Pose(String),
    /// A recording could not be replayed; the message says why.
    #[error("replay: {0}")]
    Replay(String),
    /// An AT command datagram could not be parsed (the emulator's side).
    #[error("AT command: {0}")]
    AtCommand(String),
}

/// A [`LinkError::Network`] maker for I/O errors of `what` (`binding the AT port 5556`).
pub(crate) fn network(what: &str) -> impl Fn(std::io::Error) -> LinkError + '_ {
    move |e| LinkError::Network(format!("{what}: {e}"))
}
