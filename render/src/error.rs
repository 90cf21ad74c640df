//! The render crate's one error type.

/// What can go wrong setting up or reading back a frame.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No GPU or software adapter was found (on Linux without a GPU, install Mesa's lavapipe:
    /// `apt-get install mesa-vulkan-drivers`).
    #[error("no graphics adapter found ({0}); without a GPU install Mesa's lavapipe (Debian: mesa-vulkan-drivers)")]
    NoAdapter(String),
    /// The adapter refused to create a device.
    #[error("the adapter refused a device: {0}")]
    Device(String),
    /// Reading the rendered image back failed.
    #[error("reading the frame back failed: {0}")]
    Readback(String),
    /// A PNG could not be written.
    #[error("{path}: cannot write the image: {reason}")]
    Image {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
}
