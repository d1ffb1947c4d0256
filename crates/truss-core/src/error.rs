//! The error type of `truss-core`.

/// What can go wrong when building core values from user-supplied data.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum CoreError {
    /// An image buffer whose length does not match `width * height * channels`.
    #[error(
        "image buffer holds {found} values, but {width}x{height} with {channels} channel(s) needs {expected}"
    )]
    BufferSize {
        /// Image width in pixels.
        width: u32,
        /// Image height in pixels.
        height: u32,
        /// Values per pixel.
        channels: u32,
        /// Values the buffer should hold.
        expected: usize,
        /// Values it holds.
        found: usize,
    },
    /// A class name that is not one of truss's classes.
    #[error("unknown class {name:?}; expected one of truss, fruit_mature, fruit_immature")]
    UnknownClass {
        /// The name that was given.
        name: String,
    },
}
