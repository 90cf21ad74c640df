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
    /// A socket or the thread serving it could not be started or used.
    #[error("network: {what}")]
    Network {
        /// Which socket or thread, doing what.
        what: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The link's own task or thread has stopped (it panicked, or was dropped).
    #[error("{0} has stopped")]
    Stopped(&'static str),
    /// An external pose datagram was rejected; the message says why.
    #[error("external pose datagram: {0}")]
    Pose(String),
    /// A recording could not be replayed.
    #[error("replay: {what}")]
    Replay {
        /// What could not be done.
        what: String,
        /// The recording's own error, if it gave one.
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
    /// Video could not be decoded, encoded or received; `what` says which and of what.
    #[error("video: {what}")]
    Video {
        /// What could not be done.
        what: String,
        /// The codec's own error, if it gave one.
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
    /// An AT command datagram could not be parsed (the emulator's side).
    #[error("AT command: {0}")]
    AtCommand(String),
}

/// A [`LinkError::Network`] maker for I/O errors of `what` (`binding the AT port 5556`).
pub(crate) fn network(what: &str) -> impl Fn(std::io::Error) -> LinkError + '_ {
    move |source| LinkError::Network { what: what.to_owned(), source }
}
