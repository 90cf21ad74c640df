//! The assist crate's one error type.

/// What can go wrong when building an [`crate::Assist`] or reading a map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AssistError {
    /// A configuration value is out of its allowed range; `key` is the field name as it
    /// appears in a scene's `[assist]` table.
    #[error("invalid assist config: `{key}` {reason}")]
    InvalidConfig {
        /// Name of the offending field.
        key: &'static str,
        /// Why the value was rejected, with the value itself.
        reason: String,
    },
    /// A map file (`.bt` or `.ot`) could not be read; the caller adds the file name.
    #[error("not a readable OctoMap file: {0}")]
    MapFile(String),
}
